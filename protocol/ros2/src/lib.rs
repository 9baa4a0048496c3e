//! ROS 2 message layer of wmr-slip, for bases that speak ROS 2.
//!
//! Pure (no Zenoh, no async): the controller's ROS 2 bridge puts these bytes on Zenoh.
//!
//! - [`cdr`]: XCDR1 little-endian writer and bounds-checked reader (4-byte encapsulation
//!   header, alignment relative to the body, length limits).
//! - [`msgs`]: `sensor_msgs/JointState`, `sensor_msgs/Imu`, `nav_msgs/Odometry`,
//!   `geometry_msgs/TwistStamped`, `std_msgs/Float64MultiArray`,
//!   `diagnostic_msgs/DiagnosticArray` and what they contain, each a [`msgs::RosMessage`]
//!   with `to_cdr` / `from_cdr`.
//! - [`type_hash`]: RIHS01 type hashes computed per REP-2011 from the type descriptions.
//! - [`keys`]: rmw_zenoh and zenoh-bridge-ros2dds key expressions, rmw_zenoh's sample
//!   attachment and liveliness token.
//!
//! Checked against rosbags (an independent Python implementation): `golden/` holds its
//! payloads, values and hashes (`python/` makes them), `tests/golden.rs` compares.
//!
//! ```
//! use wmr_ros2::msgs::{RosMessage, TwistStamped};
//! let cmd = TwistStamped::default();
//! let payload = cmd.to_cdr();
//! assert_eq!(TwistStamped::from_cdr(&payload).unwrap(), cmd);
//! let key = wmr_ros2::keys::rmw_zenoh_key::<TwistStamped>(0, "/cmd_vel").unwrap();
//! assert!(key.starts_with("0/cmd_vel/geometry_msgs::msg::dds_::TwistStamped_/RIHS01_"));
//! ```

pub mod cdr;
pub mod keys;
pub mod msgs;
pub mod type_hash;

pub use cdr::CdrError;
pub use msgs::RosMessage;
