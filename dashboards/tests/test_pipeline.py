"""Offline pipeline: encoded payloads -> batcher -> Rerun logging -> .rrd -> read back -> figures.

Uses `wmr_dashboard.synthetic` as the message source (no network); the live test does the
same with the real Rust processes.
"""

from __future__ import annotations

import csv

import numpy as np
import pytest

from wmr_dashboard import batcher, blueprint, figures, recording, rerun_log, series, synthetic, viewer
from wmr_dashboard.codec import decode
from wmr_dashboard.tracking import tracking_errors, wrap_angle

STEPS = 1500


@pytest.fixture(scope="module")
def rrd(tmp_path_factory):
    path = tmp_path_factory.mktemp("rrd") / "synthetic.rrd"
    rec = viewer.open_recording(save=path, blueprint=blueprint.dashboard_blueprint(["r1"]))
    inbox, loggers = batcher.Inbox(), {}
    for i, (key, payload) in enumerate(synthetic.run(steps=STEPS)):
        inbox.push(i, key, payload)
        if i % 997 == 0:  # batches that split messages of one step
            for robot, b in inbox.drain().items():
                loggers.setdefault(robot, rerun_log.RobotLogger(rec, robot)).log(b)
    inbox.push(0, "wmr/r1/torque", b"garbage!")
    for robot, b in inbox.drain().items():
        loggers.setdefault(robot, rerun_log.RobotLogger(rec, robot)).log(b)
    rec.flush()
    rec.disconnect()
    assert loggers["r1"].rejected == {"BadMagic": 1}
    return path


def _truth():
    return [decode(p) for k, p in synthetic.run(steps=STEPS) if k.endswith("/truth")]


def test_every_series_has_one_sample_per_step(rrd):
    rec = recording.read(rrd)
    for leaf in ("errors/x_e", "errors/y_e", "errors/theta_e", "torque/tau_l", "torque/tau_r",
                 "slip/i_l", "slip/i_hat_l", "slip/i_r", "slip/i_hat_r", "speed/v", "turn/w_r"):
        t, v = rec.scalars(f"/r1/{leaf}")
        assert len(t) == len(v) == STEPS, leaf
        assert np.all(np.diff(t) == 1_000_000), leaf
    assert len(rec.get("/r1/floor/map/robot", "Points2D:positions").rows) == STEPS
    assert len(rec.scalars("/r1/fwnn/u_hat_l")[0]) == STEPS // 10


def test_values_round_trip_exactly(rrd):
    rec = recording.read(rrd)
    truth = _truth()
    pos = rec.get("/r1/floor/map/robot", "Points2D:positions")
    assert pos.rows[123][0] == pytest.approx([truth[123].x, truth[123].y], abs=1e-6)  # f32 in Rerun
    _, tau_l = rec.scalars("/r1/torque/tau_l")
    torques = [decode(p) for k, p in synthetic.run(steps=STEPS) if k.endswith("/torque")]
    assert np.array_equal(tau_l, [m.tau_l for m in torques])
    _, x_e = rec.scalars("/r1/errors/x_e")
    refs = [decode(p) for k, p in synthetic.run(steps=STEPS) if k.endswith("/reference")]
    want, _, _ = tracking_errors([m.x for m in truth], [m.y for m in truth], [m.theta for m in truth],
                                 [r.x_r for r in refs], [r.y_r for r in refs], [r.theta_r for r in refs])
    assert np.array_equal(x_e, want)


def test_mode_changes_are_text_events(rrd):
    rec = recording.read(rrd)
    texts = [r[0] for r in rec.get("/r1/events", "TextLog:text").rows]
    assert any("Waiting → Tracking" in t for t in texts), texts
    assert any("rejected: BadMagic" in t for t in texts), texts


def test_floor_is_shown_y_up(rrd):
    rec = recording.read(rrd)
    assert ("/r1/floor/map", "Transform3D:rotation_axis_angle") in rec.static


def test_wrap_angle():
    assert wrap_angle(np.array([np.pi, -np.pi, 3 * np.pi, 0.1]))[:3] == pytest.approx([np.pi] * 3)


def test_figures_from_rrd_and_csv(rrd, tmp_path):
    truth = _truth()
    refs = [decode(p) for k, p in synthetic.run(steps=STEPS) if k.endswith("/reference")]
    csv_path = tmp_path / "asmc.csv"
    with open(csv_path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "x", "y", "theta", "x_r", "y_r", "theta_r", "v", "w", "v_r", "w_r", "i_l", "i_r"])
        for m, r in zip(truth, refs):
            w.writerow([m.t_ns / 1e9, m.x + 0.05, m.y, m.theta, r.x_r, r.y_r, r.theta_r, m.v, m.w,
                        r.v_r, r.w_r, m.i_l, m.i_r])
    runs = [series.load(rrd, "fwnn-smo"), series.load(csv_path)]
    assert runs[1].label == "asmc" and len(runs[1].data["x_e"]) == STEPS
    made = figures.make_figures(runs, tmp_path / "fig")
    assert {p.name for p in made} == {"path.png", "errors.png", "speeds.png", "slip.png", "torques.png",
                                      "summary.md"}
    for p in made:
        assert p.stat().st_size > (10_000 if p.suffix == ".png" else 100)
