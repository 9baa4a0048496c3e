//! `[ros2]`: the ROS 2 profile of the service — which robot is served over ROS 2 topics, in
//! which key format, on which topics, joints and frames (REP-103 / REP-105: SI units, `odom`
//! and `base_link` frames).
//!
//! Topic names follow ROS 2's rules: a relative name (`joint_states`) is resolved in the
//! robot's `namespace` (`/bot1/joint_states`), an absolute one (`/joint_states`) is taken as
//! it is.

use serde::{Deserialize, Serialize};
use wmr_params::Params;

/// How ROS 2 topics appear on Zenoh.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KeyFormat {
    /// `rmw_zenoh`: `<domain>/<topic>/<type>/<RIHS01 hash>`, each sample with rmw_zenoh's
    /// attachment (sequence number, source timestamp, publisher GID).
    RmwZenoh,
    /// `rmw_zenoh` on Humble, whose type support has no type hashes: the same keys, tokens
    /// and attachment with `TypeHashNotSupported` in place of the hash (written from
    /// rmw_zenoh's key rule; not checked against a Humble system here).
    RmwZenohHumble,
    /// `zenoh-bridge-ros2dds`: the topic name (without its leading `/`) as the key, under the
    /// bridge's own namespace; no attachment.
    Bridge,
}

/// What the controller commands the base's ros2_control controller with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandInterface {
    /// `effort_controllers/JointGroupEffortController`: wheel torques [N·m]
    /// (`controller.mode = "torque"`).
    Effort,
    /// `velocity_controllers/JointGroupVelocityController`: slip-compensated wheel speeds
    /// [rad/s] (`controller.mode = "velocity"`), for a base with its own wheel-speed loop.
    Velocity,
}

impl KeyFormat {
    /// rmw_zenoh's keys, attachment and graph tokens (either distribution).
    pub fn is_rmw_zenoh(self) -> bool {
        matches!(self, KeyFormat::RmwZenoh | KeyFormat::RmwZenohHumble)
    }

    /// The type hash in keys and tokens: the type's RIHS01 hash, or Humble's
    /// `TypeHashNotSupported`.
    pub fn type_hash(self, ros_type: &str) -> Option<String> {
        match self {
            KeyFormat::RmwZenohHumble => Some(wmr_ros2::keys::TYPE_HASH_NOT_SUPPORTED.to_string()),
            _ => wmr_ros2::type_hash::type_hash(ros_type),
        }
    }
}

impl CommandInterface {
    /// The controller output mode this interface takes.
    pub fn output_mode(self) -> wmr_control::OutputMode {
        match self {
            CommandInterface::Effort => wmr_control::OutputMode::Torque,
            CommandInterface::Velocity => wmr_control::OutputMode::Velocity,
        }
    }
}

/// The ROS 2 profile (docs/ros2.md): serve one robot over ROS 2 topics as well, for a base
/// that speaks ROS 2 through rmw_zenoh or zenoh-bridge-ros2dds. Off by default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Params)]
#[serde(default, deny_unknown_fields)]
pub struct Ros2Settings {
    /// Serve `robot` over ROS 2 topics as well as over the native keys.
    #[param(default = false)]
    pub enabled: bool,
    /// The robot id (one of `service.robots`) the ROS 2 robot is served as.
    #[param(default = "r1".into())]
    pub robot: String,
    /// Key format on Zenoh.
    #[param(default = KeyFormat::RmwZenoh)]
    pub key_format: KeyFormat,
    /// ROS domain id (`ROS_DOMAIN_ID`; rmw_zenoh's key prefix).
    #[param(default = 0, unit = "1", range = "[0, 232]")]
    pub domain_id: u32,
    /// The robot's ROS namespace (`""` or e.g. `"/bot1"`); relative topic names resolve in it.
    #[param(default = String::new())]
    pub namespace: String,
    /// `zenoh-bridge-ros2dds` only: the bridge's `namespace` setting (`"/"` for none).
    #[param(default = "/".into())]
    pub bridge_namespace: String,
    /// Name of the left wheel's joint in `sensor_msgs/JointState` and of the first entry of
    /// the command array (the ros2_control controller's `joints` order: left, right).
    #[param(default = "left_wheel_joint".into())]
    pub left_joint: String,
    /// Name of the right wheel's joint.
    #[param(default = "right_wheel_joint".into())]
    pub right_joint: String,
    /// `sensor_msgs/msg/JointState` in: wheel speeds [rad/s] (and efforts [N·m] when
    /// present). Each one is a control step: its header stamp is the sample time.
    #[param(default = "joint_states".into())]
    pub joint_states_topic: String,
    /// `sensor_msgs/msg/Imu` in: yaw rate (angular_velocity.z) [rad/s].
    #[param(default = "imu".into())]
    pub imu_topic: String,
    /// `nav_msgs/msg/Odometry` in, from localisation: pose in the `odom` frame and the
    /// forward speed twist.linear.x [m/s] in `base_link`.
    #[param(default = "odom".into())]
    pub odom_topic: String,
    /// `geometry_msgs/msg/TwistStamped` in: the reference twist (as a Nav2 local planner
    /// sends it), integrated into a unicycle reference from the robot's pose.
    #[param(default = "cmd_vel".into())]
    pub cmd_vel_topic: String,
    /// A reference twist older than this is taken as zero (the robot's reference stops), as
    /// `diff_drive_controller`'s `cmd_vel_timeout` [s, robot clock].
    #[param(default = 0.5, unit = "s", range = "(0, inf)")]
    pub cmd_vel_timeout_s: f64,
    /// The command interface the base's ros2_control controller takes.
    #[param(default = CommandInterface::Effort)]
    pub command_interface: CommandInterface,
    /// `std_msgs/msg/Float64MultiArray` out: the command, `[left, right]` (torques [N·m] or
    /// wheel speeds [rad/s], by `command_interface`).
    #[param(default = "wheel_effort_controller/commands".into())]
    pub command_topic: String,
    /// `std_msgs/msg/Float64MultiArray` out: the slip estimate `[î_l, î_r, v̂_lat]`
    /// (slip ratios [1], lateral speed [m/s]).
    #[param(default = "wmr/slip".into())]
    pub slip_topic: String,
    /// `nav_msgs/msg/Odometry` out: odometry from the slip-corrected wheel speeds
    /// η̂ = (1 − î) ω.
    #[param(default = "wmr/odom".into())]
    pub corrected_odom_topic: String,
    /// `diagnostic_msgs/msg/DiagnosticArray` out: the controller's status (mode, reason,
    /// tracking errors, counters) at the status rate (`service.status_every`).
    #[param(default = "diagnostics".into())]
    pub diagnostics_topic: String,
    /// Frame of the odometry pose (REP-105).
    #[param(default = "odom".into())]
    pub odom_frame: String,
    /// Frame of the robot body (REP-105).
    #[param(default = "base_link".into())]
    pub base_frame: String,
    /// Input stamps further apart than this do not make one sample: an Imu or Odometry
    /// older than this against the JointState is left out (its bits cleared) [s].
    #[param(default = 0.05, unit = "s", range = "(0, inf)")]
    pub max_input_skew_s: f64,
}

impl Ros2Settings {
    /// The fully qualified name of `topic` (ROS 2 name resolution against `namespace`).
    pub fn resolve(&self, topic: &str) -> String {
        if topic.starts_with('/') {
            return topic.to_string();
        }
        let ns = self.namespace.trim_end_matches('/');
        if ns.is_empty() {
            format!("/{topic}")
        } else if ns.starts_with('/') {
            format!("{ns}/{topic}")
        } else {
            format!("/{ns}/{topic}")
        }
    }

    /// Checks what serde cannot: names, ranges, and that the command interface is the
    /// controller's output `mode`.
    pub fn check(&self, robots: &[String], mode: wmr_control::OutputMode) -> Result<(), String> {
        if !self.enabled {
            return Ok(());
        }
        if self.command_interface.output_mode() != mode {
            return Err(format!(
                "ros2.command_interface = {:?} needs controller.mode = \"{}\" (it is \"{}\")",
                self.command_interface,
                self.command_interface.output_mode().name(),
                mode.name()
            ));
        }
        if !robots.contains(&self.robot) {
            return Err(format!(
                "ros2.robot {:?} is not one of service.robots {robots:?}",
                self.robot
            ));
        }
        if self.left_joint.is_empty() || self.left_joint == self.right_joint {
            return Err("ros2.left_joint and ros2.right_joint must be two names".into());
        }
        for t in [
            &self.joint_states_topic,
            &self.imu_topic,
            &self.odom_topic,
            &self.cmd_vel_topic,
            &self.command_topic,
            &self.slip_topic,
            &self.corrected_odom_topic,
            &self.diagnostics_topic,
        ] {
            let ok = !t.is_empty()
                && t.chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/')
                && !t.contains("//");
            if !ok {
                return Err(format!("ros2 topic {t:?} is not a valid ROS 2 name"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_names_resolve_in_the_namespace_and_absolute_ones_do_not() {
        let mut s = Ros2Settings::default();
        assert_eq!(s.resolve("joint_states"), "/joint_states");
        assert_eq!(s.resolve("/cmd_vel"), "/cmd_vel");
        s.namespace = "/bot1".into();
        assert_eq!(s.resolve("joint_states"), "/bot1/joint_states");
        assert_eq!(s.resolve("/cmd_vel"), "/cmd_vel");
        s.namespace = "bot2/".into();
        assert_eq!(s.resolve("imu"), "/bot2/imu");
    }

    #[test]
    fn a_profile_for_an_unserved_robot_or_with_one_joint_twice_is_refused() {
        let mut s = Ros2Settings {
            enabled: true,
            ..Default::default()
        };
        let torque = wmr_control::OutputMode::Torque;
        assert!(s.check(&["r1".into()], torque).is_ok());
        assert!(s.check(&["r2".into()], torque).is_err());
        assert!(
            s.check(&["r1".into()], wmr_control::OutputMode::Velocity)
                .is_err(),
            "efforts from a controller in velocity mode"
        );
        s.command_interface = CommandInterface::Velocity;
        assert!(s
            .check(&["r1".into()], wmr_control::OutputMode::Velocity)
            .is_ok());
        s.right_joint = s.left_joint.clone();
        assert!(s
            .check(&["r1".into()], wmr_control::OutputMode::Velocity)
            .is_err());
        s = Ros2Settings {
            enabled: true,
            cmd_vel_topic: "cmd vel".into(),
            ..Default::default()
        };
        assert!(s.check(&["r1".into()], torque).is_err());
    }
}
