"""Figures and the summary of a Monte-Carlo sweep: the CSV of `wmr-eval --sweep FILE --out CSV`.

The CSV has one row per run: `run,controller,<the varied parameters…>,diverged,` then the
metrics `max_x_e_m, max_y_e_m, max_theta_e_rad, rms_y_e_m, max_cross_track_m, max_slip_err,
torque_peak_nm` ([m], [m], [rad], [m], [m], [1], [N·m]) and `wall_s`. `is_sweep_csv` knows it
by that header; rows of several files (shards) are merged.

`sweep.png`: per metric, the empirical CDF of each controller's runs (fraction of runs with
an error at most x), log x axis where the values span more than two decades, each
controller's divergence count in its legend entry; B/W-readable line styles as in `figures`.
`sweep.md`: per controller, runs, diverged and p50 / p95 / max of each metric, computed as
`wmr-eval --sweep` does (nearest rank over every run of the controller, Rust's `{:.3e}`), so
its table rows are the ones `wmr-eval --sweep` prints.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .numfmt import rust_e

METRICS = ["max_x_e_m", "max_y_e_m", "max_theta_e_rad", "rms_y_e_m", "max_cross_track_m",
           "max_slip_err", "torque_peak_nm"]
AXIS_LABELS = {
    "max_x_e_m": "max |x_e| [m]", "max_y_e_m": "max |y_e| [m]", "max_theta_e_rad": "max |θ_e| [rad]",
    "rms_y_e_m": "RMS y_e [m]", "max_cross_track_m": "max cross-track error [m]",
    "max_slip_err": "max slip-estimate error [1]", "torque_peak_nm": "peak |τ| [N·m]",
}
LOG_SPAN = 100.0  # a metric whose positive values span more than this ratio gets a log axis


@dataclass
class Row:
    """One run of a sweep."""

    run: int
    controller: str
    diverged: bool
    metrics: dict[str, float]


def is_sweep_csv(path: str | Path) -> bool:
    """Whether the file's header is that of `wmr-eval --sweep --out`."""
    try:
        with open(path, newline="") as f:
            head = f.readline().strip().split(",")
    except (OSError, UnicodeDecodeError):
        return False
    return (head[:2] == ["run", "controller"] and head[-1] == "wall_s"
            and head[-1 - len(METRICS):-1] == METRICS and "diverged" in head)


def read_rows(paths) -> list[Row]:
    """The rows of one or more sweep CSVs (merged)."""
    rows = []
    for path in paths:
        if not is_sweep_csv(path):
            raise ValueError(f"{path}: not a wmr-eval --sweep CSV (header)")
        with open(path, newline="") as f:
            for rec in csv.DictReader(f):
                rows.append(Row(int(rec["run"]), rec["controller"], rec["diverged"] == "true",
                                {m: float(rec[m]) for m in METRICS}))
    return rows


def _total_key(x: float):
    """Rust's f64::total_cmp order for the values a sweep writes (NaN after +inf)."""
    return (1, 0.0) if math.isnan(x) else (0, x)


def rank(sorted_values: list[float], q: float) -> float:
    """Nearest-rank percentile `q` (0-1), as `wmr_loop::sweep::table::rank`."""
    n = len(sorted_values)
    k = min(max(math.ceil(q * n), 1), n)
    return sorted_values[k - 1]


def summarise(rows: list[Row]) -> dict[str, dict]:
    """Per controller (sorted by name): runs, diverged, per metric (p50, p95, max)."""
    by: dict[str, list[Row]] = {}
    for r in rows:
        by.setdefault(r.controller, []).append(r)
    out = {}
    for c in sorted(by):
        rs = by[c]
        spreads = {}
        for m in METRICS:
            v = sorted((r.metrics[m] for r in rs), key=_total_key)
            spreads[m] = (rank(v, 0.5), rank(v, 0.95), v[-1])
        out[c] = {"runs": len(rs), "diverged": sum(r.diverged for r in rs), "metrics": spreads}
    return out


def render(name: str, summary: dict[str, dict]) -> str:
    """The Markdown table `wmr-eval --sweep` prints (same header, rows and number format)."""
    out = f"sweep {name}: p50 / p95 / max per controller\n\n"
    out += "| controller | runs | diverged |" + "".join(f" {m} |" for m in METRICS) + "\n"
    out += "|---|---|---|" + "---|" * len(METRICS) + "\n"
    for c, s in summary.items():
        out += f"| {c} | {s['runs']} | {s['diverged']} |"
        for m in METRICS:
            out += " " + " / ".join(rust_e(x, 3) for x in s["metrics"][m]) + " |"
        out += "\n"
    return out


def sweep_figure(rows: list[Row], summary: dict[str, dict], out: Path, title: str) -> Path:
    """The ECDF of every metric per controller (see the module doc)."""
    from . import figures
    plt = figures.plt

    fig, axes = plt.subplots(2, 4, figsize=(12.5, 5.8))
    flat = axes.ravel()
    for ax, m in zip(flat, METRICS):
        pos = [r.metrics[m] for r in rows if math.isfinite(r.metrics[m]) and r.metrics[m] > 0]
        log = bool(pos) and max(pos) / min(pos) > LOG_SPAN
        for i, c in enumerate(summary):
            v = np.sort([r.metrics[m] for r in rows if r.controller == c and math.isfinite(r.metrics[m])])
            if log:
                v = v[v > 0]
            if not len(v) or (m == "max_slip_err" and not np.any(v)):
                continue  # (a controller without a slip observer has no slip estimate)
            frac = np.arange(1, len(v) + 1) / len(v)
            st = figures.style(i, len(v))
            ax.step(v, frac, where="post", label=f"{c} ({summary[c]['diverged']}/{summary[c]['runs']} "
                    "diverged)", **st)
        if log:
            ax.set_xscale("log")
        ax.set(xlabel=AXIS_LABELS[m], ylabel="fraction of runs ≤ x [1]", ylim=(0, 1.02))
    handles, labels = flat[0].get_legend_handles_labels()
    flat[-1].axis("off")
    flat[-1].legend(handles, labels, loc="center", title="controller (diverged / runs)", frameon=False)
    total = sum(s["diverged"] for s in summary.values())
    fig.suptitle(f"{title}: error distributions per controller, {len(rows)} runs, {total} diverged")
    return figures._save(fig, out)


def make_sweep_figures(paths, out_dir: Path) -> list[Path]:
    """`sweep.png` and `sweep.md` from sweep CSV files; returns the files written."""
    paths = [Path(p) for p in paths]
    rows = read_rows(paths)
    if not rows:
        raise ValueError(f"{', '.join(map(str, paths))}: no runs")
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = summarise(rows)
    name = paths[0].stem if len(paths) == 1 else f"{paths[0].stem} + {len(paths) - 1} more"
    md = out_dir / "sweep.md"
    md.write_text(render(name, summary))
    return [sweep_figure(rows, summary, out_dir / "sweep.png", name), md]
