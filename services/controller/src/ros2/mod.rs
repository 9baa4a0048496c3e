//! The ROS 2 profile of the service (`[ros2]`, issue 13): a ROS 2 robot — `rmw_zenoh`, or DDS
//! through `zenoh-bridge-ros2dds` — served without a bridge of ours. In: `JointState` (wheel
//! speeds, efforts), `Imu` (yaw rate), `Odometry` (pose from localisation) and `cmd_vel`
//! (`TwistStamped`, integrated into the reference); out: the command array for a ros2_control
//! `JointGroupEffortController`, the slip estimate, and odometry corrected for slip.
//! `docs/ros2.md` says how to deploy it.
//!
//! - [`settings`]: the `[ros2]` table;
//! - [`assemble`]: ROS 2 messages ↔ the controller's signals (pure);
//! - [`node`]: the Zenoh subscribers and publishers, joined to the robot's loop.

pub mod assemble;
pub mod node;
pub mod settings;

pub use settings::{KeyFormat, Ros2Settings};
