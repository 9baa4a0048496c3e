"""Live: the real `wmr-controller`, `wmr-planner` and `wmr-plant` (lockstep) with the dashboard
recording them, on the named scenario `figure-eight-slip` with the `fwnn-smo` controller.

Starts, on a free loopback port, the controller (configured for the scenario as the Rust
harness does: `services/closed-loop/src/procs.rs::service_config`), the dashboard (`--save`)
once the controller's liveliness token is visible, the planner on the same scenario file,
and, once the planner's token is visible too (Zenoh liveliness gets, not sleeps), the plant
with `--trace`.
Every process is a guarded child: the fixture kills whatever still runs, also when a step or
an assertion fails.

The plant's trace has the true state, slip and applied torque per step but no reference (the
plant knows none): the reference of each step comes from `wmr-eval --csv` on the same
scenario and controller (the planner's path at the step's time, whatever the controller
did). Reads the `.rrd` back and checks the path, errors, torques and slip series: one sample
per plant step (less the samples the dashboard reports lost), each equal to what the plant
applied (torque), was (pose, slip) or the planner published (errors: trace pose vs path); one
`Answer` torque per step, exactly the torque the plant applied (a watchdog stop is never
applied as an answer), the watchdog's stops apart as markers with their events. Where the run
across processes is `wmr-eval`'s run bit for bit (every step when the planner keeps ahead of
the plant), the slip estimates and the printed numbers are checked against it too. Finally
renders the recording in the real viewer (headless) once it is drawn, and checks from the
picture of each panel that the path, errors, torques and slip are drawn in it and that the
floor is y-up.

Never skipped: without the binaries it fails and says how to build them. Environment:
WMR_LIVE_SCENARIO (another scenario file). (The README's screenshot and figures come from the
demo's recording: `tests/test_demo.py`.)
"""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
import zenoh

from wmr_dashboard import cli, figures, keys, recording, series
from wmr_dashboard.pixels import is_blank, pixel_stats
from wmr_dashboard.screenshot import screenshot
from wmr_dashboard.subscriber import zenoh_config
from wmr_dashboard.tracking import tracking_errors
from wmr_dashboard.viewer_check import floor_marker, not_drawn, panel_report

REPO = Path(__file__).resolve().parents[2]
BIN = REPO / "target" / "release"
CONTROLLER, PLANNER, PLANT, EVAL = (BIN / n for n in ("wmr-controller", "wmr-planner", "wmr-plant", "wmr-eval"))
DEFAULT_CONFIG = REPO / "services" / "controller" / "config" / "default.toml"
SCENARIOS = REPO / "sim-plant" / "scenarios"
SCENARIO = "figure-eight-slip"  # the README's screenshot: a figure eight with the paper's slip
CONTROLLER_KIND = "fwnn-smo"
ROBOT = "r1"
UP_S = 30.0  # how long a process may take to come up (liveliness) or to stop


def _require_binaries() -> None:
    missing = [str(p) for p in (CONTROLLER, PLANNER, PLANT, EVAL) if not p.exists()]
    if missing:
        pytest.fail(
            f"live test needs {', '.join(missing)}: run `cargo build --release --bin wmr-controller "
            "--bin wmr-planner --bin wmr-plant --bin wmr-eval` (dashboards/test.sh does)",
            pytrace=False)


def _scenario() -> Path:
    path = Path(os.environ.get("WMR_LIVE_SCENARIO") or SCENARIOS / f"{SCENARIO}.toml")
    if not path.exists():
        pytest.fail(f"scenario {path} not found", pytrace=False)
    return path


# The controller service's configuration of a run --------------------------------------------

def _merge(base: dict, over: dict) -> None:
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(base.get(k), dict):
            _merge(base[k], v)
        else:
            base[k] = v


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        return repr(v) if math.isfinite(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"no TOML for {v!r}")


def _toml(doc: dict, prefix: tuple[str, ...] = ()) -> list[str]:
    lines = [f"[{'.'.join(prefix)}]"] if prefix else []
    lines += [f"{k} = {_toml_value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    for k, v in doc.items():
        if isinstance(v, dict):
            lines += ["", *_toml(v, (*prefix, k))]
    return lines


def _service_config(scenario: dict, kind: str, out: Path) -> Path:
    """What `wmr_loop::procs::service_config` writes: the documented defaults (`default.toml`,
    which its test keeps equal to the built-in ones) with the scenario's `[controller]`
    overrides, the controller `kind`, and the plant's period as the service's nominal period
    (`service.control_period_s`, the one source of truth the controller takes its period from,
    as `wmr-eval` uses the plant's)."""
    doc = tomllib.loads(DEFAULT_CONFIG.read_text())
    _merge(doc["controller"], scenario.get("controller", {}))
    dt = float(scenario["plant"]["dt_s"])
    doc["controller"].update(kind=kind)
    doc["service"].update(robots=[ROBOT], control_period_s=dt)
    out.write_text("\n".join(_toml(doc)) + "\n")
    return out


# Guarded children ---------------------------------------------------------------------------

class Children:
    """Every process the fixture starts; `close()` stops (then kills) whichever still runs."""

    def __init__(self, logs: Path) -> None:
        self.logs, self.procs, self.files = logs, {}, []

    def start(self, name: str, cmd: list, *, stop_signal=signal.SIGTERM, **kw) -> subprocess.Popen:
        if "stdout" not in kw:
            f = open(self.logs / f"{name}.log", "w")
            self.files.append(f)
            kw.update(stdout=f, stderr=subprocess.STDOUT)
        p = subprocess.Popen([str(c) for c in cmd], cwd=REPO, **kw)
        p.stop_signal = stop_signal
        self.procs[name] = p
        return p

    def log(self, name: str, n: int = 3000) -> str:
        path = self.logs / f"{name}.log"
        return path.read_text(errors="replace")[-n:] if path.exists() else ""

    def check_running(self, *names: str) -> None:
        for n in names:
            if self.procs[n].poll() is not None:
                pytest.fail(f"{n} exited with {self.procs[n].returncode}:\n{self.log(n)}", pytrace=False)

    def stop(self, name: str, timeout: float = UP_S) -> int | None:
        """Its stop signal, then waits; killed (and None) if it does not exit in time."""
        p = self.procs[name]
        if p.poll() is None:
            p.send_signal(p.stop_signal)
            try:
                p.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
                return None
        return p.returncode

    def close(self) -> None:
        for name in reversed(list(self.procs)):
            if self.procs[name].poll() is None:
                self.stop(name, timeout=10)
        for f in self.files:
            f.close()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_line(proc: subprocess.Popen, log: Path, needle: str, timeout: float = UP_S) -> None:
    """Until `needle` is in the process's log file (its stderr)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if needle in log.read_text(errors="replace"):
            return
        if proc.poll() is not None:
            pytest.fail(f"dashboard exited ({proc.returncode}) before {needle!r}:\n{log.read_text()[-3000:]}",
                        pytrace=False)
        time.sleep(0.05)
    pytest.fail(f"dashboard did not print {needle!r} in {timeout} s", pytrace=False)


def _wait_alive(session: zenoh.Session, key: str, children: Children, *running: str,
                timeout: float = UP_S) -> None:
    """Until a liveliness token on `key` answers a liveliness get (what `WireRecorder::
    wait_alive` does), failing at once if one of the `running` children died."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        children.check_running(*running)
        if any(r.ok is not None for r in session.liveliness().get(key, timeout=0.5)):
            return
        time.sleep(0.02)
    pytest.fail(f"no liveliness token {key} after {timeout} s", pytrace=False)


# The run ------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def live_run(tmp_path_factory):
    _require_binaries()
    tmp = tmp_path_factory.mktemp("live")
    scenario_file = _scenario()
    scenario = tomllib.loads(scenario_file.read_text())
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    env = dict(os.environ, RUST_LOG=os.environ.get("RUST_LOG", "warn"))
    timings: dict[str, float] = {}
    children = Children(tmp)
    try:
        # The one-process run of the same scenario and controller: its reference columns are
        # the planner's path at every step; its errors and slip estimates are the run's across
        # processes wherever the two are one (bit-identical in lockstep while the planner keeps
        # ahead of the plant).
        eval_csv = tmp / "eval.csv"
        ev = subprocess.run([str(EVAL), "--scenario", str(scenario_file), "--controller", CONTROLLER_KIND,
                             "--json", "--csv", str(eval_csv)],
                            capture_output=True, text=True, env=env, cwd=REPO, timeout=600)
        assert ev.returncode == 0, f"wmr-eval failed:\n{ev.stdout[-3000:]}\n{ev.stderr[-3000:]}"
        eval_summary = json.loads(ev.stdout.strip().splitlines()[-1])

        t0 = time.monotonic()
        config = _service_config(scenario, CONTROLLER_KIND, tmp / "controller.toml")
        children.start("wmr-controller", [CONTROLLER, "--config", config, "--zenoh-listen", endpoint], env=env)
        with zenoh.open(zenoh_config([endpoint], None)) as session:
            # The controller first, so that the dashboard's session connects to it at once.
            _wait_alive(session, keys.alive(ROBOT, "controller/*"), children, "wmr-controller")
            rrd, dash_log = tmp / "live.rrd", open(tmp / "wmr-dashboard.log", "w")
            children.files.append(dash_log)
            dash = children.start(
                "wmr-dashboard",
                [sys.executable, "-m", "wmr_dashboard.cli", "--save", rrd, "--robot", ROBOT,
                 "--zenoh-connect", endpoint, "--idle-exit", "3"],
                stop_signal=signal.SIGINT, stdout=subprocess.PIPE, stderr=dash_log, text=True, env=env)
            _wait_line(dash, tmp / "wmr-dashboard.log", "ready")
            # The planner publishes its first horizon as soon as the controller subscribes,
            # then declares its token.
            children.start("wmr-planner", [PLANNER, "--scenario", scenario_file, "--robot", ROBOT,
                                           "--zenoh-connect", endpoint], env=env)
            _wait_alive(session, keys.alive(ROBOT, "planner"), children, "wmr-controller", "wmr-planner")
        timings["up_s"] = time.monotonic() - t0

        t1 = time.monotonic()
        trace = tmp / "plant-trace.csv"
        plant = children.start(
            "wmr-plant",
            [PLANT, "--scenario", scenario_file, "--clock", "lockstep", "--robot", ROBOT,
             "--zenoh-connect", endpoint, "--json", "--trace", trace],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        out, err = plant.communicate(timeout=600)
        timings["plant_s"] = time.monotonic() - t1
        assert plant.returncode == 0, f"wmr-plant failed:\n{out[-3000:]}\n{err[-3000:]}"
        summary = json.loads(out.strip().splitlines()[-1])
        out, _ = dash.communicate(timeout=120)
        assert dash.returncode == 0, f"dashboard failed:\n{children.log('wmr-dashboard')}"
        dash_summary = json.loads(out.strip().splitlines()[-1])
        timings["dashboard_total_s"] = time.monotonic() - t0
        # The dashboard has stopped: now the planner and the controller (cleanly, exit 0).
        exits = {n: children.stop(n) for n in ("wmr-planner", "wmr-controller")}
        yield {"rrd": rrd, "plant": summary, "eval": eval_summary, "dashboard": dash_summary,
               "trace": trace, "eval_csv": eval_csv, "scenario": scenario, "exits": exits,
               "logs": {n: children.log(n) for n in exits}, "tmp": tmp, "timings": timings}
    finally:
        children.close()
        print("timings", timings, file=sys.stderr)


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    """Columns of a CSV with a header (empty cells: NaN) plus `t_ns`, the step's time [ns]."""
    data = np.genfromtxt(path, delimiter=",", names=True)
    cols = {n: data[n] for n in data.dtype.names}
    if "t_ns" in cols:
        cols["t_ns"] = cols["t_ns"].astype(np.int64)
    else:  # wmr-eval writes t = t_ns * 1e-9 only
        cols["t_ns"] = np.round(cols["t"] * 1e9).astype(np.int64)
    return cols


def _plant_trace(path: Path) -> dict[str, np.ndarray]:
    """Per step, the plant's own record (`wmr-plant --trace`): `step,t,t_ns,x,y,theta,eta_l,
    eta_r,omega_l,omega_r,i_l,i_r,tau_l,tau_r` (true state, slip, torque applied)."""
    return _read_csv(path)


def _at(t_ns: np.ndarray, want: np.ndarray) -> np.ndarray:
    """Indices into the (sorted) step times `t_ns` of the times `want`, all of which are steps."""
    at = np.searchsorted(t_ns, want)
    assert np.all(at < len(t_ns)) and np.array_equal(t_ns[at], want), "a time that is no plant step"
    return at


def test_processes_came_up_and_stopped_cleanly(live_run):
    assert live_run["exits"] == {"wmr-planner": 0, "wmr-controller": 0}, live_run["logs"]
    s = live_run["plant"]
    assert not s["diverged"] and s["loop"]["clock"] == "lockstep", s


STATE = ("x", "y", "theta", "eta_l", "eta_r", "omega_l", "omega_r", "i_l", "i_r")


def _same_as_eval(plant: dict, ev: dict) -> int:
    """How many first steps of the run across processes are `wmr-eval`'s, bit for bit (state
    and applied torque)."""
    assert np.array_equal(plant["t_ns"], ev["t_ns"]) and np.array_equal(plant["step"], ev["step"])
    differ = np.zeros(len(plant["t_ns"]), dtype=bool)
    for name in (*STATE, "tau_l", "tau_r"):
        differ |= plant[name] != ev[name]
    return int(np.argmax(differ)) if differ.any() else len(differ)


def test_the_run_across_processes_is_the_one_process_run(live_run):
    """The trace (what the plant did) equals `wmr-eval`'s run step for step, bit for bit.
    It does only while the planner keeps its references ahead of the lockstep plant: when it
    falls behind by more than its horizon (a loaded machine; the plant does not wait for it),
    the controller predicts the reference along its last arc and the torques leave the
    one-process run's. That is reported (xfail), not hidden; a difference from the first step
    on is a wrong configuration and fails."""
    plant, ev = _plant_trace(live_run["trace"]), _read_csv(live_run["eval_csv"])
    steps = int(live_run["plant"]["loop"]["steps"])
    assert len(plant["t_ns"]) == steps == len(ev["t_ns"]) == int(live_run["eval"]["steps"])
    same = _same_as_eval(plant, ev)
    if same < steps:
        assert same > 0, "the first step differs from wmr-eval's: not the same controller configuration"
        pytest.xfail(f"the run left wmr-eval's at step {same} (t = {plant['t'][same]:.3f} s): most likely "
                     "the planner fell behind the lockstep plant (which does not wait for it) by more "
                     "than its horizon, and the controller predicted a reference it did not hold yet")


def _expected_errors(plant: dict, ev: dict) -> dict[str, np.ndarray]:
    """Per step, the true pose of the trace against the planner's path at that step's time
    (`wmr-eval`'s reference columns: a function of time only), as `evaluate_trace` judges."""
    assert np.array_equal(plant["t_ns"], ev["t_ns"])
    e = tracking_errors(plant["x"], plant["y"], plant["theta"], ev["x_r"], ev["y_r"], ev["theta_r"])
    return dict(zip(("x_e", "y_e", "theta_e"), e))


def test_recording_has_every_series_with_one_sample_per_step(live_run):
    steps = int(live_run["plant"]["loop"]["steps"])
    plant_t = _plant_trace(live_run["trace"])["t_ns"]
    rec = recording.read(live_run["rrd"])
    lost = live_run["dashboard"]["robots"][ROBOT]["lost"]
    print("dashboard lost", lost, "controller sensor_duplicate",
          live_run["dashboard"]["robots"][ROBOT]["sensor_duplicate"], file=sys.stderr)
    assert steps > 100
    # Per-step series from the plant's truth and the controller may miss the samples Zenoh
    # dropped on the way (drop-on-congestion QoS); the dashboard counts them, and nothing else
    # may be missing.
    expect = {"torque/tau_l": lost.get("torque", 0), "torque/tau_r": lost.get("torque", 0),
              "slip/i_hat_l": lost.get("slip", 0), "slip/i_hat_r": lost.get("slip", 0),
              "slip/i_l": lost.get("truth", 0), "slip/i_r": lost.get("truth", 0)}
    for leaf, missing in expect.items():  # (the reference stream, below)
        t, _ = rec.scalars(f"/{ROBOT}/{leaf}")
        assert len(np.unique(t)) == len(t), f"{leaf}: a step twice"
        assert len(t) == steps - missing, f"{leaf}: {len(t)} samples, plant ran {steps} steps, {missing} lost"
        assert np.isin(t, plant_t).all(), leaf
    # The planner publishes reliably on the plant's grid, a horizon ahead of the robot's clock:
    # one reference per plant step, and at most a horizon of them after the last step. Its
    # first horizon goes out as soon as the controller subscribes, which may be before Zenoh
    # has routed the planner to the dashboard: those the dashboard can miss. And a planner
    # that fell behind the plant by more than its horizon skips the references already past
    # (they are never published; the run then is not wmr-eval's, see the test above). Either
    # way the dashboard counts what never arrived, and everything else is there.
    t_ref, _ = rec.scalars(f"/{ROBOT}/speed/v_r")
    assert len(np.unique(t_ref)) == len(t_ref), "a reference twice"
    dt_ns = int(np.round(float(live_run["scenario"]["plant"]["dt_s"]) * 1e9))
    within, beyond = t_ref[t_ref <= plant_t[-1]], t_ref[t_ref > plant_t[-1]]
    assert np.isin(within, plant_t).all(), "a reference off the plant's grid"
    missing = steps - len(within)
    if missing != lost.get("reference", 0):
        # The dashboard joined after the planner's first horizon went out (the known late-
        # subscriber gap: the window is re-sent only to a re-subscribing controller). Then what
        # it lacks is exactly the first references, at most one horizon (1 s) of them, and it
        # cannot count them as lost (their sequence numbers come before the first it saw).
        horizon_steps = int(round(1.0e9 / dt_ns)) + 1
        assert missing <= horizon_steps, (len(within), steps, lost)
        assert np.array_equal(within, plant_t[missing:]), "a reference lost after the first horizon"
    # Past the last step: the planner's horizon, on the grid, nothing missing.
    assert np.array_equal(beyond, plant_t[-1] + dt_ns * np.arange(1, len(beyond) + 1)), beyond[:5]
    assert len(beyond) * dt_ns <= 1.024e9, "further ahead than the controller holds references"
    plant, ev = _plant_trace(live_run["trace"]), _read_csv(live_run["eval_csv"])
    if _same_as_eval(plant, ev) == steps:  # the planner kept ahead: at most the first horizon lost
        assert np.array_equal(within, plant_t[len(plant_t) - len(within):]), "a reference lost after the first horizon"
        assert lost.get("reference", 0) <= len(beyond) + 1, (lost, len(beyond))
    # An error sample for exactly the steps whose truth and reference both arrived.
    both = np.intersect1d(rec.scalars(f"/{ROBOT}/slip/i_l")[0], t_ref)
    for name in ("x_e", "y_e", "theta_e"):
        assert np.array_equal(rec.scalars(f"/{ROBOT}/errors/{name}")[0], both), name
    # What Zenoh dropped on the way (references: above) is rare.
    assert sum(n for stream, n in lost.items() if stream != "reference") < 0.01 * steps, lost
    assert len(rec.get(f"/{ROBOT}/floor/map/robot", "Points2D:positions").rows) == steps - lost.get("truth", 0)
    assert rec.get(f"/{ROBOT}/floor/map/reference", "LineStrips2D:strips").rows


def test_control_torque_once_per_step_and_watchdog_stops_shown(live_run):
    """`tau_l/tau_r`: the `Answer` of every step, once (a repeated answer to a re-sent sample
    is not plotted again). The watchdog's `WatchdogStop` commands (zero torque, seq and t_ns of
    the last accepted sample) are on `torque/stop_watchdog`, each with its event; nothing is
    refused in a clean run, and the dashboard has stopped before the controller's shutdown."""
    steps = int(live_run["plant"]["loop"]["steps"])
    rec = recording.read(live_run["rrd"])
    lost = live_run["dashboard"]["robots"][ROBOT]["lost"].get("torque", 0)
    t, _ = rec.scalars(f"/{ROBOT}/torque/tau_l")
    assert len(np.unique(t)) == len(t) == steps - lost, "one control torque per step"
    plant_t = _plant_trace(live_run["trace"])["t_ns"]
    assert np.isin(t, plant_t).all()
    ts, stop = rec.scalars(f"/{ROBOT}/torque/stop_watchdog")
    assert len(ts) >= 1, "the controller's watchdog stops the robot once the run ends"
    assert np.all(stop == 0)
    assert ts[-1] == plant_t[-1], "the last one follows the last step"
    assert np.isin(ts, t).all() or lost, "a watchdog stop carries the last accepted sample's time"
    texts = [r[0] for r in rec.get(f"/{ROBOT}/events", "TextLog:text").rows]
    stops = [x for x in texts if x.startswith("watchdog stop")]
    assert len(stops) == len(ts), (len(ts), stops)
    assert not any("→ SafeStop" in x for x in texts if x.startswith("torque mode")), \
        "no answer in SafeStop: no numerical fault"
    for leaf in ("torque/refused", "torque/stop_shutdown"):
        with pytest.raises(KeyError):
            rec.scalars(f"/{ROBOT}/{leaf}")
    print(f"watchdog stops: {len(ts)} (of {steps} steps)", file=sys.stderr)


def test_recorded_values_are_what_the_plant_applied_and_the_controller_sent(live_run):
    rec = recording.read(live_run["rrd"])
    plant = _plant_trace(live_run["trace"])
    ev, s = _read_csv(live_run["eval_csv"]), live_run["eval"]
    same = _same_as_eval(plant, ev)
    identical = same == len(plant["t_ns"])
    # The torque the plant applied at each step is exactly the controller's answer to that
    # step's sample: a lockstep base never takes a watchdog stop for an answer (it re-sends
    # the sample and the controller repeats its answer).
    for side in ("l", "r"):
        t, tau = rec.scalars(f"/{ROBOT}/torque/tau_{side}")
        at = _at(plant["t_ns"], t)
        assert np.array_equal(tau, plant[f"tau_{side}"][at]), t[tau != plant[f"tau_{side}"][at]][:5]
    # The truth the dashboard logged (pose, slip) is the plant's state of that step.
    pos = rec.get(f"/{ROBOT}/floor/map/robot", "Points2D:positions")
    at = _at(plant["t_ns"], pos.t_ns)
    xy = np.asarray([row[0] for row in pos.rows], dtype=float)
    # Rerun stores 2D positions as f32.
    assert np.array_equal(xy, np.column_stack([plant["x"][at], plant["y"][at]]).astype(np.float32))
    for side in ("l", "r"):
        t, v = rec.scalars(f"/{ROBOT}/slip/i_{side}")
        assert np.array_equal(v, plant[f"i_{side}"][_at(plant["t_ns"], t)]), side
    # The slip estimates are the controller's of that step: the one-process run's, over the
    # steps where the two runs are one (all of them unless the planner fell behind).
    for side in ("l", "r"):
        t, v = rec.scalars(f"/{ROBOT}/slip/i_hat_{side}")
        keep = t < plant["t_ns"][same - 1] + 1 if same else np.zeros(len(t), dtype=bool)
        want = ev[f"i_hat_{side}"][_at(ev["t_ns"], t[keep])]
        assert np.array_equal(v[keep], want), (side, t[keep][v[keep] != want][:5])
    # Tracking errors: the dashboard's (truth k vs reference k, in numpy) are the trace's pose
    # against the path at every step that reached it, and so are their max and RMS ...
    want_e = _expected_errors(plant, ev)
    eval_from_ns = float(s["eval_from_s"]) * 1e9
    everything = plant["t_ns"] >= eval_from_ns - 1
    for name in ("x_e", "y_e", "theta_e"):
        t, v = rec.scalars(f"/{ROBOT}/errors/{name}")
        at = _at(plant["t_ns"], t)
        assert np.allclose(v, want_e[name][at], rtol=1e-12, atol=1e-15), name
        got = t >= eval_from_ns - 1
        want = want_e[name][at[got]]
        assert np.max(np.abs(v[got])) == pytest.approx(np.max(np.abs(want)), rel=1e-12), name
        assert np.sqrt(np.mean(v[got] ** 2)) == pytest.approx(np.sqrt(np.mean(want ** 2)), rel=1e-9), name
        # ... and, for the same run, what wmr-eval printed (its CSV's errors are the same).
        if identical:
            assert np.allclose(want_e[name], ev[name], rtol=1e-12, atol=1e-15), name
            assert np.max(np.abs(ev[name][everything])) == pytest.approx(s["max_abs"][name], rel=1e-12)
            assert np.sqrt(np.mean(ev[name][everything] ** 2)) == pytest.approx(s["rms"][name], rel=1e-9)
            if got.sum() == everything.sum():  # nothing lost: the printed numbers directly
                assert np.max(np.abs(v[got])) == pytest.approx(s["max_abs"][name], rel=1e-12), name
                assert np.sqrt(np.mean(v[got] ** 2)) == pytest.approx(s["rms"][name], rel=1e-9), name
    # The torque peak is over t >= 0.5 s (services/closed-loop/src/evaluate.rs).
    t, tl = rec.scalars(f"/{ROBOT}/torque/tau_l")
    _, tr = rec.scalars(f"/{ROBOT}/torque/tau_r")
    late, plant_late = t >= 0.5e9 - 1, plant["t_ns"] >= 0.5e9 - 1
    peak = max(np.max(np.abs(tl[late])), np.max(np.abs(tr[late])))
    plant_peak = max(np.max(np.abs(plant["tau_l"][plant_late])), np.max(np.abs(plant["tau_r"][plant_late])))
    assert peak <= plant_peak
    if len(t) == len(plant["t_ns"]):
        assert peak == plant_peak
    if identical:
        assert plant_peak == pytest.approx(s["torque"]["peak"], rel=1e-9)


def test_screenshot_of_the_viewer_shows_the_data(live_run):
    """The real viewer, headless, once the recording is drawn: the path, errors, torques and
    slip each drawn across their panel (by series colour; `test_viewer_check` shows the same
    check fails on empty panels), the robot marker where the plant's last pose is on a y-up
    floor, and a picture small enough for the README."""
    tmp = live_run["tmp"]
    cap = screenshot(live_run["rrd"], tmp / "viewer.png", size="1600x900", max_size=1600,
                     views_dir=tmp / "views")
    live_run["timings"].update({f"screenshot_{k}": round(v, 2) for k, v in cap.timings.items()})
    stats = pixel_stats(cap.viewer)
    assert not is_blank(cap.viewer), stats
    report = panel_report(cap.views, ROBOT)
    print("screenshot column coverage", report, file=sys.stderr)
    assert not not_drawn(report), report
    plant = _plant_trace(live_run["trace"])
    x, y = plant["x"], plant["y"]
    want = ((x[-1] - x.min()) / np.ptp(x), (y[-1] - y.min()) / np.ptp(y))
    got = floor_marker(cap.views[f"/{ROBOT}/floor"])
    assert got is not None, "no robot marker on the floor"
    assert abs(got[0] - want[0]) < 0.1 and abs(got[1] - want[1]) < 0.1, (got, want)
    assert stats["shape"][1] <= 1600 and cap.viewer.stat().st_size < 300_000, (stats, cap.viewer.stat())
    made = figures.make_figures([series.load(live_run["rrd"], "fwnn-smo (live)")], tmp / "fig")
    assert any(p.name == "path.png" for p in made)


def test_figures_from_the_plant_trace_and_the_eval_csv(live_run, tmp_path, capsys):
    """`figures` on `wmr-eval --csv` draws every figure; on a plant trace (no reference) what
    the trace has, and it says that the errors need wmr-eval's CSV or a recording."""
    made = figures.make_figures([series.load(live_run["eval_csv"], "fwnn-smo")], tmp_path / "eval")
    assert {p.name for p in made} == {"path.png", "errors.png", "speeds.png", "slip.png", "torques.png",
                                      "summary.md"}
    trace = series.load(live_run["trace"])
    assert trace.note and "wmr-eval" in trace.note
    assert not trace.has("x_e") and trace.has("tau_l") and trace.has("i_l") and trace.has("v")
    made = figures.make_figures([trace], tmp_path / "trace")
    assert {p.name for p in made} == {"path.png", "speeds.png", "slip.png", "torques.png"}
    capsys.readouterr()
    assert cli.main(["figures", str(live_run["trace"]), "--out", str(tmp_path / "cli")]) == 0
    err = capsys.readouterr().err
    assert "plant-trace.csv" in err and "wmr-eval --scenario" in err, err
