"""Offline: the velocity output mode's `WheelSpeedCommand`s (on `wmr/<r>/wheel_speed`) on the
dashboard.

A synthetic run whose torque commands are replaced by wheel-speed set-points, the left wheel's
capped over one stretch (the `limited` bit), ending with a shutdown stop; encoded with the
dashboard's codec, logged with `RobotLogger` into a real `.rrd` and read back:

- one set-point per step on `/r1/wheel_speed/omega_d_{l,r}`, time strictly increasing, the
  values sent; none on `/r1/torque/…`;
- the stop is a marker of its own and an event; the cap is one event when it starts and one
  when it ends (not one per capped step);
- the sensor→command round trip is on the loop panel;
- the blueprint has the wheel-speed panel.
"""

from __future__ import annotations

import numpy as np
import pytest

from wmr_dashboard import blueprint, rerun_log, synthetic
from wmr_dashboard.codec import decode, encode
from wmr_dashboard.messages import CommandKind, ControllerMode, WheelSpeedCommand

STEPS = 600
CAPPED = range(150, 260)  # the left wheel's set-point capped here


def _omega(k: int) -> tuple[float, float]:
    return 17.0 + np.sin(k / 40), 23.0 - np.sin(k / 40)


def _payloads():
    for key, payload in synthetic.run(steps=STEPS):
        leaf = key.rsplit("/", 1)[1]
        if leaf != "torque":
            yield key, payload
            continue
        m = decode(payload)
        k = m.seq
        wl, wr = _omega(k)
        limited = rerun_log.WHEEL_LIMIT_BITS["left"] if k in CAPPED else 0
        key = key.rsplit("/", 1)[0] + "/wheel_speed"
        yield key, encode(WheelSpeedCommand(k, m.t_ns, wl, wr, limited, m.mode, m.kind))
        if k == STEPS - 1:
            yield key, encode(WheelSpeedCommand(k, m.t_ns, 0.0, 0.0, 0, ControllerMode.SafeStop,
                                                 CommandKind.ShutdownStop))


@pytest.fixture(scope="module")
def rec(tmp_path_factory, record_offline):
    path = tmp_path_factory.mktemp("wheel_speed") / "wheel_speed.rrd"
    got, lg = record_offline(path, _payloads(), 13, arrival_ns=lambda i: i * 1000)
    assert not lg.rejected, lg.rejected
    return got


def test_every_set_point_is_logged_once_in_order(rec):
    for leaf, col in (("omega_d_l", 0), ("omega_d_r", 1)):
        t, v = rec.scalars(f"/r1/wheel_speed/{leaf}")
        assert len(t) == STEPS and np.all(np.diff(t) > 0)
        k = t // 1_000_000
        assert np.allclose(v, [_omega(int(q))[col] for q in k])
    assert "/r1/torque/tau_l" not in rec.entities()


def test_the_stop_and_the_cap_are_events_and_the_stop_a_marker(rec):
    t, v = rec.scalars("/r1/wheel_speed/stop")
    assert list(t // 1_000_000) == [STEPS - 1] and list(v) == [0.0]
    text = [r[0] for r in rec.get("/r1/events", "TextLog:text").rows]
    assert sum(s.startswith("ShutdownStop: zero wheel speed") for s in text) == 1, text
    capped = [s for s in text if s.startswith("left wheel speed capped")]
    released = [s for s in text if s.startswith("left wheel speed no longer capped")]
    assert len(capped) == 1 and f"seq {CAPPED.start}" in capped[0], text
    assert len(released) == 1 and f"seq {CAPPED.stop}" in released[0], text
    assert not any(s.startswith("right wheel speed") for s in text)


def test_round_trip_and_the_panel(rec):
    t, v = rec.scalars("/r1/loop/round_trip_us")
    assert len(t) > STEPS * 0.9 and np.all(v >= 0)
    names = [v.name for v in blueprint._details("/r1")]
    assert any("wheel speed set-points ω_d [rad/s]" in n for n in names), names
