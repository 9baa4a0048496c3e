//! Every message of the system, as plain serde structs with a fixed wire layout.
//!
//! Wheel order is always `[left, right]`. Times are nanoseconds on the *plant* clock (the
//! clock of the base or simulator that produced the sensor sample); the controller never uses
//! its own wall clock inside the control law, so a run is reproducible.
//!
//! Frames and points: the world frame has x forward (east), y left, z up; a heading θ is
//! counter-clockwise from the world x axis. Positions `x, y` and the ground speed `v` are
//! those of the axle midpoint (the point between the two wheels; the centre of mass is `d`
//! ahead of it). Tracking errors are in the robot frame, reference minus actual.
//!
//! Every field is fixed-size (no `Option`, no strings, no vectors), so each message has one
//! constant [`WireMessage::BODY_LEN`] and every field a constant byte offset, which
//! `protocol/README.md` lists. Enums are encoded as their `u32` variant index.
//!
//! One file (~450 lines, most of it field docs) on purpose: it mirrors the specification
//! table by table, and `tests/spec_offsets.rs` checks the two against each other.

use serde::{Deserialize, Serialize};

/// Kind byte of the payload header: which message the body holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum MessageKind {
    /// [`SensorSample`].
    SensorSample = 1,
    /// [`ReferenceSample`].
    ReferenceSample = 2,
    /// [`TorqueCommand`].
    TorqueCommand = 3,
    /// [`SlipEstimate`].
    SlipEstimate = 4,
    /// [`ControllerStatus`].
    ControllerStatus = 5,
    /// [`PlantTruth`].
    PlantTruth = 6,
    /// [`WheelSpeedCommand`].
    WheelSpeedCommand = 7,
}

impl MessageKind {
    /// All kinds, in kind-byte order.
    pub const ALL: [MessageKind; 7] = [
        MessageKind::SensorSample,
        MessageKind::ReferenceSample,
        MessageKind::TorqueCommand,
        MessageKind::SlipEstimate,
        MessageKind::ControllerStatus,
        MessageKind::PlantTruth,
        MessageKind::WheelSpeedCommand,
    ];

    /// The kind for a header's kind byte, if it is one this version knows.
    pub fn from_byte(b: u8) -> Option<Self> {
        Self::ALL.into_iter().find(|k| *k as u8 == b)
    }

    /// Body length in bytes of this kind (the header not included).
    pub fn body_len(self) -> usize {
        match self {
            MessageKind::SensorSample => SensorSample::BODY_LEN,
            MessageKind::ReferenceSample => ReferenceSample::BODY_LEN,
            MessageKind::TorqueCommand => TorqueCommand::BODY_LEN,
            MessageKind::SlipEstimate => SlipEstimate::BODY_LEN,
            MessageKind::ControllerStatus => ControllerStatus::BODY_LEN,
            MessageKind::PlantTruth => PlantTruth::BODY_LEN,
            MessageKind::WheelSpeedCommand => WheelSpeedCommand::BODY_LEN,
        }
    }

    /// Human-readable name, as used in the golden index and in logs.
    pub fn name(self) -> &'static str {
        match self {
            MessageKind::SensorSample => "SensorSample",
            MessageKind::ReferenceSample => "ReferenceSample",
            MessageKind::TorqueCommand => "TorqueCommand",
            MessageKind::SlipEstimate => "SlipEstimate",
            MessageKind::ControllerStatus => "ControllerStatus",
            MessageKind::PlantTruth => "PlantTruth",
            MessageKind::WheelSpeedCommand => "WheelSpeedCommand",
        }
    }
}

/// A message that can travel on the wire.
pub trait WireMessage: Serialize + for<'de> Deserialize<'de> {
    /// Kind byte written in the header.
    const KIND: MessageKind;
    /// Exact body length in bytes (bincode, fixed-int, little-endian).
    const BODY_LEN: usize;
}

/// Bits of [`SensorSample::valid`]: which fields the base actually measured in this sample.
pub mod sensor_valid {
    /// `omega_l`, `omega_r` (wheel encoders).
    pub const ENCODERS: u32 = 1 << 0;
    /// `yaw_rate` (IMU gyro z).
    pub const YAW_RATE: u32 = 1 << 1;
    /// `x`, `y` (localisation position).
    pub const POSITION: u32 = 1 << 2;
    /// `theta` (localisation heading).
    pub const HEADING: u32 = 1 << 3;
    /// `v` (ground speed: optical flow, GNSS, fused odometry).
    pub const GROUND_SPEED: u32 = 1 << 4;
    /// `tau_meas_l`, `tau_meas_r` (measured motor torque, e.g. from motor current).
    pub const MEASURED_TORQUE: u32 = 1 << 5;
    /// Every defined bit (every signal present).
    pub const ALL: u32 = ENCODERS | YAW_RATE | POSITION | HEADING | GROUND_SPEED | MEASURED_TORQUE;
    /// Bits this version does not define: a sender writes 0, a receiver rejects a sample with
    /// any of them set.
    pub const RESERVED: u32 = !ALL;
}

/// Plant or real base → controller, once per control period.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SensorSample {
    /// Sequence number, strictly increasing per robot.
    pub seq: u64,
    /// Sample time [ns, plant clock].
    pub t_ns: u64,
    /// Left encoder wheel speed ω_l [rad/s].
    pub omega_l: f64,
    /// Right encoder wheel speed ω_r [rad/s].
    pub omega_r: f64,
    /// IMU yaw rate θ̇ [rad/s].
    pub yaw_rate: f64,
    /// Localisation position x [m] of the axle midpoint, world frame.
    pub x: f64,
    /// Localisation position y [m] of the axle midpoint, world frame.
    pub y: f64,
    /// Localisation heading θ [rad], counter-clockwise from the world x axis; any winding
    /// (continuous or wrapped: receivers accept both).
    pub theta: f64,
    /// Ground speed v [m/s] of the axle midpoint along the heading, where the base measures one.
    pub v: f64,
    /// Measured (applied) left motor torque τ_meas,l [N·m], as the base reports it (e.g. from
    /// the motor current).
    pub tau_meas_l: f64,
    /// Measured (applied) right motor torque τ_meas,r [N·m].
    pub tau_meas_r: f64,
    /// Validity bitmask, see [`sensor_valid`]. A field whose bit is clear must be ignored;
    /// reserved bits must be 0.
    pub valid: u32,
}

impl WireMessage for SensorSample {
    const KIND: MessageKind = MessageKind::SensorSample;
    const BODY_LEN: usize = 8 + 8 + 9 * 8 + 4;
}

impl SensorSample {
    /// True if `self` repeats `last` (same `seq` and `t_ns`): a base re-sending a sample whose
    /// answer it did not get. The controller answers a repeat of its last accepted sample
    /// again, without stepping twice, and counts it in [`MessageCounters::sensor_duplicate`].
    pub fn is_repeat_of(&self, last: &SensorSample) -> bool {
        self.seq == last.seq && self.t_ns == last.t_ns
    }
}

/// Planner → controller: the reference trajectory at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ReferenceSample {
    /// Sequence number, strictly increasing per robot.
    pub seq: u64,
    /// Time this reference point belongs to [ns, plant clock].
    pub t_ns: u64,
    /// Reference position x_r [m] of the axle midpoint, world frame.
    pub x_r: f64,
    /// Reference position y_r [m] of the axle midpoint, world frame.
    pub y_r: f64,
    /// Reference heading θ_r [rad], counter-clockwise from the world x axis, any winding.
    pub theta_r: f64,
    /// Reference linear speed v_r [m/s].
    pub v_r: f64,
    /// Reference angular speed w_r [rad/s].
    pub w_r: f64,
    /// Reference linear acceleration v̇_r [m/s²].
    pub v_r_dot: f64,
    /// Reference angular acceleration ẇ_r [rad/s²].
    pub w_r_dot: f64,
}

impl WireMessage for ReferenceSample {
    const KIND: MessageKind = MessageKind::ReferenceSample;
    const BODY_LEN: usize = 8 + 8 + 7 * 8;
}

/// Operating mode of the controller for one robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum ControllerMode {
    /// Waiting for the first sensor sample and reference; torque is zero.
    #[default]
    Waiting,
    /// Closed-loop tracking.
    Tracking,
    /// Safe stop: torque forced to zero (see [`ModeReason`]); resumes by itself with the next
    /// accepted sample, except after shutdown.
    SafeStop,
}

/// Why the controller is in its current mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum ModeReason {
    /// Nothing to report.
    #[default]
    None,
    /// No sensor sample received yet.
    NoSensorData,
    /// No reference received yet.
    NoReference,
    /// Sensor samples stopped for longer than the watchdog time.
    SensorTimeout,
    /// The reference is stale; its speed is being ramped down.
    ReferenceStale,
    /// The controller state became non-finite; it was reset.
    NumericalFault,
    /// The service is shutting down; the final torque is zero.
    Shutdown,
    /// Tracking, but the floor cannot deliver the reference: it is followed slowed along its
    /// path (`ControllerStatus::ref_delay_s` behind the planner's), and caught up when grip
    /// returns.
    TractionLimited,
}

/// Bits of [`TorqueCommand::saturated`].
pub mod saturation {
    /// τ_l was clipped to the torque limit.
    pub const LEFT: u32 = 1 << 0;
    /// τ_r was clipped to the torque limit.
    pub const RIGHT: u32 = 1 << 1;
    /// Every defined bit.
    pub const ALL: u32 = LEFT | RIGHT;
    /// Bits this version does not define: senders write 0, receivers reject.
    pub const RESERVED: u32 = !ALL;
}

/// What a [`TorqueCommand`] is: an answer to a sensor sample, or one of the zero-torque
/// commands that are not.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum CommandKind {
    /// The control law's answer to sensor sample `seq` (`t_ns` is that sample's time). The
    /// torque may be zero (mode `Waiting` before the first reference, or `SafeStop` after a
    /// numerical fault).
    #[default]
    Answer,
    /// Sensor sample `seq`/`t_ns` decoded but failed validation; zero torque. Lets a base tell
    /// a refused sample from a lost packet.
    Refused,
    /// The controller's sensor watchdog fired; zero torque. `seq`/`t_ns` are those of the last
    /// accepted sample, but this is *not* an answer to it.
    WatchdogStop,
    /// The controller is shutting down; zero torque. `seq`/`t_ns` as for `WatchdogStop`.
    ShutdownStop,
}

impl CommandKind {
    /// All kinds, in wire order (the `u32` value is the index).
    pub const ALL: [CommandKind; 4] = [
        CommandKind::Answer,
        CommandKind::Refused,
        CommandKind::WatchdogStop,
        CommandKind::ShutdownStop,
    ];

    /// The variant name, as in the golden index and in logs.
    pub fn name(self) -> &'static str {
        match self {
            CommandKind::Answer => "Answer",
            CommandKind::Refused => "Refused",
            CommandKind::WatchdogStop => "WatchdogStop",
            CommandKind::ShutdownStop => "ShutdownStop",
        }
    }

    /// True only for [`CommandKind::Answer`]: the one kind a base may apply as the answer to
    /// the sample it sent. Every other kind is a stop and carries zero torque.
    pub fn is_answer(self) -> bool {
        self == CommandKind::Answer
    }
}

/// Controller → base: the wheel torques for one sensor sample, or a zero-torque stop.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TorqueCommand {
    /// Sequence number of the [`SensorSample`] this command answers (`Answer`) or refuses
    /// (`Refused`), or of the last accepted one (`WatchdogStop`, `ShutdownStop`).
    pub seq: u64,
    /// Sample time of that sensor sample [ns, plant clock].
    pub t_ns: u64,
    /// Left wheel torque τ_l [N·m].
    pub tau_l: f64,
    /// Right wheel torque τ_r [N·m].
    pub tau_r: f64,
    /// Saturation flags, see [`saturation`].
    pub saturated: u32,
    /// Controller mode that produced this command.
    pub mode: ControllerMode,
    /// What this command is; only [`CommandKind::Answer`] answers sample `seq`.
    pub kind: CommandKind,
}

impl WireMessage for TorqueCommand {
    const KIND: MessageKind = MessageKind::TorqueCommand;
    const BODY_LEN: usize = 8 + 8 + 8 + 8 + 4 + 4 + 4;
}

/// Bits of [`WheelSpeedCommand::limited`].
pub mod wheel_speed_limit {
    /// ω_d,l was capped (compensation factor, |ω_d| or rate limit).
    pub const LEFT: u32 = 1 << 0;
    /// ω_d,r was capped.
    pub const RIGHT: u32 = 1 << 1;
    /// Every defined bit.
    pub const ALL: u32 = LEFT | RIGHT;
    /// Bits this version does not define: senders write 0, receivers reject.
    pub const RESERVED: u32 = !ALL;
}

/// Controller → a base with its own wheel-speed loop (output mode `velocity`): the wheel
/// speed set-points for one sensor sample, or a zero-speed stop. Same `seq` / `t_ns` / `mode`
/// / `kind` semantics as [`TorqueCommand`]: only an [`CommandKind::Answer`] answers sample
/// `seq`; every other kind is a stop with zero wheel speed (the base brakes its wheels to
/// standstill with its own loop).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct WheelSpeedCommand {
    /// Sequence number of the [`SensorSample`] this command answers (`Answer`) or refuses
    /// (`Refused`), or of the last accepted one (`WatchdogStop`, `ShutdownStop`).
    pub seq: u64,
    /// Sample time of that sensor sample [ns, plant clock].
    pub t_ns: u64,
    /// Left encoder wheel speed set-point ω_d,l [rad/s] (slip-compensated:
    /// η_d,l / (1 − î_l), capped).
    pub omega_d_l: f64,
    /// Right encoder wheel speed set-point ω_d,r [rad/s].
    pub omega_d_r: f64,
    /// Cap flags, see [`wheel_speed_limit`].
    pub limited: u32,
    /// Controller mode that produced this command.
    pub mode: ControllerMode,
    /// What this command is; only [`CommandKind::Answer`] answers sample `seq`.
    pub kind: CommandKind,
}

impl WireMessage for WheelSpeedCommand {
    const KIND: MessageKind = MessageKind::WheelSpeedCommand;
    const BODY_LEN: usize = 8 + 8 + 8 + 8 + 4 + 4 + 4;
}

/// Bits of [`SlipEstimate::flags`].
pub mod slip_flags {
    /// î_l is held (left wheel too slow to estimate).
    pub const HELD_LEFT: u32 = 1 << 0;
    /// î_r is held (right wheel too slow to estimate).
    pub const HELD_RIGHT: u32 = 1 << 1;
    /// The active controller has no slip observer; î is zero.
    pub const NO_OBSERVER: u32 = 1 << 2;
    /// Traction control limits the left wheel: its slip passed the tyre's peak, its torque is
    /// backed off.
    pub const TRACTION_LEFT: u32 = 1 << 3;
    /// Traction control limits the right wheel.
    pub const TRACTION_RIGHT: u32 = 1 << 4;
    /// The left wheel spins much faster than the ground passes (|ω| > 1.5 |η̂| + 5 rad/s):
    /// flagged, still controlled.
    pub const SPIN_LEFT: u32 = 1 << 5;
    /// The right wheel spins much faster than the ground passes.
    pub const SPIN_RIGHT: u32 = 1 << 6;
    /// Every defined bit.
    pub const ALL: u32 = HELD_LEFT
        | HELD_RIGHT
        | NO_OBSERVER
        | TRACTION_LEFT
        | TRACTION_RIGHT
        | SPIN_LEFT
        | SPIN_RIGHT;
    /// Bits this version does not define: senders write 0, receivers reject.
    pub const RESERVED: u32 = !ALL;
}

/// Controller → anyone: the slip observer's estimate after one sensor sample.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SlipEstimate {
    /// Sequence number of the [`SensorSample`] this estimate follows.
    pub seq: u64,
    /// Sample time of that sensor sample [ns, plant clock].
    pub t_ns: u64,
    /// Estimated left slip ratio î_l = 1 − η_l/ω_l [1], in (−1, 1): positive under traction
    /// slip (the wheel spins faster than the ground passes), negative in a braking skid.
    pub i_hat_l: f64,
    /// Estimated right slip ratio î_r [1], in (−1, 1).
    pub i_hat_r: f64,
    /// Observer sliding variable s₁ = θ − θ̂₁ [rad].
    pub s1: f64,
    /// Observer sliding variable s₂ = θ − θ̂₂ [rad].
    pub s2: f64,
    /// Estimated lateral (side-slip) velocity of the axle midpoint in the robot frame,
    /// positive to the robot's left [m/s]; 0 without lateral estimation.
    pub v_lat_hat: f64,
    /// Flags, see [`slip_flags`].
    pub flags: u32,
}

impl WireMessage for SlipEstimate {
    const KIND: MessageKind = MessageKind::SlipEstimate;
    const BODY_LEN: usize = 8 + 8 + 5 * 8 + 4;
}

/// Counts of messages accepted and rejected, by reason, for one robot.
///
/// Every counter is cumulative since the controller started.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct MessageCounters {
    /// Sensor samples accepted.
    pub sensor_accepted: u64,
    /// References accepted, including repeats of one held or passed (a re-sent window).
    pub reference_accepted: u64,
    /// Sensor samples that repeated the last accepted one (same `seq` and `t_ns`): answered
    /// again with the same command, not stepped, and not a rejection.
    pub sensor_duplicate: u64,
    /// Payloads shorter than the header or the body.
    pub truncated: u64,
    /// Payloads longer than the message (trailing bytes) or than the size limit.
    pub oversize: u64,
    /// Payloads without the protocol magic.
    pub bad_magic: u64,
    /// Payloads of another schema version.
    pub bad_version: u64,
    /// Payloads whose kind does not belong on the key they arrived on.
    pub wrong_kind: u64,
    /// Bodies that did not decode (e.g. an unknown enum value).
    pub malformed: u64,
    /// Messages with a NaN or infinite field.
    pub non_finite: u64,
    /// Messages with a field outside its physical range.
    pub out_of_range: u64,
    /// Messages with a reserved bit set in a bitmask (header flags, validity bits).
    pub reserved_bits: u64,
    /// Messages whose sequence number did not move forward.
    pub stale_sequence: u64,
}

impl MessageCounters {
    /// Number of counters [1].
    pub const COUNT: usize = 13;
    /// Encoded length [bytes] (every counter a `u64`).
    pub const LEN: usize = Self::COUNT * 8;
}

/// Controller → anyone, at a lower rate: what the controller is doing for one robot.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ControllerStatus {
    /// Sequence number of the last accepted [`SensorSample`].
    pub seq: u64,
    /// Sample time of that sensor sample [ns, plant clock].
    pub t_ns: u64,
    /// Current mode.
    pub mode: ControllerMode,
    /// Why the controller is in this mode.
    pub reason: ModeReason,
    /// Longitudinal tracking error x_e [m]: reference minus actual position, along the
    /// robot's heading.
    pub x_e: f64,
    /// Lateral tracking error y_e [m]: reference minus actual position, to the robot's left.
    pub y_e: f64,
    /// Heading error θ_e = θ_r − θ [rad], wrapped to (−π, π].
    pub theta_e: f64,
    /// Dynamic-loop sliding variable s_l [rad/s].
    pub s_l: f64,
    /// Dynamic-loop sliding variable s_r [rad/s].
    pub s_r: f64,
    /// FWNN output û_l [N·m].
    pub u_hat_l: f64,
    /// FWNN output û_r [N·m].
    pub u_hat_r: f64,
    /// How far the tracked reference lags the planner's [s of path time]: traction control
    /// slowed it (reason `TractionLimited`) and it has not caught up yet; 0 otherwise.
    pub ref_delay_s: f64,
    /// Wall time the last control step took [ns] (decode to encode, controller clock).
    pub compute_ns: u64,
    /// Number of watchdog trips into safe-stop since start.
    pub watchdog_trips: u64,
    /// Message counters.
    pub counters: MessageCounters,
}

impl WireMessage for ControllerStatus {
    const KIND: MessageKind = MessageKind::ControllerStatus;
    const BODY_LEN: usize = 8 + 8 + 4 + 4 + 8 * 8 + 8 + 8 + MessageCounters::LEN;
}

/// Simulator → dashboards and evaluation only; the controller never subscribes to it.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PlantTruth {
    /// Sequence number of the [`SensorSample`] published at the same instant.
    pub seq: u64,
    /// Simulation time [ns].
    pub t_ns: u64,
    /// True position x [m] of the axle midpoint.
    pub x: f64,
    /// True position y [m] of the axle midpoint.
    pub y: f64,
    /// True heading θ [rad] (continuous).
    pub theta: f64,
    /// True ground speed v [m/s] of the axle midpoint.
    pub v: f64,
    /// True yaw rate w [rad/s].
    pub w: f64,
    /// True left slip ratio i_l [1].
    pub i_l: f64,
    /// True right slip ratio i_r [1].
    pub i_r: f64,
    /// Applied disturbance torque τ_d,l [N·m].
    pub tau_d_l: f64,
    /// Applied disturbance torque τ_d,r [N·m].
    pub tau_d_r: f64,
    /// Torque applied to the left wheel in this step [N·m] (after actuator limits).
    pub tau_l: f64,
    /// Torque applied to the right wheel in this step [N·m] (after actuator limits).
    pub tau_r: f64,
    /// True lateral (side-slip) velocity of the axle midpoint in the robot frame, positive to
    /// the robot's left [m/s] (0 in a plant without lateral slip).
    pub v_lat: f64,
    /// Friction coefficient of the floor under the left wheel [1] (0: not modelled).
    pub mu_l: f64,
    /// Friction coefficient of the floor under the right wheel [1] (0: not modelled).
    pub mu_r: f64,
}

impl WireMessage for PlantTruth {
    const KIND: MessageKind = MessageKind::PlantTruth;
    const BODY_LEN: usize = 8 + 8 + 14 * 8;
}
