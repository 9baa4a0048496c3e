"""wmr-mujoco: the paper's robot in MuJoCo as a plant that speaks the wmr-slip wire protocol,
like the Rust `wmr-plant` (same scenario files, CLI, trace and JSON summary).

- `scenario`: the `[plant]` table (floor friction map, payload, the faults of
  `docs/sim-faults.md`; slip schedules refused);
- `model`: the MJCF robot and its contact settings;
- `plant`: period-by-period stepping, truth (slip, lateral velocity, μ under each wheel);
- `sensors`: the `ideal` and `lab` sensor profiles;
- `faults`: a real base's link (loss bursts, stamp jitter, latency) and torque report;
- `trace`: the per-period CSV;
- `wire`: plant signals as protocol messages, command validation;
- `link`: the Zenoh session and endpoints;
- `lockstep`, `realtime`: the two clocks;
- `stats`, `report`: loop statistics and the end-of-run summary;
- `cli`: `wmr-mujoco-plant`.
"""
