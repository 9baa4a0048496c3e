"""`wmr-mujoco-plant`: run a scenario's robot in MuJoCo against a controller over Zenoh.

```text
wmr-mujoco-plant --scenario FILE [--clock lockstep|realtime] [--robot ID] [--duration-s S]
    [--trace FILE] [--json] [--no-truth] [--timeout-s 10] [--retry-ms 20]
    [--command-timeout-ms 20] [--max-answer-age 2]
    [--zenoh-config FILE | --zenoh-connect EP ... | --zenoh-listen EP ...]
```
The options and outputs of `wmr-plant`. Exit code 0 on a completed run, 1 when the scenario
cannot run here, the controller is missing, refused a sample or the plant diverged, 2 on bad
arguments.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path

import zenoh
from wmr_dashboard import keys

from . import lockstep, realtime
from .link import PlantLink, zenoh_config
from .plant import MujocoPlant
from .report import PlantSummary, render
from .scenario import ScenarioError, load_scenario


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """The command line (argparse exits 2 on a bad one)."""
    p = argparse.ArgumentParser(prog="wmr-mujoco-plant",
                                description="wmr-slip robot simulated in MuJoCo, over Zenoh")
    p.add_argument("--scenario", type=Path, required=True, help="scenario TOML file ([plant])")
    p.add_argument("--clock", choices=("lockstep", "realtime"), default="lockstep")
    p.add_argument("--robot", default="r1", help="robot id")
    p.add_argument("--duration-s", type=float, help="replace the plant's duration [s]")
    p.add_argument("--trace", type=Path, help="write the plant's trace (CSV) to this file")
    p.add_argument("--json", action="store_true", help="summary as JSON on the last stdout line")
    p.add_argument("--no-truth", action="store_true", help="do not publish the truth stream")
    p.add_argument("--timeout-s", type=float, default=10.0,
                   help="give up when the controller is silent this long [s]")
    p.add_argument("--retry-ms", type=int, default=20, help="lockstep: re-send after [ms]")
    p.add_argument("--command-timeout-ms", type=int, default=20,
                   help="real time: zero torque after this long without a valid answer [ms]")
    p.add_argument("--max-answer-age", type=int, default=2,
                   help="real time: apply only answers to the last this many samples")
    p.add_argument("--zenoh-config", type=Path, help="Zenoh JSON5 configuration file")
    p.add_argument("--zenoh-listen", action="append", default=[], metavar="ENDPOINT")
    p.add_argument("--zenoh-connect", action="append", default=[], metavar="ENDPOINT")
    args = p.parse_args(argv)
    try:
        keys.check_robot_id(args.robot)
    except ValueError as e:
        p.error(str(e))
    return args


def _progress(enabled: bool) -> Callable[[MujocoPlant], None]:
    start = time.perf_counter()
    state = {"next": start + 2.0}

    def show(plant: MujocoPlant) -> None:
        now = time.perf_counter()
        if not enabled or now < state["next"]:
            return
        state["next"] += 1.0
        t = plant.trace.rows[-1]
        print(f"\r  t = {plant.time():6.2f} s / {plant.spec.duration_s:.1f} s   "
              f"{plant.k / (now - start):7.0f} steps/s   x {t.x:+.3f} m  y {t.y:+.3f} m  "
              f"θ {t.theta:+.3f} rad   ", end="", file=sys.stderr)
    return show


def run(args: argparse.Namespace) -> PlantSummary:
    """One run; raises ScenarioError or LockstepError when it cannot complete."""
    spec = load_scenario(args.scenario)
    if args.duration_s is not None:
        spec = spec.with_duration(args.duration_s)
    plant = MujocoPlant(spec)
    session = zenoh.open(zenoh_config(args.zenoh_connect, args.zenoh_listen, args.zenoh_config))
    try:
        link = PlantLink(session, args.robot, not args.no_truth)
        if link.wait_for_controller(max(0.1, args.timeout_s)) is None:
            raise lockstep.LockstepError(
                f"no controller for robot {args.robot!r} appeared within {args.timeout_s} s "
                f"(liveliness wmr/{args.robot}/alive/controller/* and its config queryable)")
        tty = sys.stderr.isatty()
        start = time.perf_counter()
        try:
            if args.clock == "lockstep":
                opts = lockstep.LockstepOptions(max(0.1, args.timeout_s), max(1, args.retry_ms) / 1e3)
                stats = lockstep.run(plant, link, opts, _progress(tty))
            else:
                ropts = realtime.RealtimeOptions(max(1, args.command_timeout_ms) / 1e3,
                                                 max(1, args.max_answer_age))
                stats = realtime.run(plant, link, ropts, _progress(tty))
        finally:
            if tty:
                print(file=sys.stderr)
            if args.trace is not None:
                plant.trace.write_csv(args.trace)
        wall_s = time.perf_counter() - start
        link.close()
    finally:
        session.close()
    return PlantSummary(spec.name, plant.diverged, plant.saturated_steps, wall_s, stats)


def main(argv: list[str] | None = None) -> int:
    """Entry point of `wmr-mujoco-plant`; returns the exit code."""
    args = parse_args(argv)
    try:
        summary = run(args)
    except (ScenarioError, lockstep.LockstepError) as e:
        print(f"wmr-mujoco-plant: {e}", file=sys.stderr)
        return 1
    print(render(summary), end="")
    if args.json:
        print(json.dumps(summary.as_dict()))
    if summary.diverged:
        print("wmr-mujoco-plant: the plant diverged", file=sys.stderr)
        return 1
    if summary.loop.clock == "realtime" and summary.loop.applied == 0:
        # A token and a queryable are not a controller: a run nothing steered is a failure.
        print(f"wmr-mujoco-plant: no answer from a controller was applied in {summary.loop.steps} "
              f"periods ({summary.loop.foreign} foreign commands ignored)", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
