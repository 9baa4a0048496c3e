//! The ROS 2 profile of the service (`[ros2]`): a ROS 2 robot — `rmw_zenoh`, or DDS
//! through `zenoh-bridge-ros2dds` — served without a bridge of ours. In: `JointState` (wheel
//! speeds, efforts), `Imu` (yaw rate), `Odometry` (pose from localisation) and `cmd_vel`
//! (`TwistStamped`, integrated into the reference); out: the command array for a ros2_control
//! `JointGroupEffortController`, the slip estimate, and odometry corrected for slip.
//! `docs/ros2.md` says how to deploy it.
//!
//! - [`settings`]: the `[ros2]` table;
//! - [`assemble`]: ROS 2 messages ↔ the controller's signals (pure);
//! - [`node`]: the topics' Zenoh keys and the node's graph;
//! - [`base`]: the profile as a kind of base (`crate::base`).

pub mod assemble;
pub mod base;
pub mod node;
pub mod settings;

pub use base::Ros2Base;
pub use settings::{KeyFormat, Ros2Settings};
