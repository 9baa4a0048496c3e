"""Offline: errors pair truth and reference by seq, lost samples are reported, and only
`Answer` torque commands make the per-step torque series; the stop kinds are markers.

Feeds `RobotLogger` batches in awkward orders (truth before its reference, one step's
messages split over batches), with some samples dropped, one step re-sent by a lockstep
plant (reference and sensor sample again, the controller's repeated answer, its status
counting the repeat), watchdog stops, a refused sample and a shutdown stop, as the live run
can have them.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from wmr_dashboard import synthetic
from wmr_dashboard.codec import decode, encode
from wmr_dashboard.messages import CommandKind, ControllerMode, TorqueCommand
from wmr_dashboard.tracking import tracking_errors

STEPS = 600
DROP_TRUTH = {7, 100, 101, 599}
DROP_REFERENCE = {250}
STOP_AFTER = {300, 599}  # the watchdog's zero torque after these steps
RESENT = 40  # the lockstep plant re-sends this step's reference and sensor sample
# After step REFUSED_AFTER a late copy of step REFUSED's sample arrives: the controller refuses
# it (sequence not forward) with a zero torque stamped with that sample.
REFUSED_AFTER, REFUSED = 450, 445
DUPLICATES = 1  # the status after RESENT counts the repeat


def _payloads():
    """The synthetic run, reordered and thinned like a live one."""
    steps: dict[int, dict[str, tuple[str, bytes]]] = {}
    for key, payload in synthetic.run(steps=STEPS):
        steps.setdefault(decode(payload).seq, {})[key.rsplit("/", 1)[1]] = (key, payload)
    for k, by_leaf in sorted(steps.items()):
        order = ["sensors", "truth", "reference"] if k % 3 == 0 else ["sensors", "reference", "truth"]
        order += ["torque", "slip"] + (["status"] if "status" in by_leaf else [])
        for leaf in order:
            if (leaf == "truth" and k in DROP_TRUTH) or (leaf == "reference" and k in DROP_REFERENCE):
                continue
            if leaf == "status" and k > RESENT:
                key, payload = by_leaf[leaf]
                m = decode(payload)
                yield key, encode(replace(m, counters=replace(m.counters, sensor_duplicate=DUPLICATES)))
                continue
            yield by_leaf[leaf]
            if leaf == "torque" and k == RESENT:
                # Its answer was late: the plant re-sends, the controller answers the repeat
                # with the same bytes.
                yield by_leaf["reference"]
                yield by_leaf["sensors"]
                yield by_leaf["torque"]
        stops = [(CommandKind.WatchdogStop, ControllerMode.SafeStop)] * (k in STOP_AFTER)
        stops += [(CommandKind.ShutdownStop, ControllerMode.SafeStop)] * (k == STEPS - 1)
        for kind, mode in stops:  # zero torque, stamped with this step's sample
            key, payload = by_leaf["torque"]
            m = decode(payload)
            yield key, encode(TorqueCommand(m.seq, m.t_ns, 0.0, 0.0, 0, mode, kind))
        if k == REFUSED_AFTER:
            key, payload = steps[REFUSED]["torque"]
            m = decode(payload)
            yield key, encode(TorqueCommand(m.seq, m.t_ns, 0.0, 0.0, 0, ControllerMode.Tracking,
                                            CommandKind.Refused))


def _record(tmp_path, record_offline):
    # Every 13 samples: batch edges fall between a step's truth and its reference.
    return record_offline(tmp_path / "pairing.rrd", _payloads(), 13)


def test_errors_pair_by_seq_and_losses_are_reported(tmp_path, record_offline):
    rec, lg = _record(tmp_path, record_offline)
    assert lg.seqs.lost() == {"reference": len(DROP_REFERENCE), "truth": len(DROP_TRUTH)}
    assert lg.sensor_duplicate == DUPLICATES  # the controller's count, from its status
    t, _ = rec.scalars("/r1/speed/v_r")  # the re-sent reference is not plotted twice
    assert len(np.unique(t)) == len(t) == STEPS - len(DROP_REFERENCE)
    truth = {m.seq: m for m in (decode(p) for k, p in synthetic.run(steps=STEPS) if k.endswith("/truth"))}
    refs = {m.seq: m for m in (decode(p) for k, p in synthetic.run(steps=STEPS) if k.endswith("/reference"))}
    keep = sorted(set(range(STEPS)) - DROP_TRUTH - DROP_REFERENCE)
    want = tracking_errors(*([getattr(truth[k], a) for k in keep] for a in ("x", "y", "theta")),
                           *([getattr(refs[k], a) for k in keep] for a in ("x_r", "y_r", "theta_r")))
    for name, w in zip(("x_e", "y_e", "theta_e"), want):
        t, v = rec.scalars(f"/r1/errors/{name}")
        assert np.array_equal(t, [truth[k].t_ns for k in keep]), name
        assert np.array_equal(v, w), name
    texts = [r[0] for r in rec.get("/r1/events", "TextLog:text").rows]
    assert any(x.startswith("truth: 2 sample(s) never arrived (seq 100, 101)") for x in texts), texts


def test_only_answers_are_step_torques_and_stops_are_markers(tmp_path, record_offline):
    rec, _ = _record(tmp_path, record_offline)
    t, tau_l = rec.scalars("/r1/torque/tau_l")
    assert len(t) == len(np.unique(t)) == STEPS  # the repeated answer is not plotted twice
    answers = [decode(p) for k, p in synthetic.run(steps=STEPS) if k.endswith("/torque")]
    assert np.array_equal(tau_l, [m.tau_l for m in answers])
    ts, stop = rec.scalars("/r1/torque/stop_watchdog")
    assert list(ts) == [k * 1_000_000 for k in sorted(STOP_AFTER)] and np.all(stop == 0)
    ts, stop = rec.scalars("/r1/torque/refused")
    assert list(ts) == [REFUSED * 1_000_000] and np.all(stop == 0)
    ts, stop = rec.scalars("/r1/torque/stop_shutdown")
    assert list(ts) == [(STEPS - 1) * 1_000_000] and np.all(stop == 0)
    texts = [r[0] for r in rec.get("/r1/events", "TextLog:text").rows]
    assert sum(x.startswith("watchdog stop") for x in texts) == len(STOP_AFTER), texts
    assert sum(x.startswith("shutdown stop") for x in texts) == 1, texts
    assert sum(f"seq {REFUSED} refused" in x for x in texts) == 1, texts
    assert not any("→ SafeStop" in x for x in texts), "a stop is not an answer's mode change"
    assert sum("repeated sensor sample" in x for x in texts) == 1, texts


class _Seq:
    def __init__(self, seq: int) -> None:
        self.seq = seq


def test_references_published_ahead_are_not_a_loss_of_the_other_streams():
    """The planner keeps its references a horizon ahead of the robot's clock: at the end of a
    run the reference stream is ahead of the plant's last step. That is no tail lost by the
    plant's streams, and the references past the last step are no loss either; references the
    dashboard missed up to the last step (its first horizon, before Zenoh routed the planner
    to it) are."""
    from wmr_dashboard.seqs import SeqTracker

    steps, horizon, missed_first = 600, 200, 30
    seqs = SeqTracker()
    seqs.saw("reference", [(0, _Seq(q)) for q in range(missed_first, horizon + 1)])
    for k in range(steps):
        seqs.saw("reference", [(0, _Seq(k + horizon + 1))] if k + horizon + 1 < steps + horizon else [])
        for stream in ("sensors", "truth", "torque", "slip"):
            seqs.saw(stream, [(0, _Seq(k))])
    assert seqs.newest["reference"] == steps - 1 + horizon
    assert seqs.lost() == {"reference": missed_first}
    # A reference stream that stopped before the last step lost its tail, like any stream.
    seqs.saw("sensors", [(0, _Seq(q)) for q in range(steps, steps + horizon + 10)])
    assert seqs.lost() == {"reference": missed_first + 10, "slip": horizon + 10, "torque": horizon + 10,
                           "truth": horizon + 10}


def test_references_a_horizon_ahead_pair_by_seq_and_a_resent_window_is_logged_once(tmp_path, record_offline):
    """As `wmr-planner` publishes: the first horizon before the plant starts, then one
    reference a horizon ahead of each step, and its whole window again when the controller
    subscribes again (here after step `resend_at`). Every step still gets its error, each
    reference is plotted once, and nothing counts as lost."""
    steps, horizon, resend_at = 400, 200, 150
    by_step: dict[int, dict[str, tuple[str, bytes]]] = {}
    for key, payload in synthetic.run(steps=steps + horizon):
        by_step.setdefault(decode(payload).seq, {})[key.rsplit("/", 1)[1]] = (key, payload)

    def payloads():
        for q in range(horizon + 1):
            yield by_step[q]["reference"]
        for k in range(steps):
            for leaf in ("sensors", "truth", "torque", "slip"):
                yield by_step[k][leaf]
            if k + horizon + 1 < steps + horizon:
                yield by_step[k + horizon + 1]["reference"]
            if k == resend_at:
                for q in range(k, k + horizon + 2):
                    yield by_step[q]["reference"]

    got, lg = record_offline(tmp_path / "ahead.rrd", payloads(), 17)
    assert lg.seqs.lost() == {}
    t, _ = got.scalars("/r1/speed/v_r")
    assert len(np.unique(t)) == len(t) == steps + horizon
    t, _ = got.scalars("/r1/errors/x_e")
    assert np.array_equal(t, np.arange(steps) * 1_000_000)
