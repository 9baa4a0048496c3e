"""Offline: several runs on one robot, one after another, each clock starting at 0 (what
`wmr-demo --dashboard` sends), separated by run markers into their own subtrees.

The real `LiveDashboard` loop without Zenoh: synthetic payloads of two runs pushed into its
inbox with a `run NAME` marker (as its stdin reader does, the demo starting the run only once
the dashboard answered) or a controller liveliness marker (`--split-runs`) between them, pumped
into a real `.rrd`, read back. Every series of every run holds that run's samples only, time
strictly increasing; `figures` draws one line per run. A `run` marker waits until no sample has
come for `QUIET_S`, and the previous run's stragglers queued behind it stay the previous run's.
"""

from __future__ import annotations

import time

import numpy as np

from wmr_dashboard import figures, recording, series, synthetic, viewer
from wmr_dashboard.blueprint import dashboard_blueprint
from wmr_dashboard.subscriber import QUIET_S, LiveDashboard, Options

STEPS = 600


def _two_runs(tmp_path, marker, opts: Options, stragglers: int = 0):
    """Two runs; with `stragglers`, the last samples of the first run come after the second
    run's marker (before quiet)."""
    path = tmp_path / "runs.rrd"
    rec = viewer.open_recording(save=path, blueprint=dashboard_blueprint(["r1"], opts.runs or []))
    dash = LiveDashboard(rec, opts)
    old = time.monotonic_ns() - 10**9  # arrival long enough ago: quiet
    for run in range(2):
        payloads = list(synthetic.run(steps=STEPS))
        late = payloads[len(payloads) - stragglers:] if run == 0 and stragglers else []
        dash.inbox.push_marker(old, marker(run))
        if run == 1:
            for key, payload in held:
                dash.inbox.push(old, key, payload)
        dash._pump()
        for key, payload in payloads[: len(payloads) - len(late)]:
            dash.inbox.push(old, key, payload)
        held = late
    dash._pump()
    rec.flush()
    rec.disconnect()
    return path, dash


def _check(path, names):
    rec = recording.read(path)
    assert series.run_roots(rec) == [f"/r1/{n}" for n in names]
    for name in names:
        t, _ = rec.scalars(f"/r1/{name}/torque/tau_l")
        assert np.array_equal(t, np.arange(STEPS) * 1_000_000), (name, len(t))
        t, _ = rec.scalars(f"/r1/{name}/errors/y_e")
        assert len(t) == STEPS and np.all(np.diff(t) > 0)
    runs = series.load_all(path)
    assert [r.label for r in runs] == names
    return runs


def test_named_runs_from_markers(tmp_path):
    names = ["fwnn-smo", "asmc"]
    path, dash = _two_runs(tmp_path, lambda i: ("run", names[i]),
                           Options(robots=["r1"], runs=names, runs_stdin=True))
    runs = _check(path, names)
    assert set(dash.summary()["robots"]) == {"r1/fwnn-smo", "r1/asmc"}
    made = figures.make_figures(runs, tmp_path / "fig")
    drawn = figures.lines_of(tmp_path / "fig" / "errors.png")
    for ax in drawn["axes"]:
        assert [ln["label"] for ln in ax["lines"]] == names and all(ln["x_increasing"] for ln in ax["lines"])
    assert any(p.name == "summary.md" for p in made)


def test_the_previous_runs_stragglers_stay_in_it(tmp_path):
    names = ["fwnn", "asmc"]
    path, _ = _two_runs(tmp_path, lambda i: ("run", names[i]),
                        Options(robots=["r1"], runs=names, runs_stdin=True), stragglers=40)
    _check(path, names)


def test_a_run_marker_waits_for_quiet(tmp_path, capsys):
    rec = viewer.open_recording(save=tmp_path / "q.rrd", blueprint=dashboard_blueprint(["r1"], ["a"]))
    dash = LiveDashboard(rec, Options(robots=["r1"], runs=["a"], runs_stdin=True))
    key, payload = next(iter(synthetic.run(steps=1)))
    dash.inbox.push(time.monotonic_ns(), key, payload)
    dash.inbox.push_marker(time.monotonic_ns(), ("run", "a"))
    dash._pump()
    assert dash.run_name is None and "run a" not in capsys.readouterr().out
    time.sleep(QUIET_S + 0.05)
    dash._pump()
    assert dash.run_name == "a" and "run a" in capsys.readouterr().out
    rec.disconnect()


def test_split_runs_on_a_new_controller(tmp_path):
    key = "wmr/r1/alive/controller/abc"
    path, _ = _two_runs(tmp_path, lambda i: ("alive", key, True), Options(robots=["r1"], split_runs=True))
    _check(path, ["run-1", "run-2"])


def test_a_marker_waits_for_the_samples_before_it():
    from wmr_dashboard.batcher import Inbox

    inbox = Inbox()
    samples = list(synthetic.run(steps=2))
    for key, payload in samples[:3]:
        inbox.push(0, key, payload)
    inbox.push_marker(1, ("run", "b"))
    for key, payload in samples[3:]:
        inbox.push(2, key, payload)
    before = inbox.drain()
    assert sum(len(v) for b in before.values() for v in b.messages.values()) == 3
    assert inbox.drain() == {} and inbox.take_marker() == ("run", "b") and inbox.take_marker() is None
    assert sum(len(v) for b in inbox.drain().values() for v in b.messages.values()) == len(samples) - 3
