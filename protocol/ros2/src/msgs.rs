//! The ROS 2 messages a differential-drive base speaks, with their CDR encode and decode.
//!
//! Field names, order and types are those of the `.msg` definitions of ROS 2 Jazzy
//! (`common_interfaces`, `rcl_interfaces/builtin_interfaces`); the golden test checks each
//! against rosbags' `ros2_jazzy` type store byte for byte, and [`crate::type_hash`] hashes the
//! same definitions. Serde names are the ROS field names, so a message reads and writes as
//! the JSON that `ros2 topic echo --json`-style tools and rosbags' plain dicts use.
//!
//! Units and conventions (REP-103, REP-105), as the ROS definitions state them:
//! SI units (m, s, rad, m/s, rad/s, m/s², N·m or N for joint effort); right-handed frames,
//! x forward, y left, z up in body frames (`base_link`), x east, y north, z up in world
//! frames (`odom`, `map`); rotations as unit quaternions; angular rates counter-clockwise
//! positive about the axis. Covariances are row-major over (x, y, z, rot x, rot y, rot z)
//! for 6×6 and over (x, y, z) for 3×3; `-1` in element 0 means "not provided" (sensor_msgs
//! convention), all zeros means "unknown".

use serde::{Deserialize, Serialize};

use crate::cdr::{CdrError, CdrReader, CdrWriter};

/// A ROS 2 message type with its CDR encoding.
pub trait RosMessage: Sized {
    /// ROS type name, `package/msg/Name`.
    const TYPE_NAME: &'static str;

    /// Appends the fields to a payload being written.
    fn write_cdr(&self, w: &mut CdrWriter);

    /// Reads the fields from a payload being read.
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError>;

    /// The whole payload: encapsulation header and the message.
    fn to_cdr(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        self.write_cdr(&mut w);
        w.finish()
    }

    /// Decodes a whole payload (header, message, at most 3 bytes of end padding).
    fn from_cdr(payload: &[u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(payload)?;
        let m = Self::read_cdr(&mut r)?;
        r.finish()?;
        Ok(m)
    }

    /// Reads the fields into `self`, reusing its strings' and sequences' storage where the
    /// type says how (the default reads a new value).
    fn read_cdr_into(&mut self, r: &mut CdrReader<'_>) -> Result<(), CdrError> {
        *self = Self::read_cdr(r)?;
        Ok(())
    }

    /// Decodes a whole payload into `self` (see [`RosMessage::read_cdr_into`]); on an error
    /// `self` holds a partly read message.
    fn decode_into(&mut self, payload: &[u8]) -> Result<(), CdrError> {
        let mut r = CdrReader::new(payload)?;
        self.read_cdr_into(&mut r)?;
        r.finish()
    }

    /// The whole payload, written into `out`'s storage (no allocation once it is large
    /// enough).
    fn to_cdr_into(&self, out: &mut Vec<u8>) {
        let mut w = CdrWriter::reusing(std::mem::take(out));
        self.write_cdr(&mut w);
        *out = w.finish();
    }
}

/// `builtin_interfaces/msg/Time`: a ROS time, seconds and nanoseconds since the clock's
/// epoch (the Unix epoch for system time). The time −1.7 s is `{sec: -2, nanosec: 3e8}`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Seconds [s], any `i32`.
    pub sec: i32,
    /// Nanoseconds to add [ns], in `[0, 1e9)` (not checked on decode).
    pub nanosec: u32,
}

impl Time {
    /// Splits nanoseconds since the epoch; `None` if the seconds overflow `i32`.
    pub fn from_nanos(ns: i64) -> Option<Self> {
        let sec = i32::try_from(ns.div_euclid(1_000_000_000)).ok()?;
        let nanosec = ns.rem_euclid(1_000_000_000) as u32;
        Some(Self { sec, nanosec })
    }

    /// Nanoseconds since the epoch.
    pub fn as_nanos(&self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }
}

impl RosMessage for Time {
    const TYPE_NAME: &'static str = "builtin_interfaces/msg/Time";
    fn write_cdr(&self, w: &mut CdrWriter) {
        w.write_i32(self.sec);
        w.write_u32(self.nanosec);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            sec: r.read_i32()?,
            nanosec: r.read_u32()?,
        })
    }
}

/// `std_msgs/msg/Header`: when and in which frame a stamped message's data were taken.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Header {
    /// Acquisition time of the data.
    pub stamp: Time,
    /// Coordinate frame of the data (REP-105 names: `base_link`, `odom`, `imu_link`, …).
    pub frame_id: String,
}

impl RosMessage for Header {
    const TYPE_NAME: &'static str = "std_msgs/msg/Header";
    fn write_cdr(&self, w: &mut CdrWriter) {
        self.stamp.write_cdr(w);
        w.write_string(&self.frame_id);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            stamp: Time::read_cdr(r)?,
            frame_id: r.read_string()?,
        })
    }
    fn read_cdr_into(&mut self, r: &mut CdrReader<'_>) -> Result<(), CdrError> {
        self.stamp = Time::read_cdr(r)?;
        r.read_string_into(&mut self.frame_id)
    }
}

macro_rules! xyz_message {
    ($(#[$doc:meta])* $name:ident, $type_name:literal, $unit:literal) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
        pub struct $name {
            #[doc = concat!("x component ", $unit)]
            pub x: f64,
            #[doc = concat!("y component ", $unit)]
            pub y: f64,
            #[doc = concat!("z component ", $unit)]
            pub z: f64,
        }

        impl RosMessage for $name {
            const TYPE_NAME: &'static str = $type_name;
            fn write_cdr(&self, w: &mut CdrWriter) {
                w.write_f64(self.x);
                w.write_f64(self.y);
                w.write_f64(self.z);
            }
            fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
                Ok(Self {
                    x: r.read_f64()?,
                    y: r.read_f64()?,
                    z: r.read_f64()?,
                })
            }
        }
    };
}

xyz_message!(
    /// `geometry_msgs/msg/Vector3`: a free vector (velocity, angular rate, acceleration);
    /// its unit is the field's.
    Vector3,
    "geometry_msgs/msg/Vector3",
    "(unit of the field)"
);
xyz_message!(
    /// `geometry_msgs/msg/Point`: a position in its frame [m].
    Point,
    "geometry_msgs/msg/Point",
    "[m]"
);

/// `geometry_msgs/msg/Quaternion`: an orientation as a unit quaternion (x, y, z, w).
/// A heading θ about z is `(0, 0, sin θ/2, cos θ/2)`. The ROS default is the identity
/// `(0, 0, 0, 1)`, which [`Default`] gives too.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x (i) component.
    pub x: f64,
    /// y (j) component.
    pub y: f64,
    /// z (k) component.
    pub z: f64,
    /// w (real) component.
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Self {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

impl Quaternion {
    /// The rotation by `yaw` [rad] about z (counter-clockwise positive, REP-103).
    pub fn from_yaw(yaw: f64) -> Self {
        let (s, c) = (0.5 * yaw).sin_cos();
        Self {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }
    }

    /// Yaw [rad] in (−π, π] of this orientation (rotation about z, roll and pitch ignored).
    pub fn yaw(&self) -> f64 {
        let siny = 2.0 * (self.w * self.z + self.x * self.y);
        let cosy = 1.0 - 2.0 * (self.y * self.y + self.z * self.z);
        siny.atan2(cosy)
    }
}

impl RosMessage for Quaternion {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/Quaternion";
    fn write_cdr(&self, w: &mut CdrWriter) {
        w.write_f64(self.x);
        w.write_f64(self.y);
        w.write_f64(self.z);
        w.write_f64(self.w);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            x: r.read_f64()?,
            y: r.read_f64()?,
            z: r.read_f64()?,
            w: r.read_f64()?,
        })
    }
}

/// `geometry_msgs/msg/Pose`: position [m] and orientation in the parent frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position [m].
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

impl RosMessage for Pose {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/Pose";
    fn write_cdr(&self, w: &mut CdrWriter) {
        self.position.write_cdr(w);
        self.orientation.write_cdr(w);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            position: Point::read_cdr(r)?,
            orientation: Quaternion::read_cdr(r)?,
        })
    }
}

/// Serde for `[f64; 36]` (serde derives arrays up to 32 only): a JSON list of 36 numbers.
mod cov36 {
    use serde::{de::Error, Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &[f64; 36], s: S) -> Result<S::Ok, S::Error> {
        v.as_slice().serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 36], D::Error> {
        let v = Vec::<f64>::deserialize(d)?;
        let n = v.len();
        v.try_into()
            .map_err(|_| D::Error::invalid_length(n, &"36 covariance elements"))
    }
}

/// `geometry_msgs/msg/PoseWithCovariance`: a pose with its 6×6 covariance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    /// The pose.
    pub pose: Pose,
    /// Row-major 6×6 covariance over (x [m], y [m], z [m], rot x, rot y, rot z [rad]).
    #[serde(with = "cov36")]
    pub covariance: [f64; 36],
}

impl Default for PoseWithCovariance {
    fn default() -> Self {
        Self {
            pose: Pose::default(),
            covariance: [0.0; 36],
        }
    }
}

impl RosMessage for PoseWithCovariance {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/PoseWithCovariance";
    fn write_cdr(&self, w: &mut CdrWriter) {
        self.pose.write_cdr(w);
        w.write_f64_array(&self.covariance);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            pose: Pose::read_cdr(r)?,
            covariance: r.read_f64_array()?,
        })
    }
}

/// `geometry_msgs/msg/Twist`: linear [m/s] and angular [rad/s] velocity. For a
/// differential-drive base in `base_link`: `linear.x` is the forward speed v, `angular.z`
/// the yaw rate ω (counter-clockwise positive), the other components 0.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    /// Linear velocity [m/s].
    pub linear: Vector3,
    /// Angular velocity [rad/s].
    pub angular: Vector3,
}

impl RosMessage for Twist {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/Twist";
    fn write_cdr(&self, w: &mut CdrWriter) {
        self.linear.write_cdr(w);
        self.angular.write_cdr(w);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            linear: Vector3::read_cdr(r)?,
            angular: Vector3::read_cdr(r)?,
        })
    }
}

/// `geometry_msgs/msg/TwistWithCovariance`: a twist with its 6×6 covariance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    /// The twist.
    pub twist: Twist,
    /// Row-major 6×6 covariance over (v x, v y, v z [m/s], ω x, ω y, ω z [rad/s]).
    #[serde(with = "cov36")]
    pub covariance: [f64; 36],
}

impl Default for TwistWithCovariance {
    fn default() -> Self {
        Self {
            twist: Twist::default(),
            covariance: [0.0; 36],
        }
    }
}

impl RosMessage for TwistWithCovariance {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/TwistWithCovariance";
    fn write_cdr(&self, w: &mut CdrWriter) {
        self.twist.write_cdr(w);
        w.write_f64_array(&self.covariance);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            twist: Twist::read_cdr(r)?,
            covariance: r.read_f64_array()?,
        })
    }
}

/// `geometry_msgs/msg/TwistStamped`: a velocity command or measurement with time and
/// frame (`cmd_vel` in Jazzy's ros2_control diff-drive controller, frame `base_link`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistStamped {
    /// Time and frame.
    pub header: Header,
    /// The twist, in `header.frame_id`.
    pub twist: Twist,
}

impl RosMessage for TwistStamped {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/TwistStamped";
    fn write_cdr(&self, w: &mut CdrWriter) {
        self.header.write_cdr(w);
        self.twist.write_cdr(w);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            header: Header::read_cdr(r)?,
            twist: Twist::read_cdr(r)?,
        })
    }
    fn read_cdr_into(&mut self, r: &mut CdrReader<'_>) -> Result<(), CdrError> {
        self.header.read_cdr_into(r)?;
        self.twist = Twist::read_cdr(r)?;
        Ok(())
    }
}

/// `sensor_msgs/msg/Imu`: orientation, angular velocity [rad/s] and linear acceleration
/// [m/s²] (gravity included: an IMU at rest reads +9.81 on its up axis), in the IMU frame.
/// A covariance with element 0 = −1 means that quantity is not provided.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Imu {
    /// Time and IMU frame.
    pub header: Header,
    /// Orientation of the IMU frame in a world frame.
    pub orientation: Quaternion,
    /// Row-major 3×3 covariance about x, y, z [rad²].
    pub orientation_covariance: [f64; 9],
    /// Angular velocity [rad/s]; `z` is the yaw rate, counter-clockwise positive.
    pub angular_velocity: Vector3,
    /// Row-major 3×3 covariance [(rad/s)²].
    pub angular_velocity_covariance: [f64; 9],
    /// Linear acceleration [m/s²].
    pub linear_acceleration: Vector3,
    /// Row-major 3×3 covariance [(m/s²)²].
    pub linear_acceleration_covariance: [f64; 9],
}

impl Default for Imu {
    fn default() -> Self {
        Self {
            header: Header::default(),
            orientation: Quaternion::default(),
            orientation_covariance: [0.0; 9],
            angular_velocity: Vector3::default(),
            angular_velocity_covariance: [0.0; 9],
            linear_acceleration: Vector3::default(),
            linear_acceleration_covariance: [0.0; 9],
        }
    }
}

impl RosMessage for Imu {
    const TYPE_NAME: &'static str = "sensor_msgs/msg/Imu";
    fn write_cdr(&self, w: &mut CdrWriter) {
        self.header.write_cdr(w);
        self.orientation.write_cdr(w);
        w.write_f64_array(&self.orientation_covariance);
        self.angular_velocity.write_cdr(w);
        w.write_f64_array(&self.angular_velocity_covariance);
        self.linear_acceleration.write_cdr(w);
        w.write_f64_array(&self.linear_acceleration_covariance);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            header: Header::read_cdr(r)?,
            orientation: Quaternion::read_cdr(r)?,
            orientation_covariance: r.read_f64_array()?,
            angular_velocity: Vector3::read_cdr(r)?,
            angular_velocity_covariance: r.read_f64_array()?,
            linear_acceleration: Vector3::read_cdr(r)?,
            linear_acceleration_covariance: r.read_f64_array()?,
        })
    }
    fn read_cdr_into(&mut self, r: &mut CdrReader<'_>) -> Result<(), CdrError> {
        self.header.read_cdr_into(r)?;
        self.orientation = Quaternion::read_cdr(r)?;
        self.orientation_covariance = r.read_f64_array()?;
        self.angular_velocity = Vector3::read_cdr(r)?;
        self.angular_velocity_covariance = r.read_f64_array()?;
        self.linear_acceleration = Vector3::read_cdr(r)?;
        self.linear_acceleration_covariance = r.read_f64_array()?;
        Ok(())
    }
}

/// `sensor_msgs/msg/JointState`: per-joint position, velocity and effort. For a wheel
/// joint: position [rad] (encoder angle), velocity [rad/s] (the wheel speed ω), effort
/// [N·m] (the motor torque). Arrays are either empty (not provided) or as long as `name`;
/// the decoder does not enforce that (a validating layer does).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    /// Time of the measurement.
    pub header: Header,
    /// Joint names (e.g. `left_wheel_joint`, `right_wheel_joint`).
    pub name: Vec<String>,
    /// Joint positions [rad] (revolute) or [m] (prismatic).
    pub position: Vec<f64>,
    /// Joint velocities [rad/s] or [m/s].
    pub velocity: Vec<f64>,
    /// Joint efforts [N·m] or [N].
    pub effort: Vec<f64>,
}

impl RosMessage for JointState {
    const TYPE_NAME: &'static str = "sensor_msgs/msg/JointState";
    fn write_cdr(&self, w: &mut CdrWriter) {
        self.header.write_cdr(w);
        w.write_string_seq(&self.name);
        w.write_f64_seq(&self.position);
        w.write_f64_seq(&self.velocity);
        w.write_f64_seq(&self.effort);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            header: Header::read_cdr(r)?,
            name: r.read_string_seq()?,
            position: r.read_f64_seq()?,
            velocity: r.read_f64_seq()?,
            effort: r.read_f64_seq()?,
        })
    }
    fn read_cdr_into(&mut self, r: &mut CdrReader<'_>) -> Result<(), CdrError> {
        self.header.read_cdr_into(r)?;
        r.read_string_seq_into(&mut self.name)?;
        r.read_f64_seq_into(&mut self.position)?;
        r.read_f64_seq_into(&mut self.velocity)?;
        r.read_f64_seq_into(&mut self.effort)
    }
}

/// `nav_msgs/msg/Odometry`: the pose of `child_frame_id` (usually `base_link`) in
/// `header.frame_id` (usually `odom`), and its twist **in `child_frame_id`** (REP-105).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    /// Time and the pose's frame.
    pub header: Header,
    /// Frame of the twist (the robot body).
    pub child_frame_id: String,
    /// Pose in `header.frame_id`.
    pub pose: PoseWithCovariance,
    /// Twist in `child_frame_id`.
    pub twist: TwistWithCovariance,
}

impl RosMessage for Odometry {
    const TYPE_NAME: &'static str = "nav_msgs/msg/Odometry";
    fn write_cdr(&self, w: &mut CdrWriter) {
        self.header.write_cdr(w);
        w.write_string(&self.child_frame_id);
        self.pose.write_cdr(w);
        self.twist.write_cdr(w);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            header: Header::read_cdr(r)?,
            child_frame_id: r.read_string()?,
            pose: PoseWithCovariance::read_cdr(r)?,
            twist: TwistWithCovariance::read_cdr(r)?,
        })
    }
    fn read_cdr_into(&mut self, r: &mut CdrReader<'_>) -> Result<(), CdrError> {
        self.header.read_cdr_into(r)?;
        r.read_string_into(&mut self.child_frame_id)?;
        self.pose = PoseWithCovariance::read_cdr(r)?;
        self.twist = TwistWithCovariance::read_cdr(r)?;
        Ok(())
    }
}

/// `std_msgs/msg/MultiArrayDimension`: one dimension of a multi-array layout.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct MultiArrayDimension {
    /// Label of the dimension.
    pub label: String,
    /// Number of elements along it.
    pub size: u32,
    /// Stride of the dimension (elements spanned by one step of it).
    pub stride: u32,
}

impl RosMessage for MultiArrayDimension {
    const TYPE_NAME: &'static str = "std_msgs/msg/MultiArrayDimension";
    fn write_cdr(&self, w: &mut CdrWriter) {
        w.write_string(&self.label);
        w.write_u32(self.size);
        w.write_u32(self.stride);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            label: r.read_string()?,
            size: r.read_u32()?,
            stride: r.read_u32()?,
        })
    }
}

/// `std_msgs/msg/MultiArrayLayout`: how a flat `data` array maps to dimensions.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct MultiArrayLayout {
    /// Dimensions, outermost first.
    pub dim: Vec<MultiArrayDimension>,
    /// Padding elements at the front of `data`.
    pub data_offset: u32,
}

impl RosMessage for MultiArrayLayout {
    const TYPE_NAME: &'static str = "std_msgs/msg/MultiArrayLayout";
    fn write_cdr(&self, w: &mut CdrWriter) {
        w.write_len(self.dim.len());
        for d in &self.dim {
            d.write_cdr(w);
        }
        w.write_u32(self.data_offset);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        // A dimension takes at least 13 bytes (string count + NUL, size, stride).
        let n = r.read_len(13)?;
        let mut dim = Vec::with_capacity(n);
        for _ in 0..n {
            dim.push(MultiArrayDimension::read_cdr(r)?);
        }
        Ok(Self {
            dim,
            data_offset: r.read_u32()?,
        })
    }
}

/// `std_msgs/msg/Float64MultiArray`: a flat array of doubles with its layout; what
/// ros2_control's forward command controllers take (e.g. wheel efforts [N·m] or
/// velocities [rad/s], one per joint, layout usually empty).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64MultiArray {
    /// Layout of `data`.
    pub layout: MultiArrayLayout,
    /// The values.
    pub data: Vec<f64>,
}

impl RosMessage for Float64MultiArray {
    const TYPE_NAME: &'static str = "std_msgs/msg/Float64MultiArray";
    fn write_cdr(&self, w: &mut CdrWriter) {
        self.layout.write_cdr(w);
        w.write_f64_seq(&self.data);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            layout: MultiArrayLayout::read_cdr(r)?,
            data: r.read_f64_seq()?,
        })
    }
}

/// `diagnostic_msgs/msg/KeyValue`: one labelled value of a diagnostic status (counters,
/// measurements, settings), both as text.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct KeyValue {
    /// What the value is (e.g. `cycles`, `faults`).
    pub key: String,
    /// The value as text (e.g. `123456`).
    pub value: String,
}

impl KeyValue {
    /// A key and its value.
    pub fn new(key: impl Into<String>, value: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            value: value.into(),
        }
    }
}

impl RosMessage for KeyValue {
    const TYPE_NAME: &'static str = "diagnostic_msgs/msg/KeyValue";
    fn write_cdr(&self, w: &mut CdrWriter) {
        w.write_string(&self.key);
        w.write_string(&self.value);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            key: r.read_string()?,
            value: r.read_string()?,
        })
    }
}

/// `diagnostic_msgs/msg/DiagnosticStatus`: the state of one component: a level
/// ([`OK`](Self::OK), [`WARN`](Self::WARN), [`ERROR`](Self::ERROR), [`STALE`](Self::STALE)),
/// who reports (`name`, `hardware_id`), why (`message`) and labelled values.
///
/// ```
/// use wmr_ros2::msgs::{DiagnosticArray, DiagnosticStatus, RosMessage, Time};
/// let status = DiagnosticStatus::new(
///     DiagnosticStatus::WARN,
///     "wmr_controller: bot1",
///     "degraded: imu stale",
/// )
/// .with_hardware_id("bot1")
/// .with_value("cycles", 123_456)
/// .with_value("faults", 2);
/// let msg = DiagnosticArray::single(Time { sec: 1, nanosec: 0 }, status);
/// assert_eq!(msg.status[0].values[0].value, "123456");
/// assert_eq!(DiagnosticArray::from_cdr(&msg.to_cdr()).unwrap(), msg);
/// ```
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    /// Level of operation, one of the constants. A ROS `byte` is an octet (`uint8_t` in
    /// C++); any value decodes (rosbags reads it as a signed `int8`, so values over 127
    /// differ there).
    pub level: u8,
    /// What is reported on (e.g. `wmr_controller: bot1`).
    pub name: String,
    /// Description of the status (e.g. mode and reason).
    pub message: String,
    /// Unique id of the hardware, empty if none.
    pub hardware_id: String,
    /// Values that go with the status.
    pub values: Vec<KeyValue>,
}

impl DiagnosticStatus {
    /// Level: working as it should.
    pub const OK: u8 = 0;
    /// Level: working, with a problem worth a look.
    pub const WARN: u8 = 1;
    /// Level: not working.
    pub const ERROR: u8 = 2;
    /// Level: no recent information.
    pub const STALE: u8 = 3;

    /// A status with no hardware id and no values.
    pub fn new(level: u8, name: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            level,
            name: name.into(),
            message: message.into(),
            hardware_id: String::new(),
            values: Vec::new(),
        }
    }

    /// The same with `hardware_id` set.
    pub fn with_hardware_id(mut self, hardware_id: impl Into<String>) -> Self {
        self.hardware_id = hardware_id.into();
        self
    }

    /// The same with one more value, written with [`std::fmt::Display`] (counters, floats,
    /// text).
    pub fn with_value(mut self, key: impl Into<String>, value: impl std::fmt::Display) -> Self {
        self.values.push(KeyValue::new(key, value.to_string()));
        self
    }

    /// The level's constant name (`"OK"`, `"WARN"`, `"ERROR"`, `"STALE"`), `None` for
    /// another value.
    pub fn level_name(&self) -> Option<&'static str> {
        match self.level {
            Self::OK => Some("OK"),
            Self::WARN => Some("WARN"),
            Self::ERROR => Some("ERROR"),
            Self::STALE => Some("STALE"),
            _ => None,
        }
    }
}

impl RosMessage for DiagnosticStatus {
    const TYPE_NAME: &'static str = "diagnostic_msgs/msg/DiagnosticStatus";
    fn write_cdr(&self, w: &mut CdrWriter) {
        w.write_u8(self.level);
        w.write_string(&self.name);
        w.write_string(&self.message);
        w.write_string(&self.hardware_id);
        w.write_len(self.values.len());
        for v in &self.values {
            v.write_cdr(w);
        }
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let level = r.read_u8()?;
        let name = r.read_string()?;
        let message = r.read_string()?;
        let hardware_id = r.read_string()?;
        // A key/value takes at least 10 bytes (two string counts + NULs).
        let n = r.read_len(10)?;
        let mut values = Vec::with_capacity(n);
        for _ in 0..n {
            values.push(KeyValue::read_cdr(r)?);
        }
        Ok(Self {
            level,
            name,
            message,
            hardware_id,
            values,
        })
    }
}

/// `diagnostic_msgs/msg/DiagnosticArray`: the statuses of some components at one time (what
/// goes on `/diagnostics`; `header.frame_id` is usually empty).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DiagnosticArray {
    /// Time of the report.
    pub header: Header,
    /// One status per component reported on.
    pub status: Vec<DiagnosticStatus>,
}

impl DiagnosticArray {
    /// One status stamped `stamp`, empty frame id.
    pub fn single(stamp: Time, status: DiagnosticStatus) -> Self {
        Self {
            header: Header {
                stamp,
                frame_id: String::new(),
            },
            status: vec![status],
        }
    }
}

impl RosMessage for DiagnosticArray {
    const TYPE_NAME: &'static str = "diagnostic_msgs/msg/DiagnosticArray";
    fn write_cdr(&self, w: &mut CdrWriter) {
        self.header.write_cdr(w);
        w.write_len(self.status.len());
        for s in &self.status {
            s.write_cdr(w);
        }
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let header = Header::read_cdr(r)?;
        // A status takes at least 20 bytes (level, three string counts + NULs, values count).
        let n = r.read_len(20)?;
        let mut status = Vec::with_capacity(n);
        for _ in 0..n {
            status.push(DiagnosticStatus::read_cdr(r)?);
        }
        Ok(Self { header, status })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_nanos_round_trip() {
        for ns in [0, 1, -1, -1_700_000_000, 1_718_000_000_123_456_789] {
            let t = Time::from_nanos(ns).unwrap();
            assert!(t.nanosec < 1_000_000_000);
            assert_eq!(t.as_nanos(), ns);
        }
        assert_eq!(
            Time::from_nanos(-1_700_000_000).unwrap(),
            Time {
                sec: -2,
                nanosec: 300_000_000
            }
        );
        assert!(Time::from_nanos(i64::MAX).is_none());
    }

    #[test]
    fn yaw_quaternion_round_trip() {
        for yaw in [0.0, 0.5, -2.0, 3.0] {
            let q = Quaternion::from_yaw(yaw);
            assert!((q.yaw() - yaw).abs() < 1e-12);
        }
    }

    #[test]
    fn twist_stamped_layout() {
        let m = TwistStamped {
            header: Header {
                stamp: Time { sec: 1, nanosec: 2 },
                frame_id: "ab".into(),
            },
            twist: Twist {
                linear: Vector3 {
                    x: 1.0,
                    y: 0.0,
                    z: 0.0,
                },
                angular: Vector3::default(),
            },
        };
        let b = m.to_cdr();
        // 4 header + 8 stamp + 4 len + "ab\0" (3) = 19 → pad to body 16 (byte 20) → 6 × 8.
        assert_eq!(b.len(), 20 + 48);
        assert_eq!(b[19], 0);
        assert_eq!(TwistStamped::from_cdr(&b).unwrap(), m);
    }

    #[test]
    fn diagnostic_status_layout() {
        let m = DiagnosticStatus::new(DiagnosticStatus::ERROR, "ab", "").with_value("k", 7);
        assert_eq!(m.level_name(), Some("ERROR"));
        let b = m.to_cdr();
        // level @4, pad to body 4 (byte 8): "ab" 4+3 @8..15, pad → "" 4+1 @16..21, pad →
        // "" @24..29, pad → count @32..36, "k" @36..42, pad → "7" @44..50.
        assert_eq!(b[4], 2);
        assert_eq!(&b[5..8], &[0; 3]);
        assert_eq!(&b[8..15], b"\x03\0\0\0ab\0");
        assert_eq!(&b[32..36], &1u32.to_le_bytes());
        assert_eq!(b.len(), 50);
        assert_eq!(DiagnosticStatus::from_cdr(&b).unwrap(), m);
        assert_eq!(DiagnosticStatus { level: 9, ..m }.level_name(), None);
    }
}
