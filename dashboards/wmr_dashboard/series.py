"""One run (a CSV from `wmr-eval --csv` or `wmr-plant --trace`, or a dashboard `.rrd`) as named
numpy series.

Canonical names: `t` [s], `x`, `y`, `theta`, `x_r`, `y_r`, `theta_r`, `x_e`, `y_e`,
`theta_e`, `v`, `w`, `v_r`, `w_r`, `i_l`, `i_r`, `i_hat_l`, `i_hat_r`, `tau_l`, `tau_r`,
`v_lat`, `v_lat_hat` [m/s], `mu_l`, `mu_r` (floor friction under each wheel [1]).

A recording holds one run per entity subtree: `/<r>/…` (one run) or `/<r>/<NAME>/…` (the
named runs of `wmr-dashboard --runs`, e.g. wmr-demo's controllers); `load_all` gives one `Run`
per subtree, labelled NAME, in the order they were recorded.
CSV headers may use a few aliases (below); tracking errors and speeds missing from a CSV are
computed from the pose and the reference. An empty cell (e.g. `i_hat_l` of a controller
without a slip observer) leaves that series out.

`wmr-eval --csv` has everything. A plant trace (`wmr-plant --trace`: `step,t,t_ns,x,y,theta,
eta_l,eta_r,omega_l,omega_r,i_l,i_r,tau_l,tau_r`) is what the plant did, with no reference
(the plant knows none) and no slip estimate: its path, speeds (from the pose), true slip and
applied torques load, and `Run.note` says that the errors need `wmr-eval --csv` on the same
scenario and controller (a lockstep run across processes is bit-identical to it) or the
dashboard's recording of the run.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import recording
from .tracking import tracking_errors

# CSV header -> canonical name (lower-cased header looked up first, then used as is).
ALIASES = {
    "t_s": "t", "time": "t", "time_s": "t", "sim_time": "t",
    "xr": "x_r", "yr": "y_r", "thetar": "theta_r", "th_r": "theta_r", "th": "theta",
    "xe": "x_e", "ye": "y_e", "thetae": "theta_e", "th_e": "theta_e",
    "vr": "v_r", "wr": "w_r", "il": "i_l", "ir": "i_r",
    "i_hat_l": "i_hat_l", "ihat_l": "i_hat_l", "i_est_l": "i_hat_l",
    "i_hat_r": "i_hat_r", "ihat_r": "i_hat_r", "i_est_r": "i_hat_r",
    "taul": "tau_l", "taur": "tau_r",
}


@dataclass
class Run:
    """A labelled run: series of equal length sharing `t`, plus extra per-series times."""

    label: str
    data: dict[str, np.ndarray] = field(default_factory=dict)
    times: dict[str, np.ndarray] = field(default_factory=dict)  # series -> its own t, if not `t`
    ref_path: np.ndarray | None = None  # (n, 2) reference path, when not per sample
    note: str | None = None  # what this run cannot show, and where to get it

    def has(self, name: str) -> bool:
        return name in self.data and len(self.data[name]) > 0

    def t_of(self, name: str) -> np.ndarray:
        return self.times.get(name, self.data.get("t", np.arange(len(self.data[name]))))


def _fill_errors(run: Run) -> None:
    d = run.data
    if not run.has("x_e") and all(run.has(k) for k in ("x", "y", "theta", "x_r", "y_r", "theta_r")):
        d["x_e"], d["y_e"], d["theta_e"] = tracking_errors(
            d["x"], d["y"], d["theta"], d["x_r"], d["y_r"], d["theta_r"])


def _fill_speeds(run: Run) -> None:
    """v, w (and v_r, w_r) by finite differences of the pose, when the CSV has no speeds."""
    d = run.data
    if not run.has("t") or len(d["t"]) < 3:
        return
    for pre, (x, y, th) in (("", ("x", "y", "theta")), ("_r", ("x_r", "y_r", "theta_r"))):
        if run.has("v" + pre) or not all(run.has(k) for k in (x, y, th)):
            continue
        dt = np.gradient(d["t"])
        d["v" + pre] = (np.gradient(d[x]) * np.cos(d[th]) + np.gradient(d[y]) * np.sin(d[th])) / dt
        d["w" + pre] = np.gradient(np.unwrap(d[th])) / dt


PLANT_TRACE_NOTE = ("a wmr-plant trace has no reference and no slip estimate: for the tracking "
                    "errors and î use `wmr-eval --scenario FILE --controller K --csv OUT` (the same "
                    "run, bit-identical in lockstep) or the dashboard's .rrd of the run")


def load_csv(path: Path, label: str | None = None) -> Run:
    """A CSV time series with a header row; `t_ns` is converted to `t` in seconds."""
    with open(path, newline="") as f:
        rows = list(csv.reader(row for row in f if not row.startswith("#")))
    header, body = rows[0], rows[1:]
    run = Run(label or path.stem)
    for j, name in enumerate(header):
        key = name.strip()
        key = ALIASES.get(key.lower(), key.lower())
        try:
            cells = [r[j] if len(r) > j else "" for r in body]
            if any(c == "" for c in cells):
                continue
            col = np.asarray([float(c) for c in cells], dtype=float)
        except ValueError:
            if key == "controller" and body:
                run.label = label or body[0][j]
            continue
        if key == "t_ns":
            run.data["t"] = col / 1e9
        else:
            run.data[key] = col
    _fill_errors(run)
    _fill_speeds(run)
    if not run.has("x_e") and run.has("x") and not run.has("x_r"):
        run.note = PLANT_TRACE_NOTE if {"t_ns", "eta_l"} <= {h.strip().lower() for h in header} else (
            "no reference (x_r, y_r, theta_r) and no x_e, y_e, theta_e: no tracking errors")
    return run


# Recording entity (under a run's root) -> canonical name.
RRD_SERIES = {
    "errors/x_e": "x_e", "errors/y_e": "y_e", "errors/theta_e": "theta_e",
    "speed/v": "v", "speed/v_r": "v_r", "turn/w": "w", "turn/w_r": "w_r",
    "slip/i_l": "i_l", "slip/i_r": "i_r", "slip/i_hat_l": "i_hat_l", "slip/i_hat_r": "i_hat_r",
    "lateral/v_lat": "v_lat", "lateral/v_lat_hat": "v_lat_hat",
    "friction/mu_l": "mu_l", "friction/mu_r": "mu_r",
    "torque/tau_l": "tau_l", "torque/tau_r": "tau_r",
}


def run_roots(rec: recording.Recording) -> list[str]:
    """The entity roots of the runs in a recording (`/<r>` or `/<r>/<run>`), in recording order."""
    roots: list[str] = []
    leaves = [f"/{leaf}" for leaf in RRD_SERIES] + ["/floor/map/robot"]
    for entity, _ in rec.columns:
        for leaf in leaves:
            if entity.endswith(leaf) and entity.count("/") > leaf.count("/"):
                root = entity[: -len(leaf)]
                if not root.split("/")[1].startswith("__") and root not in roots:
                    roots.append(root)
    return roots


def load_all(path: str | Path) -> list[Run]:
    """Every run of a file: one per run subtree of an .rrd, the one run of a CSV."""
    path = Path(path)
    if path.suffix != ".rrd":
        return [load_csv(path)]
    rec = recording.read(path)
    roots = run_roots(rec)
    if not roots:
        raise ValueError(f"{path}: no robot entities")
    return [_rrd_run(rec, root, path.stem if len(roots) == 1 and root.count("/") == 1
                     else root.rsplit("/", 1)[1]) for root in roots]


def load_rrd(path: Path, robot: str | None = None, label: str | None = None) -> Run:
    """One run of a dashboard recording: `robot` (`r1`, or `r1/<run>`), else the first found."""
    rec = recording.read(path)
    roots = run_roots(rec)
    if not roots:
        raise ValueError(f"{path}: no robot entities")
    root = f"/{robot}" if robot else roots[0]
    return _rrd_run(rec, root, label or path.stem)


def _rrd_run(rec: recording.Recording, root: str, label: str) -> Run:
    """The series `rerun_log` wrote under `root`."""
    r = root.lstrip("/")
    run = Run(label)
    for entity, name in RRD_SERIES.items():
        try:
            t, v = rec.scalars(f"/{r}/{entity}")
        except KeyError:
            continue
        run.data[name], run.times[name] = v, t / 1e9
    try:
        pos = rec.get(f"/{r}/floor/map/robot", "Points2D:positions")
        xy = np.asarray([row[0] for row in pos.rows], dtype=float)
        run.data["x"], run.data["y"] = xy[:, 0], xy[:, 1]
        run.times["x"] = run.times["y"] = pos.t_ns / 1e9
    except KeyError:
        pass
    try:
        strips = rec.get(f"/{r}/floor/map/reference", "LineStrips2D:strips")
        run.ref_path = np.asarray(strips.rows[-1][0], dtype=float)
    except (KeyError, IndexError):
        pass
    if run.times:
        run.data["t"] = next(iter(run.times.values()))
    return run


def load(path: str | Path, label: str | None = None) -> Run:
    """A CSV or an .rrd (its first run), by extension."""
    path = Path(path)
    return load_rrd(path, label=label) if path.suffix == ".rrd" else load_csv(path, label)
