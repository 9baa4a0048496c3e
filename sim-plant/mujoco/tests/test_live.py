"""Live lockstep: the real `wmr-controller` (each kind, 5 N·m torque limit) and `wmr-planner`
against this plant on the paper's circle on a dry floor, lab sensors (`scenarios/
dry-circle.toml` with the profile switched, 5 s): every process a guarded child, the plant's
trace judged against the planner's path formula. Needs `target/release/wmr-controller` and `wmr-planner`: without them
it is skipped on a developer's machine and fails in CI (env `CI` set).

Environment: WMR_MUJOCO_LIVE_KIND (force one controller kind), WMR_MUJOCO_LIVE_SENSORS (`ideal`).
"""

from __future__ import annotations

import json
import math
import os
import socket
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
import zenoh
from wmr_dashboard import keys

from wmr_mujoco.link import zenoh_config

from conftest import REPO, SCENARIOS

pytestmark = pytest.mark.live
BIN = REPO / "target" / "release"
SCENARIO = SCENARIOS / "dry-circle.toml"
ROBOT = "r1"
UP_S = 30.0


def _binaries() -> tuple[Path, Path]:
    ctrl, planner = BIN / "wmr-controller", BIN / "wmr-planner"
    missing = [str(p) for p in (ctrl, planner) if not p.exists()]
    if missing:
        msg = f"needs {', '.join(missing)}: cargo build --release --bin wmr-controller --bin wmr-planner"
        if os.environ.get("CI"):
            pytest.fail(msg, pytrace=False)
        pytest.skip(msg)
    return ctrl, planner


def _free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def _scenario(tmp: Path, sensors: str) -> Path:
    text = SCENARIO.read_text()
    if sensors != "ideal":
        text = text.replace('profile = "ideal"', f'profile = "{sensors}"')
    path = tmp / SCENARIO.name
    path.write_text(text)
    return path


SCENARIO_TORQUE_LIMIT = 3.0  # a scenario's default [controller] torque_limit (ControllerConfig)


def _controller_config(scenario: Path, kind: str, out: Path) -> Path:
    """Every key optional: the defaults, plus the robot, the plant's period, the kind and the
    scenario's `[controller] torque_limit`, 3 N·m when the scenario has none (what
    `procs::service_config` sets here)."""
    doc = tomllib.loads(scenario.read_text())
    dt = doc["plant"]["dt_s"]
    limit = float(doc.get("controller", {}).get("torque_limit", SCENARIO_TORQUE_LIMIT))
    out.write_text(f'[service]\nrobots = ["{ROBOT}"]\ncontrol_period_s = {dt!r}\n\n'
                   f'[controller]\nkind = "{kind}"\ntorque_limit = {limit!r}\n')
    return out


class Children:
    """Started processes, stopped (then killed) on close."""

    def __init__(self, logs: Path) -> None:
        self.logs, self.procs = logs, {}

    def start(self, name: str, cmd: list, **kw) -> subprocess.Popen:
        if "stdout" not in kw:
            kw.update(stdout=open(self.logs / f"{name}.log", "w"), stderr=subprocess.STDOUT)
        self.procs[name] = p = subprocess.Popen([str(c) for c in cmd], cwd=REPO, **kw)
        return p

    def log(self, name: str) -> str:
        f = self.logs / f"{name}.log"
        return f.read_text(errors="replace")[-3000:] if f.exists() else ""

    def close(self) -> None:
        for p in reversed(list(self.procs.values())):
            if p.poll() is None:
                p.terminate()
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()


def _wait_alive(session: zenoh.Session, key: str, children: Children) -> None:
    end = time.monotonic() + UP_S
    while time.monotonic() < end:
        for name, p in children.procs.items():
            if p.poll() is not None:
                pytest.fail(f"{name} exited with {p.returncode}:\n{children.log(name)}", pytrace=False)
        if any(r.ok is not None for r in session.liveliness().get(key, timeout=0.5)):
            return
        time.sleep(0.02)
    pytest.fail(f"no liveliness token {key} after {UP_S} s", pytrace=False)


def arc_reference(t: np.ndarray, path: dict) -> tuple[np.ndarray, np.ndarray]:
    """The planner's `kind = "arc"` path at times t (services/planner/src/path.rs)."""
    x0, y0, th0, v, w = (path[k] for k in ("x0", "y0", "theta0", "v", "w"))
    th = th0 + w * t
    return x0 + v / w * (np.sin(th) - math.sin(th0)), y0 - v / w * (np.cos(th) - math.cos(th0))


def run_live(tmp: Path, kind: str, sensors: str) -> tuple[dict, dict[str, np.ndarray]]:
    """Controller, planner, then the plant in lockstep; the plant's summary and trace."""
    summary, trace, _ = run_live_scenario(tmp, kind, _scenario(tmp, sensors))
    return summary, trace


def controller_state(session: zenoh.Session) -> dict:
    """The controller's answer on its `config` queryable (mode, watchdog_trips, counters,
    status, config: `services/controller/src/server.rs`, `describe`)."""
    for r in session.get(f"wmr/{ROBOT}/config", timeout=5.0):
        if r.ok is not None:
            return json.loads(r.ok.payload.to_string())
    pytest.fail("the controller did not answer its config query after the run", pytrace=False)


def run_live_scenario(tmp: Path, kind: str, scenario: Path,
                      rust_log: str | None = None) -> tuple[dict, dict[str, np.ndarray], dict]:
    """Controller, planner, then the plant in lockstep on `scenario`; the plant's summary, its
    trace and the controller's state after the run (`controller_state`). The controller's log
    is `tmp/wmr-controller.log` (RUST_LOG `rust_log`, else the environment's, else warn)."""
    ctrl, planner = _binaries()
    endpoint = _free_endpoint()
    env = dict(os.environ, RUST_LOG=rust_log or os.environ.get("RUST_LOG", "warn"))
    children = Children(tmp)
    try:
        config = _controller_config(scenario, kind, tmp / "controller.toml")
        children.start("wmr-controller", [ctrl, "--config", config, "--zenoh-listen", endpoint], env=env)
        with zenoh.open(zenoh_config([endpoint], [], None)) as session:
            _wait_alive(session, keys.alive(ROBOT, "controller/*"), children)
            children.start("wmr-planner", [planner, "--scenario", scenario, "--robot", ROBOT,
                                           "--zenoh-connect", endpoint], env=env)
            _wait_alive(session, keys.alive(ROBOT, "planner"), children)
            trace = tmp / "trace.csv"
            plant = children.start("wmr-mujoco-plant", [
                sys.executable, "-m", "wmr_mujoco.cli", "--scenario", scenario, "--clock",
                "lockstep", "--robot", ROBOT, "--zenoh-connect", endpoint, "--json", "--trace",
                trace], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
            out, err = plant.communicate(timeout=300)
            assert plant.returncode == 0, f"plant failed ({plant.returncode}):\n{out[-3000:]}\n{err[-3000:]}"
            state = controller_state(session)
        data = np.genfromtxt(trace, delimiter=",", names=True)
        return json.loads(out.strip().splitlines()[-1]), {n: data[n] for n in data.dtype.names}, state
    finally:
        children.close()


@pytest.mark.parametrize("kind", ["fwnn-smo", "fwnn", "asmc"])
def test_lockstep_against_the_real_controller_tracks_the_circle(tmp_path: Path, kind: str):
    """The issue's dry-floor check: lab-grade sensor noise, no controller diverges, every one
    (fwnn-smo required by the issue, ≤ 5 mm) within a few tenths of a millimetre after 2 s."""
    kind = os.environ.get("WMR_MUJOCO_LIVE_KIND", kind)
    sensors = os.environ.get("WMR_MUJOCO_LIVE_SENSORS", "lab")
    summary, tr = run_live(tmp_path, kind, sensors)
    path = tomllib.loads(SCENARIO.read_text())["planner"]["path"]
    xr, yr = arc_reference(tr["t"], path)
    err = np.hypot(xr - tr["x"], yr - tr["y"])
    after = tr["t"] >= 2.0
    e_max = float(err[after].max())
    lp = summary["loop"]
    print(f"live {kind}/{sensors}: max position error after 2 s {e_max * 1e3:.3f} mm, "
          f"max |τ| {np.abs([tr['tau_l'], tr['tau_r']]).max():.2f} N·m, max |slip| "
          f"{np.abs([tr['i_l'], tr['i_r']]).max():.2e}, {lp['steps_per_s']:.0f} steps/s, "
          f"rtt p50 {lp['rtt']['p50_us']:.0f} µs, {lp['retransmits']} retransmits", file=sys.stderr)
    assert not summary["diverged"] and lp["steps"] == len(tr["t"]) == 5000
    assert lp["rejected"] == 0
    assert np.all(np.diff(tr["step"]) == 1)
    # Measured 0.2–0.35 mm for all three kinds over 20 s (wmr-demo --plant mujoco,
    # dry-circle-lab): ~4×, well inside the 5 mm.
    assert e_max < 1.5e-3
