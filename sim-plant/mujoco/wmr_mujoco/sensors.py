"""Sensors as a real base has them, from true signals: the `ideal` and `lab` profiles of
`sim-plant/src/sensors.rs`, with the same σ, rates, bias and override keys.

`ideal`: every signal every step, no noise. `lab`: all at 1 kHz, σ position 1 mm, heading
1 mrad, ground speed 5 mm/s, encoders 0.05 rad/s, yaw rate 0.01 rad/s, no bias. Noise comes
from a numpy Generator seeded with the scenario's `seed` (the same statistics as the Rust
ChaCha8 stream, not the same numbers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from wmr_dashboard.messages import (VALID_ENCODERS, VALID_GROUND_SPEED, VALID_HEADING,
                                    VALID_POSITION, VALID_YAW_RATE)

SIGNALS = ("encoder", "yaw_rate", "position", "heading", "ground_speed")
_BITS = (VALID_ENCODERS, VALID_YAW_RATE, VALID_POSITION, VALID_HEADING, VALID_GROUND_SPEED)
_LAB_SIGMA = (0.05, 0.01, 0.001, 0.001, 0.005)


@dataclass(frozen=True)
class SignalSpec:
    """One signal's rate [Hz] (0: every step), Gaussian σ and constant bias."""

    rate_hz: float = 0.0
    sigma: float = 0.0
    bias: float = 0.0


@dataclass(frozen=True)
class SensorSpec:
    """A profile plus per-signal overrides, resolved in the order of `SIGNALS`."""

    profile: str = "ideal"
    signals: tuple[SignalSpec, ...] = field(default_factory=lambda: (SignalSpec(),) * 5)


def parse_sensors(raw: dict[str, Any]) -> SensorSpec:
    """`[plant.sensors]`: `profile` and optional per-signal tables (as sensors.rs)."""
    unknown = set(raw) - {"profile", *SIGNALS}
    if unknown:
        raise ValueError(f"[plant.sensors]: unknown keys {sorted(unknown)}")
    profile = raw.get("profile", "ideal")
    if profile == "ideal":
        sig = [SignalSpec()] * 5
    elif profile == "lab":
        sig = [SignalSpec(1000.0, s, 0.0) for s in _LAB_SIGMA]
    else:
        raise ValueError(f"unknown sensor profile {profile!r} (ideal, lab)")
    for k, name in enumerate(SIGNALS):
        if name in raw:
            o = raw[name]
            if set(o) - {"rate_hz", "sigma", "bias"}:
                raise ValueError(f"[plant.sensors.{name}]: unknown keys {sorted(o)}")
            sig[k] = SignalSpec(float(o.get("rate_hz", 0.0)), float(o.get("sigma", 0.0)),
                                float(o.get("bias", 0.0)))
    for s in sig:
        if not all(map(math.isfinite, (s.rate_hz, s.sigma, s.bias))) or s.rate_hz < 0 or s.sigma < 0:
            raise ValueError("sensor rate_hz, sigma must be finite and >= 0, bias finite")
    return SensorSpec(profile, tuple(sig))


@dataclass(frozen=True)
class TrueSignals:
    """True values at one instant: ω [rad/s] (left, right), yaw rate, x, y, θ, v."""

    omega: tuple[float, float]
    yaw_rate: float
    pos: tuple[float, float]
    theta: float
    v: float


@dataclass(frozen=True)
class Measurement:
    """What the base sends (a field whose bit is clear is 0): the sensors', then the torque
    report (`faults.TorqueReport`) and the stamp `t_ns` (`faults.SampleLink.stamp`) that the
    plant fills in."""

    omega_l: float
    omega_r: float
    yaw_rate: float
    x: float
    y: float
    theta: float
    v: float
    valid: int
    tau_meas_l: float = 0.0
    tau_meas_r: float = 0.0
    t_ns: int = 0


class Sensors:
    """The sensor model of a resolved spec, control period `dt` [s], with its RNG."""

    def __init__(self, spec: SensorSpec, dt: float, seed: int) -> None:
        self.signals = spec.signals
        self.periods = [max(1, round(1.0 / (s.rate_hz * dt))) if s.rate_hz > 0 else 1
                        for s in self.signals]
        self.rng = np.random.default_rng(seed)

    def _noisy(self, k: int, x: float) -> float:
        s = self.signals[k]
        n = float(self.rng.standard_normal()) if s.sigma > 0 else 0.0
        return x + s.bias + s.sigma * n

    def measure(self, step: int, tr: TrueSignals) -> Measurement:
        """The measurement of control step `step`."""
        out = dict(omega_l=0.0, omega_r=0.0, yaw_rate=0.0, x=0.0, y=0.0, theta=0.0, v=0.0)
        valid = 0
        for k, bit in enumerate(_BITS):
            if step % self.periods[k]:
                continue
            valid |= bit
            if k == 0:
                out["omega_l"], out["omega_r"] = self._noisy(0, tr.omega[0]), self._noisy(0, tr.omega[1])
            elif k == 1:
                out["yaw_rate"] = self._noisy(1, tr.yaw_rate)
            elif k == 2:
                out["x"], out["y"] = self._noisy(2, tr.pos[0]), self._noisy(2, tr.pos[1])
            elif k == 3:
                out["theta"] = self._noisy(3, tr.theta)
            else:
                out["v"] = self._noisy(4, tr.v)
        return Measurement(valid=valid, **out)
