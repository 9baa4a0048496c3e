"""The faults of a real base in the MuJoCo plant (`docs/sim-faults.md`, semantics of the Rust
plant): the link (loss bursts, stamp jitter, latency) alone and through both clocks, the
wheels' true radius in the physics, and the torque report. Thresholds are about 2–3× what was
measured (beside each); the link's statistics are on seeded streams, so they are exact
reruns, and the margins cover a change of seed."""

from __future__ import annotations

import math
import queue
import time
from dataclasses import replace

import numpy as np
import pytest
from wmr_dashboard import codec
from wmr_dashboard.messages import (VALID_MEASURED_TORQUE, CommandKind, ControllerMode,
                                    SensorSample, TorqueCommand)

from wmr_mujoco import lockstep, realtime
from wmr_mujoco.faults import SampleLink, TorqueReport, stream_rng
from wmr_mujoco.link import Arrival
from wmr_mujoco.plant import MujocoPlant
from wmr_mujoco.scenario import Initial, LinkSpec, PlantSpec
from wmr_mujoco.sensors import Measurement, parse_sensors
from wmr_mujoco.wire import plant_truth, sensor_sample

R, B = 0.05, 0.15
DT_NS = 1_000_000


def _m(k: int, t_ns: int | None = None) -> Measurement:
    """A measurement that says which period it is (x = k)."""
    return Measurement(0.0, 0.0, 0.0, float(k), 0.0, 0.0, 0.0, 0, t_ns=k * DT_NS if t_ns is None else t_ns)


def _deliveries(spec: LinkSpec, n: int, seed: int = 7) -> list[Measurement | None]:
    link = SampleLink(spec, seed)
    return [link.deliver(_m(k, link.stamp(k * DT_NS))) for k in range(n)]


def _runs(lost: np.ndarray) -> np.ndarray:
    """Lengths of the runs of consecutive losses."""
    edges = np.diff(np.concatenate(([0], lost.astype(int), [0])))
    return np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)


# The link alone ------------------------------------------------------------------------------
def test_loss_comes_in_bursts_of_the_expected_fraction_and_lengths():
    p, bmax, n = 0.02, 4, 200_000
    lost = np.array([d is None for d in _deliveries(LinkSpec(loss_prob=p, burst_max=bmax), n)])
    runs = _runs(lost)
    e_l = (bmax + 1) / 2
    frac, expect = lost.mean(), e_l / ((1 - p) / p + e_l)  # 4.85 %
    share = np.bincount(runs, minlength=2 * bmax + 1)[1:] / len(runs)
    print(f"loss: {frac * 100:.3f} % lost (expected {expect * 100:.3f} %), {len(runs)} runs, "
          f"mean {runs.mean():.3f} (expected {e_l / (1 - p):.3f}), shares of 1..{2 * bmax}: "
          f"{np.round(share, 4)}, longest {runs.max()}")
    assert abs(frac / expect - 1) < 0.06  # measured −0.9 %
    assert abs(runs.mean() / (e_l / (1 - p)) - 1) < 0.04  # measured +0.6 %
    # Runs of 1..burst_max about equally likely; longer ones only where bursts chain (≈ p).
    assert np.all(np.abs(share[:bmax] - (1 - p) / bmax) < 0.03), share
    assert 0 < share[bmax:].sum() < 3 * p
    # Single losses by default, and no fault draws nothing.
    single = np.array([d is None for d in _deliveries(LinkSpec(loss_prob=0.05), 50_000)])
    assert abs(single.mean() / 0.05 - 1) < 0.1
    assert all(d is not None for d in _deliveries(LinkSpec(), 1000))


@pytest.mark.parametrize("jitter_s", [4e-4, 9.9e-4])
def test_jitter_keeps_stamps_within_bounds_and_strictly_increasing(jitter_s: float):
    n = 20_000
    link = SampleLink(LinkSpec(jitter_s=jitter_s), 3)
    stamps = np.array([link.stamp(k * DT_NS) for k in range(n)])
    err = (stamps - np.arange(n) * DT_NS) * 1e-9
    print(f"jitter ±{jitter_s * 1e6:.0f} µs: error {err.min() * 1e6:+.1f}..{err.max() * 1e6:+.1f} µs, "
          f"σ {err.std() * 1e6:.1f} µs (uniform: {jitter_s / math.sqrt(3) * 1e6:.1f}), mean "
          f"{err.mean() * 1e6:+.2f} µs, smallest step {np.diff(stamps).min()} ns")
    assert stamps[0] >= 0 and np.all(np.diff(stamps) > 0)
    assert np.all(np.abs(err) <= jitter_s + 1e-9)
    assert err.min() < -0.95 * jitter_s and err.max() > 0.95 * jitter_s
    if jitter_s < 5e-4:  # under dt/2 the clamp acts on the first stamp only: uniform errors
        assert abs(err.std() / (jitter_s / math.sqrt(3)) - 1) < 0.03  # measured < 0.5 %
        assert abs(err.mean()) < 0.05 * jitter_s
    assert SampleLink(LinkSpec(), 3).stamp(5 * DT_NS) == 5 * DT_NS


def test_latency_delivers_the_sample_of_n_periods_ago_and_loss_acts_on_the_delivery():
    n, lat = 3, LinkSpec(latency_periods=3)
    out = _deliveries(lat, 100)
    assert out[:n] == [None] * n and all(out[k].x == k - n for k in range(n, 100))  # type: ignore[union-attr]
    lossy = dict(loss_prob=0.05, burst_max=3)
    plain = [d is None for d in _deliveries(LinkSpec(**lossy), 5000)]
    late = _deliveries(LinkSpec(**lossy, latency_periods=n), 5000)
    assert [d is None for d in late][n:] == plain[n:], "the same deliveries are lost"
    assert all(d.x == k - n for k, d in enumerate(late) if d is not None)  # type: ignore[union-attr]


def test_the_streams_are_independent():
    # Adding jitter does not change which samples are lost.
    loss = [d is None for d in _deliveries(LinkSpec(loss_prob=0.03, burst_max=3), 5000)]
    both = [d is None for d in _deliveries(LinkSpec(loss_prob=0.03, burst_max=3, jitter_s=5e-4), 5000)]
    assert loss == both
    # Streams of one seed differ from each other and from the sensors' default_rng(seed).
    draws = [stream_rng(1, s).random(4).tolist() for s in (1, 2, 3)] + [np.random.default_rng(1).random(4).tolist()]
    assert len({tuple(d) for d in draws}) == 4
    # Adding loss, jitter or a noisy torque report does not change the sensor noise.
    lab = PlantSpec("lab", duration_s=0.05, sensors=parse_sensors({"profile": "lab"}))
    faulty = replace(lab, link=LinkSpec(0.2, 3, 2e-4), report_torque=True, torque_sigma=0.1)
    a, b = _run(lab, (0.3, 0.35)), _run(faulty, (0.3, 0.35))
    strip = lambda m: (m.omega_l, m.omega_r, m.yaw_rate, m.x, m.y, m.theta, m.v)  # noqa: E731
    assert [strip(s.measurement) for s in a] == [strip(s.measurement) for s in b]
    assert any(s.sent is None for s in b) and all(s.sent is not None for s in a)


# Through the plant and the clocks --------------------------------------------------------------
def _run(spec: PlantSpec, tau: tuple[float, float]):
    p = MujocoPlant(spec)
    out = []
    while not p.is_done():
        out.append(p.sample())
        p.apply(tau)
    return out


def _answer_tau(seq: int) -> tuple[float, float]:
    return (0.001 * seq, -0.002 * seq)


class FakeLink:
    """A controller on the other end of an instant wire: every sample published is answered at
    once with the torque `_answer_tau(seq)`; every publication is recorded."""

    def __init__(self) -> None:
        self.torques: queue.SimpleQueue[Arrival] = queue.SimpleQueue()
        self.rejected = 0
        self.foreign = 0
        self.samples: list[SensorSample] = []
        self.truths: list = []

    def publish_step(self, s: SensorSample, t) -> float:
        self.truths.append(t)
        return self.publish_sample(s)

    def publish_sample(self, s: SensorSample) -> float:
        self.samples.append(s)
        tau = _answer_tau(s.seq)
        self.torques.put(Arrival(TorqueCommand(s.seq, s.t_ns, tau[0], tau[1], 0,
                                               ControllerMode.Tracking, CommandKind.Answer),
                               time.perf_counter()))
        return time.perf_counter()


FAULTY = PlantSpec("faulty", duration_s=0.3, link=LinkSpec(0.05, 3, 2e-4, 2))


def _expected_torques(plant: MujocoPlant) -> tuple[list[int], list[tuple[float, float]]]:
    """Replays the plant's link (same seed): the seqs it publishes and the torque each period
    applies (the answer to the sample published this period, else the last one answered)."""
    link, spec = SampleLink(FAULTY.link, FAULTY.seed), FAULTY
    seqs, taus, tau = [], [], (0.0, 0.0)
    for k in range(spec.steps()):
        if link.deliver(_m(k, link.stamp(k * DT_NS))) is not None:
            seqs.append(k - spec.link.latency_periods)
            tau = _answer_tau(seqs[-1])
        taus.append(tau)
    return seqs, taus


@pytest.mark.parametrize("clock", ["lockstep", "realtime"])
def test_a_lost_period_publishes_nothing_and_holds_the_last_torque_answered(clock: str):
    plant, link = MujocoPlant(FAULTY), FakeLink()
    if clock == "lockstep":
        stats = lockstep.run(plant, link, lockstep.LockstepOptions(), lambda p: None)  # type: ignore[arg-type]
    else:  # a long command timeout: a stall of this machine must not zero the torque
        stats = realtime.run(plant, link, realtime.RealtimeOptions(10.0, 2), lambda p: None)  # type: ignore[arg-type]
    seqs, taus = _expected_torques(plant)
    published = [s.seq for s in link.samples]
    print(f"{clock}: {plant.total} periods, {len(published)} samples published, "
          f"{stats.retransmits} retransmits, rtt n {stats.rtt.n}, missing {stats.missing}")
    assert plant.k == plant.total and len(plant.trace.rows) == plant.total
    assert published == seqs and len(link.truths) == len(seqs)
    assert stats.rtt.n == len(seqs) and stats.missing == 0
    # A sample carries its own period's seq and stamp; truth is of the period it was sent in.
    dt = FAULTY.dt_ns()
    for s in link.samples:
        assert abs(s.t_ns - s.seq * dt) <= 2e-4 * 1e9
    assert all(t.t_ns == t.seq * dt for t in link.truths)
    assert [t.seq - s.seq for s, t in zip(link.samples, link.truths)] == [2] * len(seqs)
    assert [row.tau for row in plant.trace.rows] == taus


def test_sensor_sample_is_what_the_link_delivers():
    steps = _run(replace(FAULTY, duration_s=0.05), (0.1, 0.1))
    for st in steps:
        s = sensor_sample(st)
        assert (s is None) == (st.sent is None)
        if s is not None:
            assert s.seq == st.sent_k == st.k - 2 and s.t_ns == st.sent.t_ns  # type: ignore[union-attr]
            assert codec.decode(codec.encode(s), SensorSample) == s
        assert plant_truth(st).seq == st.k and plant_truth(st).t_ns == st.k * DT_NS


# The wheels' true radius ---------------------------------------------------------------------
@pytest.mark.parametrize("scale", [(1.05, 1.05), (0.95, 1.1)])
def test_a_wheel_rolls_on_r_times_its_scale(scale: tuple[float, float]):
    """Straight at constant wheel speeds ω_k = v/(r s_k) (a PI on each wheel): the ground
    speed is r s_k ω_k, the true slip (relative to r s_k) zero, the robot goes straight and
    the chassis stands level; the controller's apparent slip 1 − v/(r ω) is 1 − s_k."""
    v = 1.0
    omega = np.array([v / (R * scale[0]), v / (R * scale[1])])
    spec = PlantSpec("rs", duration_s=1.5, initial=Initial(0, 0, 0, v, 0.0), radius_scale=scale)
    p = MujocoPlant(spec)
    integ, rows = np.zeros(2), []
    while not p.is_done():
        st = p.sample()
        tr = st.truth
        err = omega - np.asarray(tr.omega)
        integ += err * spec.dt_s
        p.apply(tuple(2.0 * err + 40.0 * integ))
        if p.time() > 0.5:
            m = st.measurement
            rows.append((tr.v, *tr.omega, *tr.slip, tr.w, *tr.eta, m.v, m.omega_l, m.omega_r))
    a = np.asarray(rows)
    ratio = a[:, [0, 0]] / (R * np.asarray(scale) * a[:, 1:3]) - 1
    rot = p.robot.data.xmat[p.robot.chassis].reshape(3, 3)
    roll = math.atan2(rot[2, 1], rot[2, 2])
    apparent = 1 - a[:, [8, 8]] / (R * a[:, 9:11])
    print(f"radius scale {scale}: v/(r s ω) − 1 up to {np.abs(ratio).max():.1e}, true slip "
          f"{np.abs(a[:, 3:5]).max():.1e}, yaw rate {np.abs(a[:, 5]).max():.1e} rad/s, roll "
          f"{roll:.1e} rad, η/ω {a[:, 6].mean() / a[:, 1].mean():.6f} {a[:, 7].mean() / a[:, 2].mean():.6f}, "
          f"apparent slip {apparent.mean(axis=0)}")
    assert not p.diverged
    assert np.abs(ratio).max() < 1e-6  # measured 2e-12 (straight-line creep: 9e-11 in slip)
    assert np.abs(a[:, 3:5]).max() < 1e-6  # measured 6e-10
    assert np.abs(a[:, 5]).max() < 1e-6 and abs(roll) < 1e-6  # measured 8e-11, 5e-12
    assert a[:, 6] / a[:, 1] == pytest.approx(scale[0], rel=1e-6)  # η stays v/r
    assert apparent.mean(axis=0) == pytest.approx(1 - np.asarray(scale), abs=1e-6)


def test_larger_wheels_roll_the_circle_without_slip():
    s = (1.05, 1.05)
    spec = PlantSpec("rs-circle", duration_s=2.0, initial=Initial(0, 0, 0, 1.0, 1.0), radius_scale=s)
    target = np.array([(1.0 - B) / (R * s[0]), (1.0 + B) / (R * s[1])])
    p = MujocoPlant(spec)
    integ, slip = np.zeros(2), []
    while not p.is_done():
        tr = p.sample().truth
        err = target - np.asarray(tr.omega)
        integ += err * spec.dt_s
        p.apply(tuple(2.0 * err + 40.0 * integ))
        if p.time() > 0.5:
            slip.append(tr.slip)
    worst, end = np.abs(slip).max(), p.sample().truth
    print(f"circle on 5 % larger wheels: true slip {worst:.2e}, v {end.v:.5f} m/s, w {end.w:.5f} rad/s")
    assert worst < 1.5e-4  # measured 4.8e-5 (4.6e-5 on nominal wheels: load transfer)
    assert end.v == pytest.approx(1.0, abs=1e-3) and end.w == pytest.approx(1.0, abs=1e-3)


# The torque report ---------------------------------------------------------------------------
def test_the_report_is_the_torque_applied_over_the_previous_period_after_clipping():
    spec = PlantSpec("report", duration_s=0.01, torque_limit=5.0, report_torque=True)
    p = MujocoPlant(spec)
    first = p.sample()
    assert (first.measurement.tau_meas_l, first.measurement.tau_meas_r) == (0.0, 0.0)
    assert first.measurement.valid & VALID_MEASURED_TORQUE
    for tau in [(9.0, -9.0), (1.5, -2.5), (math.nan, 3.0)]:
        applied = p.apply(tau)
        s = sensor_sample(p.sample())
        assert s is not None and s.valid & VALID_MEASURED_TORQUE
        assert (s.tau_meas_l, s.tau_meas_r) == applied == p.sample().truth.tau_prev
        assert codec.decode(codec.encode(s), SensorSample) == s
    assert applied == (0.0, 3.0) and p.saturated_steps == 1
    # Not reported by default: zero, bit clear.
    q = MujocoPlant(replace(spec, report_torque=False))
    q.apply((9.0, -9.0))
    m = q.sample().measurement
    assert not m.valid & VALID_MEASURED_TORQUE and (m.tau_meas_l, m.tau_meas_r) == (0.0, 0.0)


def test_the_report_noise_has_torque_sigma():
    rep, n, sigma = TorqueReport(True, 0.02, 5), 20_000, 0.02
    m = _m(0)
    e = np.array([[r.tau_meas_l - 0.3, r.tau_meas_r + 0.4]
                  for r in (rep.fill((0.3, -0.4), m) for _ in range(n))])
    print(f"torque report noise: σ {e.std(axis=0)}, mean {e.mean(axis=0)}")
    assert np.allclose(e.std(axis=0), sigma, rtol=0.03)  # measured < 0.5 %
    assert np.all(np.abs(e.mean(axis=0)) < 3 * sigma / math.sqrt(n) * 2)
    assert abs(np.corrcoef(e.T)[0, 1]) < 0.05
