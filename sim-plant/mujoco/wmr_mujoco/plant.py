"""The MuJoCo plant period by period, as `wmr_sim::Simulation`: `sample()` gives the period's
measurement and truth, `apply(tau)` holds the torque over the period and integrates it.

Each control period runs `n = dt_s / timestep` physics steps; before every one each wheel's
contact friction is set from the floor map at that wheel's contact point (under its centre).
True slip per wheel, both signs, bounded (protocol v3, `wmr_model::slip_ratio`): with
η_k = v_k / r the ground-referred wheel speed (v_k the wheel centre's ground speed along the
heading) and ω_k the wheel's spin, i_k = 1 − η/ω if |ω| ≥ |η| (traction), ω/η − 1 otherwise
(a braking skid, −1 for a locked wheel), clamped to [−1, 1], 0 at standstill.

The faults of a real base (`docs/sim-faults.md`) as in `wmr_sim::Simulation`: each period the
plant builds the fresh measurement (sensors; the torque report, `faults.TorqueReport`; the
jittered stamp) and hands it to the link (`faults.SampleLink`), which decides what reaches the
controller: `Step.sent` (None when lost or not yet due), with its sequence number
`Step.sent_k` = k − latency_periods. With `[plant.wheels] radius_scale` wheel k rolls on
r·s_k: the true slip is relative to r·s_k (a pure radius error is zero slip), η stays v_k/r
(nominal r) and the encoders read ω.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from .faults import SampleLink, TorqueReport
from .model import CONTACT, ContactSettings, Robot, add_payload, build, wheel_radii
from .scenario import PlantSpec
from .sensors import Measurement, Sensors, TrueSignals
from .trace import Trace, TraceRow

DIVERGED_OMEGA = 1e4  # |ω| beyond this [rad/s] is a plant that ran away
SETTLE_S = 0.2  # the robot settles on its contacts at rest before t = 0 [s]


@dataclass(frozen=True)
class Truth:
    """What only the simulator knows at the start of a period."""

    t_ns: int
    x: float
    y: float
    theta: float
    v: float
    w: float
    v_lat: float
    omega: tuple[float, float]
    eta: tuple[float, float]
    slip: tuple[float, float]
    mu: tuple[float, float]
    tau_prev: tuple[float, float]


@dataclass(frozen=True)
class Step:
    """One period's outputs: index k, the fresh measurement (its `t_ns` the link's stamp),
    truth (at the true instant k·dt), and what reaches the controller this period: `sent`
    (None when the delivery is lost or, under latency N, in the first N periods) and its
    sequence number `sent_k` (k − N, saturating at 0)."""

    k: int
    measurement: Measurement
    truth: Truth
    sent: Measurement | None = None
    sent_k: int = 0


def slip_ratio(omega: float, eta: float) -> float:
    """The bounded two-sign slip ratio of spin ω and ground-referred speed η [rad/s]."""
    if max(abs(omega), abs(eta)) < 1e-9:
        return 0.0
    i = 1.0 - eta / omega if abs(omega) >= abs(eta) else omega / eta - 1.0
    return min(max(i, -1.0), 1.0)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


class MujocoPlant:
    """A running MuJoCo simulation of one scenario's plant."""

    def __init__(self, spec: PlantSpec, contact: ContactSettings = CONTACT) -> None:
        self.spec = spec
        self.contact = contact
        self.radii = wheel_radii(spec.robot, spec.radius_scale)  # true rolling radii [m]
        self.robot: Robot = build(spec.robot, spec.torque_limit, contact, spec.radius_scale)
        self.substeps = max(1, round(spec.dt_s / contact.timestep))
        self.robot.model.opt.timestep = spec.dt_s / self.substeps
        self.sensors = Sensors(spec.sensors, spec.dt_s, spec.seed)
        self.link = SampleLink(spec.link, spec.seed)
        self.torque_report = TorqueReport(spec.report_torque, spec.torque_sigma, spec.seed)
        self.k = 0
        self.total = spec.steps()
        self.dt_ns = spec.dt_ns()
        self.trace = Trace()
        self.diverged = False
        self.saturated_steps = 0
        self.payload_added = False
        self._last_tau = (0.0, 0.0)
        self._pending: Step | None = None
        self._vel = np.zeros(6)
        self._place()
        self._theta = spec.initial.theta

    # Set-up ---------------------------------------------------------------------------------
    def _place(self) -> None:
        """Settles the robot at rest (sizing the tyres on their contact, `calibrate_tyres`) at the initial pose, then gives it the initial speeds."""
        m, d, i = self.robot.model, self.robot.data, self.spec.initial
        q = [math.cos(i.theta / 2), 0.0, 0.0, math.sin(i.theta / 2)]
        d.qpos[:7] = [i.x, i.y, 0.5 * (self.radii[0] + self.radii[1]), *q]
        for calibrate in (True, False):
            for _ in range(round(SETTLE_S / m.opt.timestep)):
                self._friction()
                mujoco.mj_step(m, d)
            if calibrate:
                self.robot.calibrate_tyres(self.radii)
        d.qpos[0:2] = [i.x, i.y]
        d.qvel[:] = 0.0
        d.qvel[0:3] = [i.v * math.cos(i.theta), i.v * math.sin(i.theta), 0.0]
        d.qvel[3:6] = d.xmat[self.robot.chassis].reshape(3, 3).T @ np.array([0.0, 0.0, i.w])
        b, (rl, rr) = self.spec.robot.b, self.radii
        ql, qr = self.robot.hinges_qvel
        d.qvel[ql], d.qvel[qr] = (i.v - b * i.w) / rl, (i.v + b * i.w) / rr
        d.time = 0.0
        mujoco.mj_forward(m, d)

    def _friction(self) -> None:
        """Sets each tyre's contact for the next physics step: μ from the floor map under its
        wheel centre, and the friction rows' time constant τ_f = max(τ_stick, 2|v_t|/A) from
        its sliding speed v_t (see the README: a rolling tyre gets stiff rows, so no creep; a
        sliding one a reference acceleration capped at A, so no lift-off)."""
        d, f, c = self.robot.data, self.spec.floor, self.contact
        mu, tau_f = [], []
        for w, rho in zip(self.robot.wheels, self.radii):
            mu.append(f.mu_at(d.xpos[w][0], d.xpos[w][1]))
            ang, lin = self._velocity(w)
            slide = math.hypot(lin[0] - ang[1] * rho, lin[1] + ang[0] * rho)
            tau_f.append(max(c.solreffriction[0], 2.0 * slide / c.slide_accel))
        self.robot.set_wheel_mu(*mu)
        self.robot.set_wheel_friction_ref(*tau_f)

    # State ----------------------------------------------------------------------------------
    def is_done(self) -> bool:
        """True once every period ran or the plant diverged."""
        return self.diverged or self.k >= self.total

    def time(self) -> float:
        """Current time [s]."""
        return self.k * self.spec.dt_s

    def _velocity(self, body: int) -> tuple[np.ndarray, np.ndarray]:
        """World-frame (angular, linear) velocity of a body's origin."""
        mujoco.mj_objectVelocity(self.robot.model, self.robot.data, mujoco.mjtObj.mjOBJ_XBODY,
                                 body, self._vel, 0)
        return self._vel[:3].copy(), self._vel[3:].copy()

    def truth(self) -> Truth:
        """The true state now."""
        rb, d, p = self.robot, self.robot.data, self.spec.robot
        rot = d.xmat[rb.chassis].reshape(3, 3)
        self._theta += _wrap(math.atan2(rot[1, 0], rot[0, 0]) - self._theta)
        c, s = math.cos(self._theta), math.sin(self._theta)
        ang, lin = self._velocity(rb.chassis)
        omega = tuple(float(d.qvel[a]) for a in rb.hinges_qvel)
        eta = tuple(float(self._velocity(w)[1] @ (c, s, 0.0)) / p.r for w in rb.wheels)
        sc = self.spec.radius_scale  # slip relative to the true radius r·s_k: η_k/s_k
        mu = rb.wheel_mu()
        return Truth(
            t_ns=self.k * self.dt_ns, x=float(d.xpos[rb.chassis][0]), y=float(d.xpos[rb.chassis][1]),
            theta=self._theta, v=float(lin @ (c, s, 0.0)), w=float(ang[2]),
            v_lat=float(lin @ (-s, c, 0.0)), omega=omega,  # type: ignore[arg-type]
            eta=eta,  # type: ignore[arg-type]
            slip=(slip_ratio(omega[0], eta[0] / sc[0]), slip_ratio(omega[1], eta[1] / sc[1])),
            mu=mu, tau_prev=self._last_tau)  # type: ignore[arg-type]

    def sample(self) -> Step:
        """Outputs of the current period (the same values until `apply`: the noise, the torque
        report and the link advance once per period)."""
        if self._pending is None:
            t = self.truth()
            m = self.sensors.measure(self.k, TrueSignals(t.omega, t.w, (t.x, t.y), t.theta, t.v))
            m = self.torque_report.fill(self._last_tau, m)
            m = replace(m, t_ns=self.link.stamp(t.t_ns))
            self._pending = Step(self.k, m, t, self.link.deliver(m),
                                 max(0, self.k - self.spec.link.latency_periods))
        return self._pending

    # Stepping -------------------------------------------------------------------------------
    def apply(self, tau: tuple[float, float]) -> tuple[float, float]:
        """Holds torque τ [N·m] over one period (non-finite: 0 and diverged; clipped to the
        actuator limit), records the period, integrates it; returns the torque applied."""
        if self.is_done():
            return (0.0, 0.0)
        step = self.sample()
        self._pending = None
        finite = all(math.isfinite(v) for v in tau)
        applied = [v if math.isfinite(v) else 0.0 for v in tau]
        lim = self.spec.torque_limit
        if lim is not None:
            if any(abs(v) >= lim for v in applied):
                self.saturated_steps += 1
            applied = [min(max(v, -lim), lim) for v in applied]
        t = step.truth
        self.trace.push(TraceRow(step.k, t.t_ns, t.x, t.y, t.theta, t.eta, t.omega, t.slip,
                                 (applied[0], applied[1]), t.v_lat, t.mu))
        pay = self.spec.payload
        if pay is not None and not self.payload_added and self.time() >= pay.at_s - 1e-12:
            add_payload(self.robot, pay.mass_kg, pay.i_kg_m2)
            self.payload_added = True
        m, d = self.robot.model, self.robot.data
        d.ctrl[:] = applied
        for _ in range(self.substeps):
            self._friction()
            mujoco.mj_step(m, d)
        self._last_tau = (applied[0], applied[1])
        self.k += 1
        state_ok = bool(np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel)))
        wheels_ok = all(abs(d.qvel[a]) <= DIVERGED_OMEGA for a in self.robot.hinges_qvel)
        if not (finite and state_ok and wheels_ok):
            self.diverged = True
        return self._last_tau

    # Contact forces (tests, diagnostics) ----------------------------------------------------
    def wheel_forces(self) -> np.ndarray:
        """Per wheel [left, right], the floor's contact force now: [normal, tangential] [N]."""
        m, d = self.robot.model, self.robot.data
        out = np.zeros((2, 2))
        f6 = np.zeros(6)
        for c in range(d.ncon):
            con = d.contact[c]
            for k, g in enumerate(self.robot.tyres):
                if g in (con.geom1, con.geom2):
                    mujoco.mj_contactForce(m, d, c, f6)
                    out[k] += (f6[0], math.hypot(f6[1], f6[2]))
        return out
