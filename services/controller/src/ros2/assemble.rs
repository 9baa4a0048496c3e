//! ROS 2 messages ↔ the controller's signals, without I/O.
//!
//! - [`SampleAssembler`]: one control step per `sensor_msgs/JointState` (its header stamp is
//!   the sample time), joined with the newest `sensor_msgs/Imu` (yaw rate) and
//!   `nav_msgs/Odometry` (pose, forward speed) whose stamps are within the allowed skew; the
//!   heading is unwrapped (a quaternion's yaw jumps by 2π, the controller's θ is continuous).
//! - [`TwistReference`]: `geometry_msgs/TwistStamped` commands integrated into a unicycle
//!   reference on the robot's clock, starting from the robot's pose at the first sample; a
//!   twist older than the timeout counts as zero (the reference stops, the robot holds it).
//! - [`SlipOdometry`]: odometry from the slip-corrected ground wheel speeds η̂ = (1 − î) ω.
//! - [`command`], [`wheel_speeds`], [`slip`]: the controller's outputs as
//!   `std_msgs/Float64MultiArray`;
//!   [`diagnostics`]: its status as `diagnostic_msgs/DiagnosticArray`.

use std::f64::consts::PI;

use wmr_model::measured;
use wmr_protocol::{
    ControllerMode, ControllerStatus, ReferenceSample, SensorSample, SlipEstimate, TorqueCommand,
    WheelSpeedCommand,
};
use wmr_ros2::msgs::{
    DiagnosticArray, DiagnosticStatus, Float64MultiArray, Header, Imu, JointState, Odometry, Point,
    Pose, PoseWithCovariance, Quaternion, Time, Twist, TwistWithCovariance, Vector3,
};

/// Why a ROS 2 input made no sample.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AssembleError {
    /// The JointState names neither or only one of the wheel joints.
    #[error("JointState has no joint {0:?}")]
    MissingJoint(String),
    /// The JointState has a name without a velocity.
    #[error("JointState has {names} names but {velocities} velocities")]
    NoVelocity {
        /// Names given.
        names: usize,
        /// Velocities given.
        velocities: usize,
    },
    /// A stamp before the epoch of the robot's clock.
    #[error("negative header stamp {0} ns")]
    NegativeStamp(i64),
}

/// The index of `joint` in `js` and its velocity [rad/s] and effort [N·m] (if given).
fn joint(js: &JointState, joint: &str) -> Result<(f64, Option<f64>), AssembleError> {
    let i = js
        .name
        .iter()
        .position(|n| n == joint)
        .ok_or_else(|| AssembleError::MissingJoint(joint.to_string()))?;
    let v = *js.velocity.get(i).ok_or(AssembleError::NoVelocity {
        names: js.name.len(),
        velocities: js.velocity.len(),
    })?;
    Ok((v, js.effort.get(i).copied()))
}

fn stamp_ns(h: &Header) -> Result<u64, AssembleError> {
    let ns = h.stamp.as_nanos();
    u64::try_from(ns).map_err(|_| AssembleError::NegativeStamp(ns))
}

/// A continuous angle from samples of one wrapped to (−π, π].
#[derive(Debug, Clone, Copy, Default)]
pub struct Unwrap {
    last: Option<f64>,
}

impl Unwrap {
    /// The continuous angle nearest the previous one that equals `wrapped` modulo 2π [rad].
    pub fn next(&mut self, wrapped: f64) -> f64 {
        let out = match self.last {
            None => wrapped,
            Some(last) => last + (wrapped - last + PI).rem_euclid(2.0 * PI) - PI,
        };
        self.last = Some(out);
        out
    }
}

/// Joins the ROS 2 inputs of one robot into sensor samples.
#[derive(Debug, Clone)]
pub struct SampleAssembler {
    left: String,
    right: String,
    max_skew_ns: u64,
    /// (stamp [ns], yaw rate [rad/s]).
    imu: Option<(u64, f64)>,
    /// (stamp [ns], x [m], y [m], continuous θ [rad], v [m/s]).
    odom: Option<(u64, f64, f64, f64, f64)>,
    heading: Unwrap,
    last: Option<SensorSample>,
}

impl SampleAssembler {
    /// An assembler for the wheel joints `left`, `right`; inputs more than `max_skew_ns`
    /// apart are not joined.
    pub fn new(left: &str, right: &str, max_skew_ns: u64) -> Self {
        SampleAssembler {
            left: left.into(),
            right: right.into(),
            max_skew_ns,
            imu: None,
            odom: None,
            heading: Unwrap::default(),
            last: None,
        }
    }

    /// Takes an IMU message (its yaw rate).
    pub fn on_imu(&mut self, imu: &Imu) -> Result<(), AssembleError> {
        self.imu = Some((stamp_ns(&imu.header)?, imu.angular_velocity.z));
        Ok(())
    }

    /// Takes a localisation odometry message (pose in `odom`, forward speed in `base_link`).
    pub fn on_odometry(&mut self, o: &Odometry) -> Result<(), AssembleError> {
        let t = stamp_ns(&o.header)?;
        let p = &o.pose.pose;
        let theta = self.heading.next(p.orientation.yaw());
        self.odom = Some((t, p.position.x, p.position.y, theta, o.twist.twist.linear.x));
        Ok(())
    }

    /// A JointState is a control step: the sensor sample it makes with the newest IMU and
    /// odometry. The same stamp again is the same sample (the same `seq`: a base that
    /// re-sends); a new stamp is the next.
    pub fn on_joint_state(&mut self, js: &JointState) -> Result<SensorSample, AssembleError> {
        let t_ns = stamp_ns(&js.header)?;
        let (omega_l, tau_l) = joint(js, &self.left)?;
        let (omega_r, tau_r) = joint(js, &self.right)?;
        let fresh = |t: u64| t.abs_diff(t_ns) <= self.max_skew_ns;
        let mut s = SensorSample {
            seq: 0,
            t_ns,
            omega_l,
            omega_r,
            valid: measured::ENCODERS,
            ..Default::default()
        };
        if let (Some(l), Some(r)) = (tau_l, tau_r) {
            s.tau_meas_l = l;
            s.tau_meas_r = r;
            s.valid |= measured::MEASURED_TORQUE;
        }
        if let Some((t, w)) = self.imu.filter(|(t, _)| fresh(*t)) {
            let _ = t;
            s.yaw_rate = w;
            s.valid |= measured::YAW_RATE;
        }
        if let Some((_, x, y, theta, v)) = self.odom.filter(|o| fresh(o.0)) {
            s.x = x;
            s.y = y;
            s.theta = theta;
            s.v = v;
            s.valid |= measured::POSITION | measured::HEADING | measured::GROUND_SPEED;
        }
        s.seq = match self.last {
            Some(l) if l.t_ns == t_ns => l.seq,
            Some(l) => l.seq + 1,
            None => 1,
        };
        self.last = Some(s);
        Ok(s)
    }
}

/// The unicycle reference integrated from reference twists.
#[derive(Debug, Clone)]
pub struct TwistReference {
    timeout_ns: u64,
    /// (v [m/s], w [rad/s], stamp [ns]) of the newest twist.
    twist: Option<(f64, f64, u64)>,
    /// (t [ns], x_r, y_r, θ_r) of the last reference made.
    pose: Option<(u64, f64, f64, f64)>,
    seq: u64,
}

impl TwistReference {
    /// A reference that stops when the newest twist is older than `timeout_ns`.
    pub fn new(timeout_ns: u64) -> Self {
        TwistReference {
            timeout_ns,
            twist: None,
            pose: None,
            seq: 0,
        }
    }

    /// Takes a reference twist: forward speed `v` [m/s] and yaw rate `w` [rad/s] stamped
    /// `t_ns` on the robot's clock (0: unstamped — `ros2 topic pub` leaves the stamp at zero —
    /// stamped once with the next sample's time, as `diff_drive_controller` stamps it with the
    /// time of receipt, so that its timeout runs like any other twist's).
    pub fn on_twist(&mut self, v: f64, w: f64, t_ns: u64) {
        self.twist = Some((v, w, t_ns));
    }

    /// Whether a twist was ever received (before one, no reference is made).
    pub fn started(&self) -> bool {
        self.twist.is_some()
    }

    /// The reference at the sample time `t_ns`, the robot measured at `pose` (x, y, θ; None
    /// when the sample has no pose): the first one starts at that pose; each later one moves
    /// on along the arc of the twist held since the last (exact for a constant twist). None
    /// before the first twist, before the first pose, or for a time not after the last
    /// reference's.
    pub fn at(&mut self, t_ns: u64, pose: Option<(f64, f64, f64)>) -> Option<ReferenceSample> {
        let (v, w, mut stamp) = self.twist?;
        if stamp == 0 {
            // Once: a zero stamp never means "fresh forever".
            stamp = t_ns.max(1);
            self.twist = Some((v, w, stamp));
        }
        let (v, w) = if t_ns.saturating_sub(stamp) > self.timeout_ns {
            (0.0, 0.0)
        } else {
            (v, w)
        };
        let (x, y, th) = match self.pose {
            None => pose?,
            Some((t0, _, _, _)) if t_ns <= t0 => return None,
            Some((t0, x, y, th)) => {
                let dt = (t_ns - t0) as f64 * 1e-9;
                let dth = w * dt;
                if dth.abs() < 1e-9 {
                    (x + v * dt * th.cos(), y + v * dt * th.sin(), th)
                } else {
                    let rho = v / w;
                    (
                        x + rho * ((th + dth).sin() - th.sin()),
                        y - rho * ((th + dth).cos() - th.cos()),
                        th + dth,
                    )
                }
            }
        };
        self.pose = Some((t_ns, x, y, th));
        self.seq += 1;
        Some(ReferenceSample {
            seq: self.seq,
            t_ns,
            x_r: x,
            y_r: y,
            theta_r: th,
            v_r: v,
            w_r: w,
            v_r_dot: 0.0,
            w_r_dot: 0.0,
        })
    }
}

/// Odometry from slip-corrected wheel speeds.
#[derive(Debug, Clone)]
pub struct SlipOdometry {
    /// Wheel radius r [m].
    r: f64,
    /// Half track b [m].
    b: f64,
    /// (t [ns], x, y, θ) integrated so far.
    pose: Option<(u64, f64, f64, f64)>,
}

impl SlipOdometry {
    /// Odometry of a robot with wheel radius `r` [m] and half track `b` [m].
    pub fn new(r: f64, b: f64) -> Self {
        SlipOdometry { r, b, pose: None }
    }

    /// Integrates the step to `t_ns` with encoder speeds ω [rad/s] and slip estimates î [1];
    /// the first step starts at `start` (x, y, θ: the pose localisation reported); returns
    /// (x, y, θ, v̂, ŵ).
    pub fn step(
        &mut self,
        t_ns: u64,
        omega: [f64; 2],
        i_hat: [f64; 2],
        start: (f64, f64, f64),
    ) -> (f64, f64, f64, f64, f64) {
        let eta = [(1.0 - i_hat[0]) * omega[0], (1.0 - i_hat[1]) * omega[1]];
        let v = self.r * (eta[0] + eta[1]) / 2.0;
        let w = self.r * (eta[1] - eta[0]) / (2.0 * self.b);
        let (x, y, th) = match self.pose {
            None => start,
            Some((t0, x, y, th)) if t_ns > t0 => {
                let dt = (t_ns - t0) as f64 * 1e-9;
                let mid = th + w * dt / 2.0;
                (x + v * dt * mid.cos(), y + v * dt * mid.sin(), th + w * dt)
            }
            Some((_, x, y, th)) => (x, y, th),
        };
        self.pose = Some((t_ns, x, y, th));
        (x, y, th, v, w)
    }
}

fn header(t_ns: u64, frame: &str) -> Header {
    Header {
        stamp: Time::from_nanos(t_ns.min(i64::MAX as u64) as i64).unwrap_or_default(),
        frame_id: frame.into(),
    }
}

/// The command array for a `JointGroupEffortController`: `[τ_l, τ_r]` [N·m] (stops are
/// zeros), written into `msg`.
pub fn command(cmd: &TorqueCommand, msg: &mut Float64MultiArray) {
    set_data(msg, &[cmd.tau_l, cmd.tau_r]);
}

/// The command array for a `JointGroupVelocityController`: `[ω_d,l, ω_d,r]` [rad/s], the
/// slip-compensated, capped wheel speeds (stops are zeros), written into `msg`.
pub fn wheel_speeds(cmd: &WheelSpeedCommand, msg: &mut Float64MultiArray) {
    set_data(msg, &[cmd.omega_d_l, cmd.omega_d_r]);
}

/// The slip estimate as an array: `[î_l, î_r, v̂_lat]` (slip ratios [1], lateral speed [m/s]),
/// written into `msg`.
pub fn slip(s: &SlipEstimate, msg: &mut Float64MultiArray) {
    set_data(msg, &[s.i_hat_l, s.i_hat_r, s.v_lat_hat]);
}

fn set_data(msg: &mut Float64MultiArray, values: &[f64]) {
    msg.data.clear();
    msg.data.extend_from_slice(values);
}

/// Replaces `text` by `args`, in its own storage (with room for 64 bytes, so that a longer
/// number or reason later does not grow it).
fn set_text(text: &mut String, args: std::fmt::Arguments<'_>) {
    use std::fmt::Write;
    text.clear();
    text.reserve(64);
    let _ = text.write_fmt(args);
}

/// The controller's status of `robot` as a one-status `DiagnosticArray`, written into `msg`:
/// OK while tracking, WARN while waiting for its first sample or reference, ERROR in a safe
/// stop; the message says the mode and its reason, the values give the tracking errors
/// [m, rad], the watchdog trips and every message counter.
pub fn diagnostics(robot: &str, st: &ControllerStatus, msg: &mut DiagnosticArray) {
    let level = match st.mode {
        ControllerMode::Tracking => DiagnosticStatus::OK,
        ControllerMode::Waiting => DiagnosticStatus::WARN,
        ControllerMode::SafeStop => DiagnosticStatus::ERROR,
    };
    let c = &st.counters;
    let malformed =
        c.truncated + c.oversize + c.bad_magic + c.bad_version + c.malformed + c.reserved_bits;
    let values: [(&str, &dyn std::fmt::Display); 12] = [
        ("x_e_m", &st.x_e),
        ("y_e_m", &st.y_e),
        ("theta_e_rad", &st.theta_e),
        ("watchdog_trips", &st.watchdog_trips),
        ("sensor_accepted", &c.sensor_accepted),
        ("sensor_duplicate", &c.sensor_duplicate),
        ("reference_accepted", &c.reference_accepted),
        ("stale_sequence", &c.stale_sequence),
        ("rejected_malformed", &malformed),
        ("rejected_wrong_kind", &c.wrong_kind),
        ("rejected_non_finite", &c.non_finite),
        ("rejected_out_of_range", &c.out_of_range),
    ];
    msg.header.stamp = header(st.t_ns, "").stamp;
    msg.header.frame_id.clear();
    msg.status.resize_with(1, DiagnosticStatus::default);
    let d = &mut msg.status[0];
    d.level = level;
    set_text(&mut d.name, format_args!("wmr_controller: {robot}"));
    set_text(
        &mut d.message,
        format_args!("{:?}: {:?}", st.mode, st.reason),
    );
    set_text(&mut d.hardware_id, format_args!("{robot}"));
    d.values.resize_with(values.len(), Default::default);
    for (kv, (key, value)) in d.values.iter_mut().zip(values) {
        set_text(&mut kv.key, format_args!("{key}"));
        set_text(&mut kv.value, format_args!("{value}"));
    }
}

/// The corrected odometry message, written into `msg`: pose (x, y, θ) in `odom_frame`, twist
/// (v̂, ŵ) in `base_frame`, stamped `t_ns`.
pub fn odometry(
    t_ns: u64,
    (x, y, th, v, w): (f64, f64, f64, f64, f64),
    odom_frame: &str,
    base_frame: &str,
    msg: &mut Odometry,
) {
    msg.header.stamp = header(t_ns, "").stamp;
    if msg.header.frame_id != odom_frame {
        set_text(&mut msg.header.frame_id, format_args!("{odom_frame}"));
    }
    if msg.child_frame_id != base_frame {
        set_text(&mut msg.child_frame_id, format_args!("{base_frame}"));
    }
    msg.pose = PoseWithCovariance {
        pose: Pose {
            position: Point { x, y, z: 0.0 },
            orientation: Quaternion::from_yaw(th),
        },
        ..Default::default()
    };
    msg.twist = TwistWithCovariance {
        twist: Twist {
            linear: Vector3 {
                x: v,
                y: 0.0,
                z: 0.0,
            },
            angular: Vector3 {
                x: 0.0,
                y: 0.0,
                z: w,
            },
        },
        ..Default::default()
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    fn js(t_ns: i64, names: &[&str], vel: &[f64], eff: &[f64]) -> JointState {
        JointState {
            header: header(t_ns as u64, "base_link"),
            name: names.iter().map(|s| s.to_string()).collect(),
            position: vec![],
            velocity: vel.to_vec(),
            effort: eff.to_vec(),
        }
    }

    #[test]
    fn a_joint_state_joins_the_fresh_imu_and_odometry_by_joint_name() {
        let mut a = SampleAssembler::new("l", "r", 5_000_000);
        let imu = Imu {
            header: header(1_000_000, "imu_link"),
            angular_velocity: Vector3 {
                x: 0.0,
                y: 0.0,
                z: 0.5,
            },
            ..Default::default()
        };
        a.on_imu(&imu).unwrap();
        let mut o = Odometry {
            header: header(1_000_000, "odom"),
            ..Default::default()
        };
        o.pose.pose.position = Point {
            x: 1.0,
            y: 2.0,
            z: 0.0,
        };
        o.pose.pose.orientation = Quaternion::from_yaw(0.3);
        o.twist.twist.linear.x = 0.7;
        a.on_odometry(&o).unwrap();
        // Names in the other order than left, right: matched by name.
        let s = a
            .on_joint_state(&js(2_000_000, &["r", "l"], &[20.0, 10.0], &[0.2, 0.1]))
            .unwrap();
        assert_eq!(
            (s.seq, s.t_ns, s.omega_l, s.omega_r),
            (1, 2_000_000, 10.0, 20.0)
        );
        assert_eq!((s.tau_meas_l, s.tau_meas_r, s.yaw_rate), (0.1, 0.2, 0.5));
        assert!((s.theta - 0.3).abs() < 1e-12 && s.x == 1.0 && s.y == 2.0 && s.v == 0.7);
        assert_eq!(s.valid, measured::ALL);
        // Stale IMU and odometry (10 ms later) and no efforts: only the encoders are valid.
        let s = a
            .on_joint_state(&js(12_000_000, &["l", "r"], &[1.0, 2.0], &[]))
            .unwrap();
        assert_eq!((s.seq, s.valid), (2, measured::ENCODERS));
        // The same stamp again is the same sample.
        let s2 = a
            .on_joint_state(&js(12_000_000, &["l", "r"], &[1.0, 2.0], &[]))
            .unwrap();
        assert_eq!(s2.seq, 2);
        assert!(matches!(
            a.on_joint_state(&js(13_000_000, &["l"], &[1.0], &[])),
            Err(AssembleError::MissingJoint(_))
        ));
        assert!(matches!(
            a.on_joint_state(&js(13_000_000, &["l", "r"], &[1.0], &[])),
            Err(AssembleError::NoVelocity { .. })
        ));
    }

    #[test]
    fn the_heading_stays_continuous_across_the_quaternion_wrap() {
        let mut u = Unwrap::default();
        let mut out = vec![];
        for k in 0..100 {
            let th: f64 = 0.1 * k as f64;
            out.push(u.next((th.sin()).atan2(th.cos())));
        }
        for (k, th) in out.iter().enumerate() {
            assert!((th - 0.1 * k as f64).abs() < 1e-9, "{k}: {th}");
        }
    }

    #[test]
    fn a_constant_twist_integrates_to_the_exact_circle_and_stops_after_the_timeout() {
        let mut r = TwistReference::new(500_000_000);
        assert_eq!(r.at(0, Some((1.0, 0.0, PI / 2.0))), None, "no twist yet");
        r.on_twist(1.0, 1.0, 0);
        assert_eq!(r.at(0, None), None, "no pose yet");
        let mut last = None;
        for k in 0..=2000u64 {
            let t = k * 1_000_000;
            r.on_twist(1.0, 1.0, t);
            last = r.at(t, Some((1.0, 0.0, PI / 2.0)));
        }
        // After 2 s on the unit circle about the origin from (1, 0): angle 2 rad.
        let p = last.unwrap();
        assert!((p.x_r - 2.0f64.cos()).abs() < 1e-9 && (p.y_r - 2.0f64.sin()).abs() < 1e-9);
        assert_eq!((p.seq, p.v_r, p.w_r), (2001, 1.0, 1.0));
        // No new twist for more than 0.5 s: the reference stops where it is.
        let q = r.at(2_600_000_000, None).unwrap();
        assert_eq!((q.v_r, q.w_r), (0.0, 0.0));
        assert_eq!(r.at(2_600_000_000, None), None, "time must move on");
    }

    #[test]
    fn an_unstamped_twist_then_silence_stops_after_the_timeout() {
        // One 0.5 m/s twist with stamp 0 (`ros2 topic pub` without a stamp), then nothing: the
        // zero stamp is replaced once, by the first sample's time, and times out from there.
        let timeout = 500_000_000;
        let mut r = TwistReference::new(timeout);
        r.on_twist(0.5, 0.0, 0);
        let period = 1_000_000;
        let t0 = 7_000_000_000; // the robot's clock is not at zero when the twist arrives
        let mut stopped_at = None;
        for k in 0..3000u64 {
            let t = t0 + k * period;
            let p = r.at(t, Some((0.0, 0.0, 0.0))).unwrap();
            if p.v_r == 0.0 && stopped_at.is_none() {
                stopped_at = Some(t - t0);
            }
        }
        // Stopped within the timeout plus two periods, and for good.
        let stopped_at = stopped_at.expect("the reference stops");
        assert!(
            stopped_at <= timeout + 2 * period,
            "stopped after {stopped_at} ns"
        );
        assert_eq!(r.at(t0 + 4_000_000_000, None).unwrap().v_r, 0.0);
    }

    #[test]
    fn slip_corrected_odometry_uses_the_ground_wheel_speeds() {
        let mut o = SlipOdometry::new(0.05, 0.15);
        o.step(0, [20.0, 20.0], [0.5, 0.5], (0.0, 0.0, 0.0));
        let (x, _, _, v, w) = o.step(1_000_000_000, [20.0, 20.0], [0.5, 0.5], (9.0, 9.0, 9.0));
        // η̂ = 10 rad/s on both wheels: 0.5 m/s straight ahead, half the encoder's 1 m/s.
        assert!((v - 0.5).abs() < 1e-12 && w == 0.0 && (x - 0.5).abs() < 1e-12);
    }
}
