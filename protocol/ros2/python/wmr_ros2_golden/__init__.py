"""Golden ROS 2 CDR payloads for `wmr-ros2`, made with rosbags.

rosbags (https://gitlab.com/ternaris/rosbags, pure Python) is an implementation of ROS 2's
CDR serialisation and of REP-2011 type hashes that shares no code with the Rust crate in
`protocol/ros2/`. This package

- writes, for a fixed set of non-trivial message values (`VALUES`), each value's CDR payload
  (XCDR1 little-endian with its 4-byte encapsulation header, as rmw_zenoh and
  zenoh-bridge-ros2dds carry it) and a JSON of the values (`generate`);
- writes the RIHS01 type hash rosbags computes for every type used (`generate`);
- decodes payloads given to it and compares them with the values (`decode`), so the Rust
  test can check that rosbags reads Rust's bytes as the same message.

Values are chosen so that every rule of the encoding is exercised: strings of odd and even
length (and the empty string) before 8-byte-aligned doubles and after a 1-byte `byte`,
empty and non-empty sequences of doubles, strings and structs (structs holding sequences of
structs too), fixed-size covariance arrays, negative and large integers, non-ASCII UTF-8.
Every float is exactly representable in JSON (Python writes the shortest repr, which
round-trips).
"""

from __future__ import annotations

import json
from dataclasses import is_dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_typestore

ROSBAGS_STORE = Stores.ROS2_JAZZY
"""The rosbags type store the goldens are made with (message definitions of ROS 2 Jazzy)."""

HASH_STORES = (Stores.ROS2_JAZZY, Stores.ROS2_KILTED)
"""Type stores whose RIHS01 hashes are recorded (the Rust crate checks against each)."""

TYPES = (
    "builtin_interfaces/msg/Time",
    "std_msgs/msg/Header",
    "std_msgs/msg/MultiArrayDimension",
    "std_msgs/msg/MultiArrayLayout",
    "std_msgs/msg/Float64MultiArray",
    "geometry_msgs/msg/Vector3",
    "geometry_msgs/msg/Point",
    "geometry_msgs/msg/Quaternion",
    "geometry_msgs/msg/Pose",
    "geometry_msgs/msg/PoseWithCovariance",
    "geometry_msgs/msg/Twist",
    "geometry_msgs/msg/TwistWithCovariance",
    "geometry_msgs/msg/TwistStamped",
    "sensor_msgs/msg/Imu",
    "sensor_msgs/msg/JointState",
    "nav_msgs/msg/Odometry",
    "diagnostic_msgs/msg/KeyValue",
    "diagnostic_msgs/msg/DiagnosticStatus",
    "diagnostic_msgs/msg/DiagnosticArray",
    "action_msgs/msg/GoalStatusArray",
)
"""Every type whose hash is recorded (GoalStatusArray: its hash is also a public constant)."""


def _cov(n: int, scale: float, offset: float) -> list[float]:
    # Distinct, exactly representable values: k * 2^-m style numbers.
    return [offset + scale * (k + 1) for k in range(n)]


VALUES: dict[str, tuple[str, dict[str, Any]]] = {
    "twist_stamped": (
        "geometry_msgs/msg/TwistStamped",
        {
            "header": {"stamp": {"sec": 1718000000, "nanosec": 123456789}, "frame_id": "base_link"},
            "twist": {
                "linear": {"x": 0.5, "y": -0.25, "z": 0.125},
                "angular": {"x": 0.0625, "y": -0.03125, "z": 0.75},
            },
        },
    ),
    "imu": (
        "sensor_msgs/msg/Imu",
        {
            "header": {"stamp": {"sec": 42, "nanosec": 999999999}, "frame_id": "imu"},
            "orientation": {"x": 0.01, "y": -0.02, "z": 0.38268343236508978, "w": 0.92387953251128674},
            "orientation_covariance": _cov(9, 0.0009765625, 0.5),
            "angular_velocity": {"x": -0.001, "y": 0.002, "z": 1.25},
            "angular_velocity_covariance": _cov(9, 0.25, -1.0),
            "linear_acceleration": {"x": 0.1, "y": -0.2, "z": 9.80665},
            "linear_acceleration_covariance": _cov(9, 1.5, 3.0),
        },
    ),
    "joint_state": (
        "sensor_msgs/msg/JointState",
        {
            "header": {"stamp": {"sec": 7, "nanosec": 1}, "frame_id": ""},
            "name": ["left_wheel_joint", "right_wheel_joint"],
            "position": [12.5, -3.25],
            "velocity": [10.0, 9.5],
            "effort": [],
        },
    ),
    "joint_state_empty": (
        "sensor_msgs/msg/JointState",
        {
            "header": {"stamp": {"sec": -2, "nanosec": 300000000}, "frame_id": "a"},
            "name": [],
            "position": [],
            "velocity": [],
            "effort": [0.375],
        },
    ),
    "odometry": (
        "nav_msgs/msg/Odometry",
        {
            "header": {"stamp": {"sec": 2147483647, "nanosec": 500}, "frame_id": "odom"},
            "child_frame_id": "base_link",
            "pose": {
                "pose": {
                    "position": {"x": 1.5, "y": -2.75, "z": 0.0078125},
                    "orientation": {"x": 0.0, "y": 0.0, "z": 0.5, "w": 0.8660254037844386},
                },
                "covariance": _cov(36, 0.001, 0.0001),
            },
            "twist": {
                "twist": {
                    "linear": {"x": 0.33, "y": -0.01, "z": 0.002},
                    "angular": {"x": 0.003, "y": -0.004, "z": -0.6},
                },
                "covariance": _cov(36, -0.5, 100.0),
            },
        },
    ),
    "float64_multi_array": (
        "std_msgs/msg/Float64MultiArray",
        {
            "layout": {
                "dim": [
                    {"label": "wheels", "size": 2, "stride": 4},
                    {"label": "state", "size": 2, "stride": 2},
                ],
                "data_offset": 1,
            },
            "data": [9.0, 1.5, -2.5, 3.25, -4.125],
        },
    ),
    "float64_multi_array_empty": (
        "std_msgs/msg/Float64MultiArray",
        {"layout": {"dim": [], "data_offset": 0}, "data": []},
    ),
    # One status per level (OK, WARN, ERROR, STALE; `byte` levels, which rosbags packs as
    # signed int8, so only 0..127 round-trip through it), odd/even/empty/non-ASCII strings
    # right after the 1-byte level and around the value lists, empty and non-empty lists.
    "diagnostic_array": (
        "diagnostic_msgs/msg/DiagnosticArray",
        {
            "header": {"stamp": {"sec": 1718000123, "nanosec": 5}, "frame_id": ""},
            "status": [
                {
                    "level": 0,
                    "name": "wmr_controller: bot1",
                    "message": "drive: operator command",
                    "hardware_id": "bot1",
                    "values": [
                        {"key": "cycles", "value": "123456"},
                        {"key": "faults", "value": "0"},
                        {"key": "k", "value": ""},
                    ],
                },
                {
                    "level": 1,
                    "name": "wmr_controller: rover",
                    "message": "degraded: imu stale",
                    "hardware_id": "",
                    "values": [],
                },
                {
                    "level": 2,
                    "name": "motor_left",
                    "message": "overcurrent",
                    "hardware_id": "drv8874#1",
                    "values": [{"key": "temperature \u00b0C", "value": "81.5"}],
                },
                {"level": 3, "name": "imu", "message": "", "hardware_id": "", "values": []},
            ],
        },
    ),
}
"""Golden messages: name -> (ROS type, value as plain JSON data)."""


def typestore(store: Stores = ROSBAGS_STORE):
    """The rosbags type store used for the goldens."""
    return get_typestore(store)


def _build(ts, typename: str, value: Any) -> Any:
    """Builds a rosbags message object of `typename` from plain data."""
    cls = ts.types[typename]
    kwargs = {}
    for name, desc in ts.fielddefs[typename][1]:
        kwargs[name] = _build_field(ts, desc, value[name])
    return cls(**kwargs)


def _build_field(ts, desc, value: Any) -> Any:
    kind = desc[0]
    if kind == Nodetype.BASE:
        return value
    if kind == Nodetype.NAME:
        return _build(ts, desc[1], value)
    # ARRAY or SEQUENCE: desc[1] = (element desc, count)
    elem = desc[1][0]
    if elem[0] == Nodetype.BASE and elem[1][0] == "float64":
        return np.array(value, dtype=np.float64)
    if elem[0] == Nodetype.BASE:
        return list(value)
    return [_build(ts, elem[1], v) for v in value]


def to_plain(msg: Any, ts=None) -> Any:
    """Turns a rosbags message object into plain JSON data (the inverse of `_build`).

    Only the message's fields (rosbags' dataclasses also carry the constants, e.g.
    DiagnosticStatus.OK, and `__msgtype__`)."""
    if is_dataclass(msg):
        ts = ts if ts is not None else typestore()
        names = [name for name, _ in ts.fielddefs[msg.__msgtype__][1]]
        return {name: to_plain(getattr(msg, name), ts) for name in names}
    if isinstance(msg, np.ndarray):
        return [to_plain(v, ts) for v in msg.tolist()]
    if isinstance(msg, (list, tuple)):
        return [to_plain(v, ts) for v in msg]
    if isinstance(msg, (np.floating,)):
        return float(msg)
    if isinstance(msg, (np.integer,)):
        return int(msg)
    return msg


def encode(name: str) -> bytes:
    """The CDR payload rosbags writes for golden value `name` (little-endian)."""
    ts = typestore()
    typename, value = VALUES[name]
    return bytes(ts.serialize_cdr(_build(ts, typename, value), typename, little_endian=True))


def decode(typename: str, payload: bytes) -> Any:
    """rosbags' reading of a CDR payload of `typename`, as plain JSON data."""
    ts = typestore()
    return to_plain(ts.deserialize_cdr(payload, typename), ts)


def type_hashes() -> dict[str, dict[str, str]]:
    """RIHS01 hashes rosbags computes, per type store, for every type in `TYPES`."""
    out: dict[str, dict[str, str]] = {}
    for store in HASH_STORES:
        ts = typestore(store)
        out[store.value] = {t: ts.hash_rihs01(t) for t in TYPES}
    return out


def generate(out_dir: Path) -> None:
    """Writes `<name>.cdr` for every golden value, `values.json` and `type_hashes.json`."""
    import rosbags

    out_dir.mkdir(parents=True, exist_ok=True)
    for name in VALUES:
        (out_dir / f"{name}.cdr").write_bytes(encode(name))
        # rosbags must read its own bytes back as the same value.
        typename, value = VALUES[name]
        assert decode(typename, encode(name)) == value, name
    version = getattr(rosbags, "__version__", None)
    if version is None:
        from importlib.metadata import version as _v

        version = _v("rosbags")
    values = {
        "generator": f"rosbags {version}, store {ROSBAGS_STORE.value}",
        "messages": {n: {"type": t, "value": v} for n, (t, v) in VALUES.items()},
    }
    (out_dir / "values.json").write_text(json.dumps(values, indent=1) + "\n")
    hashes = {"generator": f"rosbags {version} Typestore.hash_rihs01", "stores": type_hashes()}
    (out_dir / "type_hashes.json").write_text(json.dumps(hashes, indent=1) + "\n")
