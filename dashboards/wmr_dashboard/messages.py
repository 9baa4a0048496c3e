"""Every protocol message as a frozen dataclass, with its fixed little-endian body layout.

Mirrors `protocol/src/messages.rs` (schema version 3) field for field and in the same order.
The body is bincode 1.3 with fixed-int little-endian encoding, which for these all-fixed-size
structs is plain packed little-endian: u64 -> "Q", f64 -> "d", u32 -> "I", enums -> u32
variant index. Units: times [ns], positions [m] of the axle midpoint, angles [rad], speeds
[m/s] and [rad/s], torques [N·m], slip ratios [1].
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass, fields
from typing import ClassVar


class MessageKind(enum.IntEnum):
    """Kind byte of the payload header."""

    SensorSample = 1
    ReferenceSample = 2
    TorqueCommand = 3
    SlipEstimate = 4
    ControllerStatus = 5
    PlantTruth = 6
    WheelSpeedCommand = 7


class ControllerMode(enum.IntEnum):
    """Operating mode of the controller for one robot (u32 variant index)."""

    Waiting = 0
    Tracking = 1
    SafeStop = 2


class ModeReason(enum.IntEnum):
    """Why the controller is in its current mode (u32 variant index)."""

    None_ = 0
    NoSensorData = 1
    NoReference = 2
    SensorTimeout = 3
    ReferenceStale = 4
    NumericalFault = 5
    Shutdown = 6
    TractionLimited = 7

    @property
    def label(self) -> str:
        """The Rust variant name (`None` for `None_`)."""
        return "None" if self is ModeReason.None_ else self.name


class CommandKind(enum.IntEnum):
    """What a TorqueCommand is (u32 variant index). Only `Answer` answers sample `seq`; the
    others are stops with zero torque."""

    Answer = 0
    Refused = 1
    WatchdogStop = 2
    ShutdownStop = 3

    @property
    def is_answer(self) -> bool:
        """True only for `Answer`."""
        return self is CommandKind.Answer


# Bits of SensorSample.valid.
VALID_ENCODERS = 1 << 0
VALID_YAW_RATE = 1 << 1
VALID_POSITION = 1 << 2
VALID_HEADING = 1 << 3
VALID_GROUND_SPEED = 1 << 4
VALID_MEASURED_TORQUE = 1 << 5
VALID_ALL = (VALID_ENCODERS | VALID_YAW_RATE | VALID_POSITION | VALID_HEADING
             | VALID_GROUND_SPEED | VALID_MEASURED_TORQUE)


@dataclass(frozen=True)
class MessageCounters:
    """Cumulative counts of messages accepted, repeated and rejected (by reason)."""

    sensor_accepted: int
    reference_accepted: int
    sensor_duplicate: int
    truncated: int
    oversize: int
    bad_magic: int
    bad_version: int
    wrong_kind: int
    malformed: int
    non_finite: int
    out_of_range: int
    reserved_bits: int
    stale_sequence: int


class Message:
    """Base of every wire message: `KIND`, and the body's struct format `FORMAT`."""

    KIND: ClassVar[MessageKind]
    FORMAT: ClassVar[str]

    @classmethod
    def body_len(cls) -> int:
        """Exact body length in bytes (the header not included)."""
        return struct.calcsize(cls.FORMAT)


@dataclass(frozen=True)
class SensorSample(Message):
    """Plant or real base -> controller, once per control period."""

    KIND: ClassVar[MessageKind] = MessageKind.SensorSample
    FORMAT: ClassVar[str] = "<QQdddddddddI"
    seq: int
    t_ns: int
    omega_l: float
    omega_r: float
    yaw_rate: float
    x: float
    y: float
    theta: float
    v: float
    tau_meas_l: float
    tau_meas_r: float
    valid: int


@dataclass(frozen=True)
class ReferenceSample(Message):
    """Planner -> controller: the reference trajectory at one instant."""

    KIND: ClassVar[MessageKind] = MessageKind.ReferenceSample
    FORMAT: ClassVar[str] = "<QQddddddd"
    seq: int
    t_ns: int
    x_r: float
    y_r: float
    theta_r: float
    v_r: float
    w_r: float
    v_r_dot: float
    w_r_dot: float


@dataclass(frozen=True)
class TorqueCommand(Message):
    """Controller -> base: the answer to one sensor sample, or a zero-torque stop (`kind`)."""

    KIND: ClassVar[MessageKind] = MessageKind.TorqueCommand
    FORMAT: ClassVar[str] = "<QQddIII"
    seq: int
    t_ns: int
    tau_l: float
    tau_r: float
    saturated: int
    mode: ControllerMode
    kind: CommandKind


@dataclass(frozen=True)
class WheelSpeedCommand(Message):
    """Controller -> base with its own wheel-speed loop (output mode `velocity`): the encoder
    wheel speed set-points [rad/s] answering one sensor sample, or a zero-speed stop (`kind`)."""

    KIND: ClassVar[MessageKind] = MessageKind.WheelSpeedCommand
    FORMAT: ClassVar[str] = "<QQddIII"
    seq: int
    t_ns: int
    omega_d_l: float
    omega_d_r: float
    limited: int
    mode: ControllerMode
    kind: CommandKind


@dataclass(frozen=True)
class SlipEstimate(Message):
    """Controller -> anyone: the slip observer's estimate after one sensor sample."""

    KIND: ClassVar[MessageKind] = MessageKind.SlipEstimate
    FORMAT: ClassVar[str] = "<QQdddddI"
    seq: int
    t_ns: int
    i_hat_l: float
    i_hat_r: float
    s1: float
    s2: float
    v_lat_hat: float
    flags: int


@dataclass(frozen=True)
class ControllerStatus(Message):
    """Controller -> anyone, at a lower rate: what the controller is doing for one robot."""

    KIND: ClassVar[MessageKind] = MessageKind.ControllerStatus
    FORMAT: ClassVar[str] = "<QQIIddddddddQQ" + "Q" * 13
    seq: int
    t_ns: int
    mode: ControllerMode
    reason: ModeReason
    x_e: float
    y_e: float
    theta_e: float
    s_l: float
    s_r: float
    u_hat_l: float
    u_hat_r: float
    ref_delay_s: float
    compute_ns: int
    watchdog_trips: int
    counters: MessageCounters


@dataclass(frozen=True)
class PlantTruth(Message):
    """Simulator -> dashboards and evaluation only."""

    KIND: ClassVar[MessageKind] = MessageKind.PlantTruth
    FORMAT: ClassVar[str] = "<QQ" + "d" * 14
    seq: int
    t_ns: int
    x: float
    y: float
    theta: float
    v: float
    w: float
    i_l: float
    i_r: float
    tau_d_l: float
    tau_d_r: float
    tau_l: float
    tau_r: float
    v_lat: float
    mu_l: float
    mu_r: float


MESSAGE_TYPES: dict[MessageKind, type[Message]] = {
    cls.KIND: cls
    for cls in (
        SensorSample,
        ReferenceSample,
        TorqueCommand,
        SlipEstimate,
        ControllerStatus,
        PlantTruth,
        WheelSpeedCommand,
    )
}

# Which fields hold an enum, per message type (the struct gives their raw u32 index).
ENUM_FIELDS: dict[type[Message], dict[str, type[enum.IntEnum]]] = {
    TorqueCommand: {"mode": ControllerMode, "kind": CommandKind},
    WheelSpeedCommand: {"mode": ControllerMode, "kind": CommandKind},
    ControllerStatus: {"mode": ControllerMode, "reason": ModeReason},
}


def field_names(cls: type[Message]) -> list[str]:
    """Field names of a message type, in wire order."""
    return [f.name for f in fields(cls)]  # type: ignore[arg-type]
