"""Loop statistics, with the keys of `sim-plant/node/src/stats.rs` (`LoopStats`): round trips,
late and missing commands, retransmissions, and in real time the wake-up jitter."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np


@dataclass
class Percentiles:
    """Percentiles of a set of durations [µs]."""

    n: int = 0
    p50_us: float = 0.0
    p90_us: float = 0.0
    p99_us: float = 0.0
    p999_us: float = 0.0
    max_us: float = 0.0


def percentiles(durations_s: list[float]) -> Percentiles:
    """The percentiles of durations given in seconds."""
    if not durations_s:
        return Percentiles()
    us = np.asarray(durations_s) * 1e6
    q = np.quantile(us, [0.5, 0.9, 0.99, 0.999])
    return Percentiles(len(us), *map(float, q), float(us.max()))


@dataclass
class LoopStats:
    """What `wmr-plant --json` reports under `loop`."""

    clock: str
    steps: int = 0
    steps_per_s: float = 0.0
    rtt: Percentiles = field(default_factory=Percentiles)
    late: int = 0
    missing: int = 0
    retransmits: int = 0
    rejected: int = 0
    foreign: int = 0
    applied: int = 0
    wake_jitter: Percentiles | None = None
    overruns: int = 0
    deadline_miss_ratio: float | None = None
    late_sample_sent_late: int = 0
    ignored: int = 0
    dropped_on_purpose: int = 0
    stopped_periods: int = 0

    def as_dict(self) -> dict:
        """Plain data for JSON."""
        return asdict(self)
