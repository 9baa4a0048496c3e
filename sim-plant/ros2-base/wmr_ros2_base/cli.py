"""`wmr-ros2-base`: the simulated robot as a ROS 2 base on Zenoh, in lockstep with a controller.

    python -m wmr_ros2_base --scenario sim-plant/scenarios/paper-circle-slip.toml \\
        --zenoh-connect tcp/127.0.0.1:7447 [--key-format rmw_zenoh|rmw_zenoh_humble|bridge]
        [--interface effort|velocity] [--json]

Per period k (t = k·dt on the robot's clock, every header stamped t): `cmd_vel`
(`geometry_msgs/TwistStamped`, the scenario's reference twist), `imu` (`sensor_msgs/Imu`),
`odom` (`nav_msgs/Odometry`: the true pose, as a perfect localisation) and `joint_states`
(`sensor_msgs/JointState`: encoder speeds, last applied efforts); then it waits for the
`std_msgs/Float64MultiArray` on `wheel_effort_controller/commands` ([τ_l, τ_r] N·m; with
`--interface velocity`, on `wheel_velocity_controller/commands`: [ω_l, ω_r] rad/s, which the
base's own wheel-speed PI loop tracks at `--base-loop-hz`, as a ros2_control
`JointGroupVelocityController` over a motor driver would), sending
the period's messages again every `--retry-ms` while none comes, applies it and steps. It
also decodes every slip estimate, corrected odometry and diagnostics (status) message the
controller publishes. Prints a
summary (JSON with --json as the last line). Exit 0 on a completed run, 1 when the controller
stays silent or a payload does not decode, 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import json
import math
import queue
import sys
import time
import tomllib
from pathlib import Path

import zenoh

from .robot import Robot, Segment, SpeedLoop
from .ros import Ros, attachment

JOINTS = ["left_wheel_joint", "right_wheel_joint"]
TOPICS = {
    "cmd_vel": "geometry_msgs/msg/TwistStamped",
    "imu": "sensor_msgs/msg/Imu",
    "odom": "nav_msgs/msg/Odometry",
    "joint_states": "sensor_msgs/msg/JointState",
}
COMMAND_TYPE = "std_msgs/msg/Float64MultiArray"
COMMAND_TOPIC = {"effort": "wheel_effort_controller/commands",
                 "velocity": "wheel_velocity_controller/commands"}
MAX_WHEEL_SPEED = 1000.0  # a velocity command beyond this [rad/s] is refused as nonsense
SLIP = ("wmr/slip", "std_msgs/msg/Float64MultiArray")
CORRECTED_ODOM = ("wmr/odom", "nav_msgs/msg/Odometry")
DIAGNOSTICS = ("diagnostics", "diagnostic_msgs/msg/DiagnosticArray")


def load(path: Path) -> dict:
    sc = tomllib.loads(path.read_text())
    plant, path_ = sc["plant"], sc["planner"]["path"]
    if path_.get("kind") != "arc":
        raise SystemExit(f"{path}: only an arc reference (planner.path.kind = \"arc\") is supported")
    slip = {}
    for side in ("left", "right"):
        segs = []
        for s in plant.get("slip", {}).get(side, []):
            if set(s) - {"from_s", "to_s", "value"}:
                raise SystemExit(f"{path}: slip segment {s} is not a constant value")
            segs.append(Segment(s["from_s"], s["to_s"], s["value"]))
        slip[side] = segs
    return {"name": sc.get("name", path.stem), "eval_from_s": sc.get("eval_from_s", 0.0),
            "dt": plant["dt_s"], "duration": plant["duration_s"], "initial": plant["initial"],
            "path": path_, "slip": slip}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="wmr-ros2-base", description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", type=Path, required=True)
    ap.add_argument("--zenoh-connect", action="append", default=[])
    ap.add_argument("--key-format", choices=["rmw_zenoh", "rmw_zenoh_humble", "bridge"],
                    default="rmw_zenoh")
    ap.add_argument("--domain-id", type=int, default=0)
    ap.add_argument("--bridge-namespace", default="/")
    ap.add_argument("--duration-s", type=float)
    ap.add_argument("--retry-ms", type=float, default=20.0)
    ap.add_argument("--timeout-s", type=float, default=10.0)
    ap.add_argument("--interface", choices=["effort", "velocity"], default="effort",
                    help="what the base takes: wheel efforts [N·m] or wheel velocities [rad/s]")
    ap.add_argument("--command-topic", help="default: wheel_{effort,velocity}_controller/commands")
    ap.add_argument("--base-bandwidth-hz", type=float, default=40.0)
    ap.add_argument("--base-torque-limit", type=float, default=3.0)
    ap.add_argument("--base-loop-hz", type=float, default=10_000.0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    COMMAND = (args.command_topic or COMMAND_TOPIC[args.interface], COMMAND_TYPE)

    sc = load(args.scenario)
    dt, duration = sc["dt"], args.duration_s or sc["duration"]
    ini, ref = sc["initial"], sc["path"]
    robot = Robot.at(ini["x"], ini["y"], ini["theta"], ini["v"], ini["w"], slip=sc["slip"])
    speed_loop = None
    if args.interface == "velocity":
        speed_loop = SpeedLoop(robot.p, args.base_bandwidth_hz, args.base_torque_limit)
        speed_loop.preload(robot)
    substeps = max(1, round(args.base_loop_hz * dt))
    ros = Ros()

    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("peer"))
    conf.insert_json5("scouting/multicast/enabled", "false")
    if args.zenoh_connect:
        conf.insert_json5("connect/endpoints", json.dumps(args.zenoh_connect))
    conf.insert_json5("listen/endpoints", json.dumps([]))
    session = zenoh.open(conf)
    key = lambda topic, ty: ros.key(args.key_format, args.domain_id, topic, ty,  # noqa: E731
                                    args.bridge_namespace)
    rmw = args.key_format.startswith("rmw_zenoh")
    pubs = {}
    for k, (topic, ty) in enumerate(TOPICS.items()):
        pubs[topic] = (session.declare_publisher(key(topic, ty)), bytes([k + 1] * 16), [0])

    def put(topic: str, payload: bytes) -> None:
        pub, gid, seq = pubs[topic]
        seq[0] += 1
        if rmw:
            pub.put(payload, attachment=attachment(seq[0], gid))
        else:
            pub.put(payload)

    commands: queue.Queue = queue.Queue()
    counts = {"commands": 0, "slip": 0, "corrected_odom": 0, "diagnostics": 0,
              "decode_errors": 0, "unsolicited": 0}
    last_odom = [None]
    levels: dict[int, int] = {}

    def on(kind: str, ty: str):
        def cb(sample: zenoh.Sample) -> None:
            try:
                msg = ros.decode(sample.payload.to_bytes(), ty)
            except Exception as e:  # noqa: BLE001 - any decode failure is counted
                counts["decode_errors"] += 1
                print(f"wmr-ros2-base: {kind}: payload does not decode: {e}", file=sys.stderr)
                return
            counts[kind] += 1
            if kind == "commands":
                commands.put([float(v) for v in msg.data])
            elif kind == "corrected_odom":
                last_odom[0] = msg
            elif kind == "diagnostics":
                for st in msg.status:
                    levels[int(st.level)] = levels.get(int(st.level), 0) + 1
        return cb

    subs = [session.declare_subscriber(key(*COMMAND), on("commands", COMMAND[1])),
            session.declare_subscriber(key(*SLIP), on("slip", SLIP[1])),
            session.declare_subscriber(key(*CORRECTED_ODOM), on("corrected_odom",
                                                                 CORRECTED_ODOM[1])),
            session.declare_subscriber(key(*DIAGNOSTICS), on("diagnostics", DIAGNOSTICS[1]))]

    steps = int(round(duration / dt))
    tau = (0.0, 0.0)
    max_err = max_err_eval = max_tau = max_cmd = 0.0
    retransmits = 0
    raw = [robot.x, robot.y, robot.theta]  # encoder-only odometry, for comparison
    p = robot.p
    start = time.perf_counter()
    for k in range(steps):
        t = k * dt
        t_ns = int(round(t * 1e9))
        om_l, om_r = robot.encoders()
        frames = [
            ("cmd_vel", ros.twist_stamped(t_ns, ref["v"], ref["w"])),
            ("imu", ros.imu(t_ns, robot.theta, robot.w)),
            ("odom", ros.odometry(t_ns, robot.x, robot.y, robot.theta, robot.v, robot.w)),
            ("joint_states", ros.joint_state(t_ns, JOINTS, [om_l, om_r], list(tau))),
        ]
        # A command array carries no stamp: one that came while this process was not waiting
        # (a watchdog stop after a pause of ours) answers nothing of this period.
        while not commands.empty():
            commands.get_nowait()
            counts["unsolicited"] += 1
        sent = time.perf_counter()
        for topic, payload in frames:
            put(topic, payload)
        while True:
            try:
                data = commands.get(timeout=args.retry_ms / 1000)
                break
            except queue.Empty:
                if time.perf_counter() - sent > args.timeout_s:
                    print(f"wmr-ros2-base: no command for t = {t:.3f} s within "
                          f"{args.timeout_s} s", file=sys.stderr)
                    return 1
                retransmits += 1
                for topic, payload in frames:
                    put(topic, payload)
        if len(data) != 2 or not all(math.isfinite(v) for v in data):
            print(f"wmr-ros2-base: command {data} is not two finite {args.interface}s",
                  file=sys.stderr)
            return 1
        if speed_loop is not None:
            if max(abs(data[0]), abs(data[1])) > MAX_WHEEL_SPEED:
                print(f"wmr-ros2-base: velocity command {data} beyond ±{MAX_WHEEL_SPEED} rad/s",
                      file=sys.stderr)
                return 1
            max_cmd = max(max_cmd, abs(data[0]), abs(data[1]))
        # Encoder-only odometry (what a base without slip estimates would report).
        v_raw, w_raw = p.r * (om_l + om_r) / 2, p.r * (om_r - om_l) / (2 * p.b)
        mid = raw[2] + w_raw * dt / 2
        raw = [raw[0] + v_raw * dt * math.cos(mid), raw[1] + v_raw * dt * math.sin(mid),
               raw[2] + w_raw * dt]
        if speed_loop is None:
            tau = (data[0], data[1])
            robot.step(tau, dt)
        else:
            tau = speed_loop.step(robot, (data[0], data[1]), dt, substeps)
        max_tau = max(max_tau, abs(tau[0]), abs(tau[1]))
        tr = robot.t
        th = ref["theta0"] + ref["w"] * tr
        rho = ref["v"] / ref["w"]
        xr = ref["x0"] + rho * (math.sin(th) - math.sin(ref["theta0"]))
        yr = ref["y0"] - rho * (math.cos(th) - math.cos(ref["theta0"]))
        err = math.hypot(robot.x - xr, robot.y - yr)
        max_err = max(max_err, err)
        if tr >= sc["eval_from_s"]:
            max_err_eval = max(max_err_eval, err)
    wall = time.perf_counter() - start
    time.sleep(0.2)  # the last slip and odometry messages
    odo = last_odom[0]
    corrected_err = (math.hypot(odo.pose.pose.position.x - robot.x,
                                odo.pose.pose.position.y - robot.y) if odo is not None else None)
    summary = {
        "scenario": sc["name"], "key_format": args.key_format, "steps": steps,
        "wall_s": wall, "steps_per_s": steps / wall, "retransmits": retransmits,
        "max_position_error_m": max_err, "max_position_error_eval_m": max_err_eval,
        "interface": args.interface, "max_abs_torque": max_tau,
        "max_abs_wheel_speed_command": max_cmd, "final_pose": [robot.x, robot.y, robot.theta],
        "encoder_odometry_error_m": math.hypot(raw[0] - robot.x, raw[1] - robot.y),
        "corrected_odometry_error_m": corrected_err,
        "diagnostic_levels": {str(k): v for k, v in sorted(levels.items())}, **counts,
    }
    for s in subs:
        s.undeclare()
    session.close()
    print(f"wmr-ros2-base {sc['name']} ({args.key_format}): {steps} steps in {wall:.2f} s, "
          f"max position error {max_err:.3e} m ({max_err_eval:.3e} m from "
          f"{sc['eval_from_s']} s), {retransmits} retransmits, {counts}")
    if args.json:
        print(json.dumps(summary))
    return 1 if counts["decode_errors"] else 0


if __name__ == "__main__":
    sys.exit(main())
