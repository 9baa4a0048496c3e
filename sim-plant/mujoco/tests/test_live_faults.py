"""Live lockstep with a real base's faults (`docs/sim-faults.md`): the real `wmr-controller`
(fwnn-smo, default `[service]`: 5-period watchdog) and `wmr-planner` against this plant on
`sim-plant/scenarios/dry-circle-lab.toml` (10 s), once as it is and once with a lossy, jittery
link and wheels 5 % larger than the controller's model:

    [plant.link]   loss_prob = 0.008, burst_max = 4, jitter_s = 0.0001
    [plant.wheels] radius_scale = [1.05, 1.05]

Both runs go once (module fixture). Checked: no divergence, every period recorded, exactly the
samples the seeded link delivers reach the controller and are accepted (the loss pattern is
recomputed here from the same streams), and every reset of the controller's dynamic state
is one the service's rule predicts from the delivered stamps (a gap on the plant clock longer
than max(watchdog, controller.dt_max) = 20 ms: shorter gaps are lost samples the controller
bridges). Measured (this machine, deterministic in lockstep): max position error after 2 s
0.354 mm clean, 0.36 mm with the faults, no reset.

(Before the service's rule was widened from the 5-period watchdog to dt_max, a burst of 4
lost samples plus ±0.1 ms jitter exceeded 5 periods half the time and bursts chain — two runs of
7 with seed 1 — so the faulty run had 8 resets of 1–2 mm each: 1.99 mm.)

The wall-clock watchdog trips in lockstep whenever the machine stalls the plant for more than
5 ms (3–13 per 10 s run here on 2 shared cores, also in the clean run). In lockstep such a trip
is harmless (no reset, `docs/service.md`), and it is counted, not asserted.
"""

from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from conftest import REPO
from test_live import arc_reference, run_live_scenario
from wmr_mujoco.faults import SampleLink
from wmr_mujoco.scenario import load_scenario
from wmr_mujoco.sensors import Measurement

pytestmark = pytest.mark.live
LAB = REPO / "sim-plant" / "scenarios" / "dry-circle-lab.toml"
DURATION_S = 10.0
FAULTS = """
[plant.link]
loss_prob = 0.008
burst_max = 4
jitter_s = 0.0001

[plant.wheels]
radius_scale = [1.05, 1.05]
"""
KIND = "fwnn-smo"
WATCHDOG_PERIODS = 5  # the service's default (services/controller/src/config.rs)
DT_MAX_S = 0.02  # controller.dt_max, default (services/control/src/config.rs)
LOG = "warn,wmr_controller=info"  # the controller's mode changes and clock-jump resets


def _scenario(tmp: Path, faults: bool) -> Path:
    text = LAB.read_text()
    assert "duration_s = 20.0" in text
    text = text.replace("duration_s = 20.0", f"duration_s = {DURATION_S!r}")
    path = tmp / ("dry-circle-lab-faults.toml" if faults else "dry-circle-lab.toml")
    path.write_text(text + (FAULTS if faults else ""))
    return path


def delivered(scenario: Path) -> tuple[np.ndarray, np.ndarray]:
    """(seq, t_ns) of every sample the scenario's seeded link delivers, in order: the plant's
    link run alone (`MujocoPlant.sample` stamps, then delivers, once per period)."""
    spec = load_scenario(scenario)
    link, dt_ns = SampleLink(spec.link, spec.seed), spec.dt_ns()
    seq, stamps = [], []
    for k in range(spec.steps()):
        m = link.deliver(Measurement(0, 0, 0, 0, 0, 0, 0, 0, t_ns=link.stamp(k * dt_ns)))
        if m is not None:
            seq.append(max(0, k - spec.link.latency_periods))
            stamps.append(m.t_ns)
    return np.asarray(seq), np.asarray(stamps)


def _run(tmp: Path, faults: bool) -> dict:
    d = tmp / ("faults" if faults else "clean")
    d.mkdir()
    scenario = _scenario(d, faults)
    doc = tomllib.loads(scenario.read_text())
    summary, tr, ctrl = run_live_scenario(d, KIND, scenario, rust_log=LOG)
    xr, yr = arc_reference(tr["t"], doc["planner"]["path"])
    err = np.hypot(xr - tr["x"], yr - tr["y"])
    after = tr["t"] >= doc["eval_from_s"]
    log = re.sub(r"\x1b\[[0-9;]*m", "", (d / "wmr-controller.log").read_text(errors="replace"))
    seq, stamps = delivered(scenario)
    gaps = np.diff(stamps)
    # The service's clock-jump rule: a plant-clock gap > max(watchdog, controller.dt_max).
    watchdog_ns = round(max(WATCHDOG_PERIODS * doc["plant"]["dt_s"], DT_MAX_S) * 1e9)
    runs = np.diff(seq) - 1  # losses between consecutive deliveries
    lp = summary["loop"]
    r = dict(summary=summary, loop=lp, ctrl=ctrl, tr=tr, e_max=float(err[after].max()),
             e_rms=float(np.sqrt(np.mean(err[after] ** 2))), published=lp["rtt"]["n"],
             resets=log.count("sensor clock jumped"), seq=seq,
             predicted_resets=int(np.sum(gaps > watchdog_ns)),
             longest_run=int(runs.max(initial=0)),
             trips_mid_run=[int(s) for s in re.findall(r"sensor watchdog.*?last_seq=(\d+)", log)][:-1])
    print(f"\nlive {KIND} dry-circle-lab {'faults' if faults else 'clean'}: max position error "
          f"after {doc['eval_from_s']} s {r['e_max'] * 1e3:.3f} mm (rms {r['e_rms'] * 1e3:.3f} mm), "
          f"max |τ| {np.abs([tr['tau_l'], tr['tau_r']]).max():.2f} N·m; {lp['steps']} periods, "
          f"{r['published']} samples published ({lp['steps'] - r['published']} lost, longest run "
          f"{r['longest_run']}), controller accepted {ctrl['counters']['sensor_accepted']}, "
          f"{r['resets']} clock-jump resets (predicted {r['predicted_resets']}), "
          f"{len(r['trips_mid_run'])} wall-clock watchdog trips mid-run (after samples "
          f"{r['trips_mid_run'][:5]}...); {lp['steps_per_s']:.0f} steps/s, {lp['retransmits']} retransmits",
          file=sys.stderr)
    return r


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict]:
    tmp = tmp_path_factory.mktemp("live-faults")
    return {"clean": _run(tmp, False), "faults": _run(tmp, True)}


def test_a_lossy_jittery_link_and_larger_wheels_run_against_the_real_controller(runs):
    steps = round(DURATION_S * 1000)
    for name, r in runs.items():
        s, lp, ctrl, tr = r["summary"], r["loop"], r["ctrl"], r["tr"]
        assert not s["diverged"] and lp["steps"] == len(tr["t"]) == steps, name
        assert np.all(np.diff(tr["step"]) == 1), "the plant records every period, lost or not"
        assert lp["rejected"] == 0
        # Exactly the samples of the seeded link were published, each accepted once.
        c = ctrl["counters"]
        assert r["published"] == len(r["seq"]) == c["sensor_accepted"], (name, c)
        assert c["stale_sequence"] == c["non_finite"] == c["out_of_range"] == c["reserved_bits"] == 0
        assert ctrl["status"]["seq"] == r["seq"][-1]
        # Every reset is the service's rule on the plant clock (gap > 20 ms); the
        # wall-clock trips of a stalled lockstep plant reset nothing.
        assert r["resets"] == r["predicted_resets"], name
        # The last trip: the silence after the plant's last sample.
        assert ctrl["reason"] == "SensorTimeout"
    clean, faulty = runs["clean"], runs["faults"]
    assert clean["published"] == steps and clean["resets"] == 0
    assert clean["e_max"] < 1.0e-3  # measured 0.354 mm (the t = 2 s transient)
    # Expected lost fraction E[L]/((1 − p)/p + E[L]) = 2.5/126.5 = 1.98 % (measured 2.14 %).
    lost = 1 - faulty["published"] / steps
    assert 0.01 < lost < 0.04, lost
    assert faulty["resets"] == 0  # bursts of ≤ 7 lost samples are bridged, not reset


def test_the_faults_cost_at_most_twice_the_clean_error(runs):
    clean, faulty = runs["clean"], runs["faults"]
    bound = 2 * clean["e_max"] + 5e-4
    print(f"\nclean {clean['e_max'] * 1e3:.3f} mm, faults {faulty['e_max'] * 1e3:.3f} mm, "
          f"bound {bound * 1e3:.3f} mm", file=sys.stderr)
    assert faulty["e_max"] < bound
