"""The faults of a real base between its sensors and the controller, with the semantics of the
Rust plant (`docs/sim-faults.md`; `sim-plant/src/link.rs`, `actuator.rs`):

- `SampleLink` (`[plant.link]`): which sample reaches the controller each period.
  **Loss**: at each period not inside a burst, a burst starts with probability `loss_prob`
  and loses U{1..`burst_max`} consecutive deliveries, this one included (a new burst may start
  right after one ends). **Jitter**: the sample's `t_ns` carries an error uniform in
  ±`jitter_s`, clamped to ≥ 0 and to ≥ the previous stamp + 1 ns (strictly increasing); the
  true sampling instants stay k·dt. **Latency**: at period k the controller receives the
  measurement of period k − N (nothing in the first N periods); the loss process runs on the
  delivery periods.
- `TorqueReport` (`[plant.actuator] report_torque`, `torque_sigma`): the sample carries the
  torque applied over the previous period (after the clipping; [0, 0] at k = 0) in
  `tau_meas_l/r` with the `MEASURED_TORQUE` valid bit, plus Gaussian noise σ.

Randomness: numpy Generators seeded from (seed, stream) (`stream_rng`): loss stream 1, jitter
stream 2, torque report stream 3, as the Rust ChaCha8 streams (the sensor noise, `sensors.py`,
is numpy's `default_rng(seed)`, independent of all three). The same statistics as the Rust
plant, not the same numbers. A fault that is off draws nothing, so adding loss does not change
the noise or the jitter, and adding jitter does not change which samples are lost.
"""

from __future__ import annotations

from collections import deque
from dataclasses import replace

import numpy as np
from wmr_dashboard.messages import VALID_MEASURED_TORQUE

from .scenario import LinkSpec
from .sensors import Measurement

LOSS_STREAM = 1
JITTER_STREAM = 2
TORQUE_STREAM = 3


def stream_rng(seed: int, stream: int) -> np.random.Generator:
    """An independent Generator for stream `stream` of the scenario `seed` (a SeedSequence
    child: spawn key (stream,), never equal to the sensors' `default_rng(seed)`)."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(stream,))))


class SampleLink:
    """The wire of a running plant (`sim-plant/src/link.rs`, `Link`)."""

    def __init__(self, spec: LinkSpec, seed: int) -> None:
        self.spec = spec
        self._loss_rng = stream_rng(seed, LOSS_STREAM)
        self._jitter_rng = stream_rng(seed, JITTER_STREAM)
        self._burst_left = 0  # deliveries still to lose in the current burst (this one not counted)
        self._last_stamp: int | None = None
        self._delay: deque[Measurement] = deque()
        self.lost_periods = 0  # deliveries lost so far (diagnostics)

    def stamp(self, t_ns: int) -> int:
        """The stamp [ns] of a sample taken at the true instant `t_ns` [ns]: uniform error in
        ±jitter_s, clamped to ≥ 0 and strictly increasing. Call once per period."""
        j = self.spec.jitter_s
        if j == 0.0:
            return t_ns
        e = float(self._jitter_rng.uniform(-j, j))
        raw = max(0, round(t_ns + e * 1e9))
        stamp = raw if self._last_stamp is None else max(raw, self._last_stamp + 1)
        self._last_stamp = stamp
        return stamp

    def lost(self) -> bool:
        """Whether this period's delivery is lost (advances the loss process by one period)."""
        if self._burst_left > 0:
            self._burst_left -= 1
            return True
        p = self.spec.loss_prob
        if p > 0.0 and float(self._loss_rng.random()) < p:
            self._burst_left = int(self._loss_rng.integers(1, self.spec.burst_max, endpoint=True)) - 1
            return True
        return False

    def deliver(self, fresh: Measurement) -> Measurement | None:
        """Takes this period's fresh measurement; returns what reaches the controller this
        period (the measurement of latency_periods ago, unless lost). Call once per period."""
        n = self.spec.latency_periods
        if n == 0:
            due: Measurement | None = fresh
        else:
            self._delay.append(fresh)
            due = self._delay.popleft() if len(self._delay) > n else None
        if self.lost():
            self.lost_periods += due is not None
            return None
        return due


class TorqueReport:
    """The base's reading of the torque it applied (`sim-plant/src/actuator.rs`)."""

    def __init__(self, report: bool, sigma: float, seed: int) -> None:
        self.report, self.sigma = report, sigma
        self._rng = stream_rng(seed, TORQUE_STREAM)

    def fill(self, applied: tuple[float, float], m: Measurement) -> Measurement:
        """`m` with the torque applied over the previous period [N·m] and its valid bit when
        the base reports it; `m` itself otherwise."""
        if not self.report:
            return m
        tau = [float(v) for v in applied]
        if self.sigma > 0:
            tau = [v + self.sigma * float(self._rng.standard_normal()) for v in tau]
        return replace(m, tau_meas_l=tau[0], tau_meas_r=tau[1], valid=m.valid | VALID_MEASURED_TORQUE)
