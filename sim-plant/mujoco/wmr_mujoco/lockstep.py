"""Lockstep clock (as `sim-plant/node/src/lockstep.rs`): period k+1 is integrated only after
the `Answer` to sample k arrived. While waiting, the sample is sent again every `retry_s`
(the controller answers a repeat with its cached answer); only an `Answer` to the awaited
sample is applied (`judge`), a `Refused` of it ends the run, anything else is ignored.

The sample published is what the plant's link delivers this period (`Step.sent`,
`[plant.link]`), with the sequence number of the period it was measured in (`Step.sent_k`)
and its own (possibly jittered) `t_ns`; the awaited answer is the one to that (seq, t_ns). A
period whose sample is lost (or not yet due under latency) publishes nothing (neither sample
nor truth), waits for nothing and applies the last torque answered.
"""

from __future__ import annotations

import queue
import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

from wmr_dashboard.messages import CommandKind, TorqueCommand

from .link import PlantLink
from .plant import MujocoPlant
from .stats import LoopStats, percentiles
from .wire import plant_truth, sensor_sample


class LockstepError(RuntimeError):
    """Why a lockstep run stopped early (the controller was silent or refused a sample)."""


class Verdict(Enum):
    """What a received command means to a plant waiting for one sample's answer."""

    APPLY = "apply"
    REFUSED = "refused"
    IGNORE = "ignore"


def judge(cmd: TorqueCommand, seq: int, t_ns: int) -> Verdict:
    """Judges one command against the awaited sample `(seq, t_ns)`."""
    ours = cmd.seq == seq and cmd.t_ns == t_ns
    if ours and cmd.kind is CommandKind.Answer:
        return Verdict.APPLY
    if ours and cmd.kind is CommandKind.Refused:
        return Verdict.REFUSED
    return Verdict.IGNORE


@dataclass(frozen=True)
class LockstepOptions:
    """Give up after `timeout_s` without an answer; re-send after `retry_s`."""

    timeout_s: float = 10.0
    retry_s: float = 0.02


def run(plant: MujocoPlant, link: PlantLink, opts: LockstepOptions,
        progress: Callable[[MujocoPlant], None]) -> LoopStats:
    """Runs the plant to its end in lockstep."""
    stats = LoopStats(clock="lockstep")
    rtt: list[float] = []
    last_tau = (0.0, 0.0)
    start = time.perf_counter()
    while not plant.is_done():
        step = plant.sample()
        s = sensor_sample(step)
        if s is None:
            plant.apply(last_tau)
            progress(plant)
            continue
        sent = last_send = link.publish_step(s, plant_truth(step))
        while True:
            try:
                a = link.torques.get(timeout=opts.retry_s)
                verdict = judge(a.cmd, s.seq, s.t_ns)
                if verdict is Verdict.APPLY:
                    rtt.append(a.at - last_send)
                    tau = (a.cmd.tau_l, a.cmd.tau_r)
                    break
                if verdict is Verdict.REFUSED:
                    raise LockstepError(f"the controller refused sample {s.seq} "
                                        f"(t = {s.t_ns * 1e-9:.3f} s): see its log and status counters")
                stats.ignored += 1
            except queue.Empty:
                pass
            now = time.perf_counter()
            if now - sent > opts.timeout_s:
                raise LockstepError(f"no answer to sample {s.seq} (t = {s.t_ns * 1e-9:.3f} s) within "
                                    f"{opts.timeout_s} s: is wmr-controller running for this robot?")
            if now - last_send >= opts.retry_s:
                last_send = link.publish_sample(s)
                stats.retransmits += 1
        last_tau = tau
        plant.apply(tau)
        progress(plant)
    stats.steps = plant.k
    stats.steps_per_s = plant.k / (time.perf_counter() - start)
    stats.rtt = percentiles(rtt)
    stats.rejected = link.rejected
    stats.foreign = link.foreign
    return stats
