"""Offline: what the traction plants and protocol v2's command kinds add to the dashboard.

The synthetic run with a friction floor (μ under each wheel, a lateral side-slip speed), slip
estimates that estimate v_lat and flag traction control on the left wheel over two episodes
(the flag flickering within the first), a status with reason `TractionLimited`, a refused
sample, a watchdog stop in mid-run after which answers resume (a slow lockstep plant) and the
final shutdown stop; logged with `RobotLogger` into a real `.rrd` and read back:

- lateral slip true and estimated, μ per wheel and the floor shaded by μ are logged;
- one event per traction episode start and end (not per flicker), the `TractionLimited` mode
  change, the refusal, and the mid-run watchdog stop told apart from the commanded stop;
- the watchdog stop and the shutdown stop are markers on their own series;
- round trip and compute time are both in µs on the loop panel.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from wmr_dashboard import rerun_log, synthetic
from wmr_dashboard.codec import decode, encode
from wmr_dashboard.messages import CommandKind, ControllerMode, ModeReason, TorqueCommand

STEPS = 800
ICE = range(200, 400)  # μ = 0.1 under both wheels here, else 0.8
TRACTION = [range(220, 300), range(500, 560)]  # TRACTION_LEFT set (every 3rd step off in the first)
WATCHDOG_AT, REFUSED_AT = 350, 600


def _flag(k: int) -> int:
    on = any(k in r for r in TRACTION) and not (k in TRACTION[0] and k % 3 == 0)
    return rerun_log.TRACTION_BITS["left"] if on else 0


def _payloads():
    for key, payload in synthetic.run(steps=STEPS):
        m = decode(payload)
        k = m.seq
        leaf = key.rsplit("/", 1)[1]
        if leaf == "truth":
            mu = 0.1 if k in ICE else 0.8
            payload = encode(replace(m, v_lat=0.01 * np.sin(k / 50), mu_l=mu, mu_r=mu))
        elif leaf == "slip":
            payload = encode(replace(m, v_lat_hat=0.009 * np.sin(k / 50), flags=_flag(k)))
        elif leaf == "status" and k in TRACTION[1]:
            payload = encode(replace(m, reason=ModeReason.TractionLimited))
        yield key, payload
        if leaf == "torque" and k in (WATCHDOG_AT, REFUSED_AT, STEPS - 1):
            kind = {WATCHDOG_AT: CommandKind.WatchdogStop, REFUSED_AT: CommandKind.Refused}.get(
                k, CommandKind.ShutdownStop)
            mode = ControllerMode.Tracking if kind is CommandKind.Refused else ControllerMode.SafeStop
            yield key, encode(TorqueCommand(k, m.t_ns, 0.0, 0.0, 0, mode, kind))


@pytest.fixture(scope="module")
def rec(tmp_path_factory, record_offline):
    path = tmp_path_factory.mktemp("plant") / "plant.rrd"
    return record_offline(path, _payloads(), 17)[0]


def test_lateral_slip_and_friction_are_logged(rec):
    t, v = rec.scalars("/r1/lateral/v_lat")
    assert len(t) == STEPS and np.isclose(np.max(np.abs(v)), 0.01, rtol=1e-3)
    t, v = rec.scalars("/r1/lateral/v_lat_hat")
    assert len(t) == STEPS and np.max(np.abs(v)) < 0.0091
    t, mu = rec.scalars("/r1/friction/mu_l")
    assert np.array_equal(mu == 0.1, np.isin(t // 1_000_000, list(ICE)))
    pts = rec.get("/r1/floor/map/friction", "Points2D:positions")
    cols = rec.get("/r1/floor/map/friction", "Points2D:colors")
    assert len(pts.rows[-1]) == STEPS // 20
    # Ice points are the ice colour, dry ones the dry colour (packed RGBA u32).
    packed = {tuple(int(c) >> s & 255 for s in (24, 16, 8)) for c in cols.rows[-1]}
    assert len(packed) == 2 and rerun_log.DRY_COLOR in packed


def test_traction_episodes_refusal_and_stops_are_events(rec):
    text = [r[0] for r in rec.get("/r1/events", "TextLog:text").rows]
    limits = [s for s in text if s.startswith("traction control limits the left wheel")]
    released = [s for s in text if s.startswith("traction control released the left wheel")]
    assert len(limits) == 2 and len(released) == 2, text
    first = sum(1 for k in TRACTION[0] if _flag(k))
    assert f"limited in {first} steps" in released[0]
    assert any("TractionLimited" in s for s in text)
    assert any(f"sample seq {REFUSED_AT} refused" in s for s in text)
    resumed = [s for s in text if s.startswith("answers resumed")]
    assert len(resumed) == 1 and f"watchdog stop at seq {WATCHDOG_AT}" in resumed[0]
    t, _ = rec.scalars("/r1/torque/stop_watchdog")
    assert list(t // 1_000_000) == [WATCHDOG_AT]
    t, _ = rec.scalars("/r1/torque/stop_shutdown")
    assert list(t // 1_000_000) == [STEPS - 1]
    t, _ = rec.scalars("/r1/torque/refused")
    assert list(t // 1_000_000) == [REFUSED_AT]


def test_loop_timing_is_in_microseconds(rec):
    assert "/r1/loop/round_trip_ms" not in rec.entities()
    t, v = rec.scalars("/r1/loop/compute_us")
    assert np.allclose(v, 1.5)  # the synthetic status's 1 500 ns
    names = {rerun_log.SERIES_STYLE[k][0] for k in rerun_log.SERIES_STYLE if k.startswith("loop/")}
    assert all("[µs]" in n for n in names), names
