//! The signals between the systems of the diagram, independent of any wire format.
//!
//! A plant produces [`Measurement`]s, a planner [`Reference`]s, and the controller consumes
//! both; the service and the plant node convert them to and from `wmr-protocol` messages at
//! their boundary. Times are nanoseconds on the robot's clock (the clock of the base that
//! took the measurement). Points: `x, y` and `v` are those of the axle midpoint; headings are
//! continuous (any winding).

/// Validity bits of [`Measurement::valid`]: a signal whose bit is clear is ignored by every
/// consumer (the bit positions equal the wire protocol's `sensor_valid`).
pub mod measured {
    /// Encoder wheel speeds ω_l, ω_r.
    pub const ENCODERS: u32 = 1 << 0;
    /// IMU yaw rate.
    pub const YAW_RATE: u32 = 1 << 1;
    /// Position x, y.
    pub const POSITION: u32 = 1 << 2;
    /// Heading θ.
    pub const HEADING: u32 = 1 << 3;
    /// Ground speed v.
    pub const GROUND_SPEED: u32 = 1 << 4;
    /// Measured motor torque τ_meas (e.g. from motor current).
    pub const MEASURED_TORQUE: u32 = 1 << 5;
    /// Every defined bit.
    pub const ALL: u32 = ENCODERS | YAW_RATE | POSITION | HEADING | GROUND_SPEED | MEASURED_TORQUE;
}

/// What a base measures at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Measurement {
    /// Sample time on the robot's clock [ns].
    pub t_ns: u64,
    /// Left encoder wheel speed ω_l [rad/s].
    pub omega_l: f64,
    /// Right encoder wheel speed ω_r [rad/s].
    pub omega_r: f64,
    /// IMU yaw rate θ̇ [rad/s], counter-clockwise positive.
    pub yaw_rate: f64,
    /// Axle-midpoint position x [m] (world frame).
    pub x: f64,
    /// Axle-midpoint position y [m] (world frame).
    pub y: f64,
    /// Heading θ [rad], counter-clockwise from the world x axis, continuous.
    pub theta: f64,
    /// Ground speed v of the axle midpoint along the heading [m/s].
    pub v: f64,
    /// Measured left motor torque [N·m].
    pub tau_meas_l: f64,
    /// Measured right motor torque [N·m].
    pub tau_meas_r: f64,
    /// [`measured`] bits of the signals present.
    pub valid: u32,
}

/// A point of the reference trajectory (a unicycle: pose, speeds and their derivatives).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Reference {
    /// Time on the robot's clock this point is for [ns].
    pub t_ns: u64,
    /// Reference position x_r [m].
    pub x_r: f64,
    /// Reference position y_r [m].
    pub y_r: f64,
    /// Reference heading θ_r [rad] (continuous).
    pub theta_r: f64,
    /// Reference linear speed v_r [m/s].
    pub v_r: f64,
    /// Reference yaw rate w_r [rad/s].
    pub w_r: f64,
    /// Reference linear acceleration v̇_r [m/s²].
    pub v_r_dot: f64,
    /// Reference yaw acceleration ẇ_r [rad/s²].
    pub w_r_dot: f64,
}
