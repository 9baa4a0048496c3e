"""The paper's differential-drive robot in wheel space, with scheduled slip (pure Python), and
the wheel-speed loop of a base that takes wheel velocities (`SpeedLoop`).

State [x, y, θ, η_l, η_r] with η_k = (1 − i_k) ω_k the ground-referred wheel speed [rad/s] and
ω_k the encoder speed; M̄ η̇ + C̄ η + τ_d = τ with M̄ = [[M1, M2], [M2, M1]],
C̄ = c θ̇ [[0, −1], [1, 0]], c = m_c d r² / (2b), θ̇ = r (η_r − η_l) / (2b),
v = r (η_l + η_r) / 2, and τ_d = [0.1 sin t, 0.1 cos t] N·m. RK4 over each period with the
torque and the slip held. Parameters of the paper's section V.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Params:
    """The robot of the paper's section V (SI units)."""

    r: float = 0.05
    b: float = 0.15
    d: float = 0.3
    m_c: float = 10.0
    m_o: float = 1.0
    i_c: float = 4.625
    i_w: float = 0.0016
    i_m: float = 0.0004

    @property
    def m1_m2(self) -> tuple[float, float]:
        m = self.m_c + 2 * self.m_o
        inertia = self.m_c * self.d**2 + 2 * self.m_o * self.b**2 + self.i_c + 2 * self.i_m
        k = self.r**2 / (4 * self.b**2)
        return k * (m * self.b**2 + inertia) + self.i_w, k * (m * self.b**2 - inertia)

    @property
    def c(self) -> float:
        return self.m_c * self.d * self.r**2 / (2 * self.b)


@dataclass
class Segment:
    """Slip ratio `value` on one wheel for from_s ≤ t < to_s."""

    from_s: float
    to_s: float
    value: float


@dataclass
class Robot:
    """The robot's state and its slip schedule."""

    p: Params
    x: float
    y: float
    theta: float
    eta: list[float]
    slip: dict[str, list[Segment]] = field(default_factory=dict)
    t: float = 0.0
    disturbance: bool = True

    @classmethod
    def at(cls, x: float, y: float, theta: float, v: float, w: float, **kw) -> "Robot":
        p = kw.pop("p", Params())
        eta = [(v - p.b * w) / p.r, (v + p.b * w) / p.r]
        return cls(p=p, x=x, y=y, theta=theta, eta=eta, **kw)

    def slip_at(self, t: float) -> tuple[float, float]:
        def one(side: str) -> float:
            for s in self.slip.get(side, []):
                if s.from_s <= t < s.to_s:
                    return s.value
            return 0.0

        return one("left"), one("right")

    @property
    def v(self) -> float:
        return self.p.r * (self.eta[0] + self.eta[1]) / 2

    @property
    def w(self) -> float:
        return self.p.r * (self.eta[1] - self.eta[0]) / (2 * self.p.b)

    def encoders(self) -> tuple[float, float]:
        """Encoder wheel speeds ω = η / (1 − i) [rad/s]."""
        i_l, i_r = self.slip_at(self.t)
        return self.eta[0] / (1 - i_l), self.eta[1] / (1 - i_r)

    def _deriv(self, t: float, s: list[float], tau: tuple[float, float]) -> list[float]:
        _, _, th, el, er = s
        p = self.p
        m1, m2 = p.m1_m2
        w = p.r * (er - el) / (2 * p.b)
        v = p.r * (el + er) / 2
        td = (0.1 * math.sin(t), 0.1 * math.cos(t)) if self.disturbance else (0.0, 0.0)
        # C̄ η = c θ̇ [−η_r, η_l]
        rhs_l = tau[0] - td[0] + p.c * w * er
        rhs_r = tau[1] - td[1] - p.c * w * el
        det = m1 * m1 - m2 * m2
        dl = (m1 * rhs_l - m2 * rhs_r) / det
        dr = (m1 * rhs_r - m2 * rhs_l) / det
        return [v * math.cos(th), v * math.sin(th), w, dl, dr]

    def step(self, tau: tuple[float, float], dt: float) -> None:
        """Integrates one period `dt` [s] with torque `tau` [N·m] held (RK4)."""
        s0 = [self.x, self.y, self.theta, self.eta[0], self.eta[1]]
        t = self.t
        k1 = self._deriv(t, s0, tau)
        k2 = self._deriv(t + dt / 2, [a + dt / 2 * b for a, b in zip(s0, k1)], tau)
        k3 = self._deriv(t + dt / 2, [a + dt / 2 * b for a, b in zip(s0, k2)], tau)
        k4 = self._deriv(t + dt, [a + dt * b for a, b in zip(s0, k3)], tau)
        s = [a + dt / 6 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(s0, k1, k2, k3, k4)]
        self.x, self.y, self.theta, self.eta[0], self.eta[1] = s
        self.t = t + dt


@dataclass
class SpeedLoop:
    """A motor driver's wheel-speed PI loop (a base under ros2_control's
    `JointGroupVelocityController`): per sub-step, on the encoder speed ω [rad/s],
    e = ω_d − ω, τ = clamp(K_p e + I, ±τ_max), I ← I + K_i e h unless saturated in the direction
    of e, with K_p = J ω_b, K_i = J ω_b²/4 (ω_b = 2π `bandwidth_hz`, J = M̄₁₁): the law of the
    project's simulated velocity base (`sim-plant/src/base.rs`), written again here from its
    description."""

    p: Params
    bandwidth_hz: float = 40.0
    torque_limit: float = 3.0
    integral: list[float] = field(default_factory=lambda: [0.0, 0.0])

    def gains(self) -> tuple[float, float]:
        j = self.p.m1_m2[0]
        wb = 2 * math.pi * self.bandwidth_hz
        return j * wb, j * wb * wb / 4

    def torque(self, omega_d: tuple[float, float], omega: tuple[float, float],
               h: float) -> tuple[float, float]:
        kp, ki = self.gains()
        out = []
        for k in range(2):
            e = omega_d[k] - omega[k]
            raw = kp * e + self.integral[k]
            tau = max(-self.torque_limit, min(self.torque_limit, raw))
            if not (raw != tau and raw * e > 0):
                self.integral[k] = max(-self.torque_limit,
                                       min(self.torque_limit, self.integral[k] + ki * e * h))
            out.append(tau)
        return out[0], out[1]

    def preload(self, robot: Robot) -> None:
        """Integrator at the torque that keeps the robot rolling as it is (C̄ η + τ_d), as a
        driver that has been holding its speed before the run."""
        p, (el, er) = robot.p, robot.eta
        td = (0.1 * math.sin(robot.t), 0.1 * math.cos(robot.t)) if robot.disturbance else (0, 0)
        tau = (td[0] - p.c * robot.w * er, td[1] + p.c * robot.w * el)
        self.integral = [max(-self.torque_limit, min(self.torque_limit, v)) for v in tau]

    def step(self, robot: Robot, omega_d: tuple[float, float], dt: float,
             substeps: int) -> tuple[float, float]:
        """Runs the loop over one period `dt` [s] in `substeps` sub-steps (torque held over
        each, the robot stepped by RK4); returns the period's mean torque [N·m]."""
        h = dt / substeps
        acc = [0.0, 0.0]
        for _ in range(substeps):
            tau = self.torque(omega_d, robot.encoders(), h)
            robot.step(tau, h)
            acc[0] += tau[0] / substeps
            acc[1] += tau[1] / substeps
        return acc[0], acc[1]
