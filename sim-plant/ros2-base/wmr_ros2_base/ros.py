"""ROS 2 on Zenoh, from the outside: messages by rosbags, keys and attachment by the rules.

- `Ros`: builds and (de)serialises the messages with rosbags' ROS 2 Jazzy type store (CDR,
  little-endian, with the 4-byte encapsulation header).
- `key(...)`: the Zenoh key of a topic. rmw_zenoh: `<domain>/<topic without its leading and
  trailing '/'>/<pkg>::msg::dds_::<Name>_/<RIHS01 hash>`, the hash as rosbags computes it
  (REP-2011), or `TypeHashNotSupported` on Humble (`rmw_zenoh_humble`). zenoh-bridge-ros2dds: the topic without its leading `/`, under the bridge's
  namespace.
- `attachment(...)`: rmw_zenoh's per-sample attachment — sequence number (i64 LE), source
  timestamp (i64 LE, ns since the epoch), then the 16-byte publisher GID as a sequence (its
  length as LEB128, i.e. one byte 0x10).
"""

from __future__ import annotations

import struct
import time

import numpy as np
from rosbags.typesys import Stores, get_typestore

STORE = Stores.ROS2_JAZZY


def attachment(seq: int, gid: bytes) -> bytes:
    """rmw_zenoh's 33-byte attachment of sample `seq` from publisher `gid` (16 bytes)."""
    assert len(gid) == 16
    return struct.pack("<qq", seq, time.time_ns()) + bytes([16]) + gid


class Ros:
    """rosbags' type store and the messages the base speaks."""

    def __init__(self) -> None:
        self.ts = get_typestore(STORE)
        t = self.ts.types
        self._time = t["builtin_interfaces/msg/Time"]
        self._header = t["std_msgs/msg/Header"]
        self._vec = t["geometry_msgs/msg/Vector3"]
        self._quat = t["geometry_msgs/msg/Quaternion"]
        self._point = t["geometry_msgs/msg/Point"]
        self._pose = t["geometry_msgs/msg/Pose"]
        self._pose_cov = t["geometry_msgs/msg/PoseWithCovariance"]
        self._twist = t["geometry_msgs/msg/Twist"]
        self._twist_cov = t["geometry_msgs/msg/TwistWithCovariance"]
        self._twist_stamped = t["geometry_msgs/msg/TwistStamped"]
        self._imu = t["sensor_msgs/msg/Imu"]
        self._joint_state = t["sensor_msgs/msg/JointState"]
        self._odometry = t["nav_msgs/msg/Odometry"]

    def type_hash(self, typename: str) -> str:
        return self.ts.hash_rihs01(typename)

    def key(self, fmt: str, domain: int, topic: str, typename: str, bridge_ns: str = "/") -> str:
        name = topic.strip("/")
        if fmt in ("rmw_zenoh", "rmw_zenoh_humble"):
            # Humble's type support has no type hashes: rmw_zenoh puts this in their place.
            th = "TypeHashNotSupported" if fmt == "rmw_zenoh_humble" else self.type_hash(typename)
            pkg, kind, short = typename.split("/")
            return f"{domain}/{name}/{pkg}::{kind}::dds_::{short}_/{th}"
        if fmt == "bridge":
            ns = bridge_ns.strip("/")
            return f"{ns}/{name}" if ns else name
        raise ValueError(f"key format {fmt!r}")

    def _hdr(self, t_ns: int, frame: str):
        return self._header(stamp=self._time(sec=t_ns // 1_000_000_000,
                                              nanosec=t_ns % 1_000_000_000), frame_id=frame)

    def _v(self, x: float = 0.0, y: float = 0.0, z: float = 0.0):
        return self._vec(x=x, y=y, z=z)

    def twist_stamped(self, t_ns: int, v: float, w: float) -> bytes:
        m = self._twist_stamped(header=self._hdr(t_ns, "base_link"),
                                twist=self._twist(linear=self._v(v), angular=self._v(z=w)))
        return bytes(self.ts.serialize_cdr(m, m.__msgtype__))

    def imu(self, t_ns: int, yaw: float, yaw_rate: float) -> bytes:
        cov = np.zeros(9)
        m = self._imu(header=self._hdr(t_ns, "imu_link"),
                      orientation=self._quat(x=0.0, y=0.0, z=np.sin(yaw / 2), w=np.cos(yaw / 2)),
                      orientation_covariance=cov, angular_velocity=self._v(z=yaw_rate),
                      angular_velocity_covariance=cov, linear_acceleration=self._v(),
                      linear_acceleration_covariance=cov)
        return bytes(self.ts.serialize_cdr(m, m.__msgtype__))

    def odometry(self, t_ns: int, x: float, y: float, yaw: float, v: float, w: float) -> bytes:
        cov = np.zeros(36)
        m = self._odometry(
            header=self._hdr(t_ns, "odom"), child_frame_id="base_link",
            pose=self._pose_cov(pose=self._pose(position=self._point(x=x, y=y, z=0.0),
                                                orientation=self._quat(x=0.0, y=0.0,
                                                                       z=np.sin(yaw / 2),
                                                                       w=np.cos(yaw / 2))),
                                covariance=cov),
            twist=self._twist_cov(twist=self._twist(linear=self._v(v), angular=self._v(z=w)),
                                  covariance=cov))
        return bytes(self.ts.serialize_cdr(m, m.__msgtype__))

    def joint_state(self, t_ns: int, names: list[str], velocity: list[float],
                    effort: list[float]) -> bytes:
        m = self._joint_state(header=self._hdr(t_ns, "base_link"), name=names,
                              position=np.zeros(len(names)), velocity=np.array(velocity),
                              effort=np.array(effort))
        return bytes(self.ts.serialize_cdr(m, m.__msgtype__))

    def decode(self, payload: bytes, typename: str):
        return self.ts.deserialize_cdr(payload, typename)
