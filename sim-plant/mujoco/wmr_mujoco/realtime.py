"""Real-time clock (as `sim-plant/node/src/realtime.rs`): the plant steps on the wall clock at
its period and holds the newest valid answer, within the limits a base must keep:

- only an `Answer` to one of the last `max_answer_age` samples sent, newer than the one
  applied, is applied;
- a `WatchdogStop` or `ShutdownStop` sets zero torque at once;
- with no applied answer for `command_timeout_s`, the torque goes to zero.

Per period k: publish what the plant's link delivers (`Step.sent`, `[plant.link]`: the sample
of period k − latency_periods under its own seq `Step.sent_k`; nothing when it is lost or not
yet due), sleep to the end of the period, take what arrived, apply. Answer statistics count
the samples actually published: late when the answer arrives after the end of the period the
sample was published in, missing when none arrives.
"""

from __future__ import annotations

import queue
import time
from collections.abc import Callable
from dataclasses import dataclass

from wmr_dashboard.messages import CommandKind, TorqueCommand

from .link import PlantLink
from .plant import MujocoPlant
from .stats import LoopStats, percentiles
from .wire import plant_truth, sensor_sample


@dataclass(frozen=True)
class RealtimeOptions:
    """Zero torque after `command_timeout_s` without an applied answer; apply only answers
    to the last `max_answer_age` samples sent."""

    command_timeout_s: float = 0.02
    max_answer_age: int = 2


class Hold:
    """The torque a real-time base holds, and the rules for changing it."""

    def __init__(self, opts: RealtimeOptions) -> None:
        self.opts = opts
        self.tau = (0.0, 0.0)
        self.newest_applied: int | None = None
        self.applied_at: float | None = None
        self.applied = 0

    def take(self, cmd: TorqueCommand, newest_sent: int, at: float) -> bool:
        """Takes a command that arrived at `at` while `newest_sent` is the newest sample sent;
        returns whether it changed the torque."""
        if cmd.kind in (CommandKind.WatchdogStop, CommandKind.ShutdownStop):
            self.tau = (0.0, 0.0)
            return True
        if cmd.kind is not CommandKind.Answer:
            return False
        fresh = (cmd.seq <= newest_sent and newest_sent - cmd.seq < max(1, self.opts.max_answer_age)
                 and (self.newest_applied is None or cmd.seq > self.newest_applied))
        if fresh:
            self.newest_applied, self.applied_at = cmd.seq, at
            self.tau = (cmd.tau_l, cmd.tau_r)
            self.applied += 1
        return fresh

    def torque(self, now: float) -> tuple[float, float]:
        """The torque over the period starting at `now`: zero once the newest applied answer
        is older than the command timeout."""
        if self.applied_at is None or now - self.applied_at > self.opts.command_timeout_s:
            self.tau = (0.0, 0.0)
        return self.tau


def run(plant: MujocoPlant, link: PlantLink, opts: RealtimeOptions,
        progress: Callable[[MujocoPlant], None]) -> LoopStats:
    """Runs the plant to its end on the wall clock."""
    period = plant.spec.dt_s
    total = plant.total
    # Per sample seq: when it was published and in which period.
    sent_at: list[tuple[float, int] | None] = [None] * total
    arrived_at: list[float | None] = [None] * total
    newest_sent: int | None = None
    jitter: list[float] = []
    stats = LoopStats(clock="realtime")
    hold = Hold(opts)
    start = time.perf_counter()

    def drain(take: bool) -> None:
        while True:
            try:
                a = link.torques.get_nowait()
            except queue.Empty:
                return
            j = a.cmd.seq
            if a.cmd.kind is CommandKind.Answer and j < total and arrived_at[j] is None:
                arrived_at[j] = a.at
            if not take:
                continue
            if newest_sent is not None:
                hold.take(a.cmd, newest_sent, a.at)
            elif a.cmd.kind is not CommandKind.Answer:
                hold.take(a.cmd, 0, a.at)  # nothing sent yet: no answer is ours, a stop stops

    while not plant.is_done():
        step = plant.sample()
        k = step.k
        s = sensor_sample(step)
        if s is not None:
            sent_at[s.seq] = (link.publish_step(s, plant_truth(step)), k)
            newest_sent = s.seq
        deadline = start + period * (k + 1)
        now = time.perf_counter()
        if deadline > now:
            time.sleep(deadline - now)
        late_by = max(0.0, time.perf_counter() - deadline)
        jitter.append(late_by)
        if late_by >= period:
            stats.overruns += 1
        drain(True)
        tau = hold.torque(time.perf_counter())
        if tau == (0.0, 0.0):
            stats.stopped_periods += 1
        plant.apply(tau)
        progress(plant)
    time.sleep(0.05)
    drain(False)
    rtt = []
    published = 0
    for j in range(total):
        if sent_at[j] is None:
            continue
        (sent, k), at = sent_at[j], arrived_at[j]  # type: ignore[misc]
        published += 1
        if at is None:
            stats.missing += 1
            continue
        rtt.append(at - sent)
        if at > start + period * (k + 1):
            stats.late += 1
            if sent > start + period * (k + 1):
                stats.late_sample_sent_late += 1
    stats.steps = plant.k
    stats.steps_per_s = plant.k / (time.perf_counter() - start)
    stats.rtt = percentiles(rtt)
    stats.wake_jitter = percentiles(jitter)
    stats.deadline_miss_ratio = (stats.late + stats.missing) / max(1, published)
    stats.rejected = link.rejected
    stats.foreign = link.foreign
    stats.applied = hold.applied
    return stats
