//! Zenoh key expressions of the system, as functions of a robot id.
//!
//! | key                              | payload            | publisher            |
//! |----------------------------------|--------------------|----------------------|
//! | `wmr/<robot>/sensors`            | [`SensorSample`]   | plant / base         |
//! | `wmr/<robot>/reference`          | [`ReferenceSample`]| planner (or plant)   |
//! | `wmr/<robot>/torque`             | [`TorqueCommand`]  | controller           |
//! | `wmr/<robot>/wheel_speed`        | [`WheelSpeedCommand`] | controller (output mode `velocity`) |
//! | `wmr/<robot>/slip`               | [`SlipEstimate`]   | controller           |
//! | `wmr/<robot>/status`             | [`ControllerStatus`]| controller          |
//! | `wmr/<robot>/truth`              | [`PlantTruth`]     | simulator only       |
//! | `wmr/<robot>/alive/controller/<id>` | liveliness token | controller (its instance id) |
//! | `wmr/<robot>/config`             | queryable, JSON    | controller           |
//!
//! [`SensorSample`]: crate::SensorSample
//! [`ReferenceSample`]: crate::ReferenceSample
//! [`TorqueCommand`]: crate::TorqueCommand
//! [`WheelSpeedCommand`]: crate::WheelSpeedCommand
//! [`SlipEstimate`]: crate::SlipEstimate
//! [`ControllerStatus`]: crate::ControllerStatus
//! [`PlantTruth`]: crate::PlantTruth

/// First chunk of every key.
pub const PREFIX: &str = "wmr";

/// Why a robot id cannot be used in a key expression.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid robot id {id:?}: use 1-64 characters of [A-Za-z0-9_-]")]
pub struct InvalidRobotId {
    /// The id given.
    pub id: String,
}

/// Checks that `id` is one key chunk without wildcards or separators.
pub fn check_robot_id(id: &str) -> Result<(), InvalidRobotId> {
    let ok = !id.is_empty()
        && id.len() <= 64
        && id
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
    if ok {
        Ok(())
    } else {
        Err(InvalidRobotId { id: id.to_string() })
    }
}

fn key(robot: &str, leaf: &str) -> String {
    format!("{PREFIX}/{robot}/{leaf}")
}

/// Sensor samples, base → controller.
pub fn sensors(robot: &str) -> String {
    key(robot, "sensors")
}
/// Reference samples, planner → controller.
pub fn reference(robot: &str) -> String {
    key(robot, "reference")
}
/// Torque commands, controller → base.
pub fn torque(robot: &str) -> String {
    key(robot, "torque")
}
/// Wheel-speed commands, controller → a base with its own wheel-speed loop (output mode
/// `velocity`; instead of `torque`).
pub fn wheel_speed(robot: &str) -> String {
    key(robot, "wheel_speed")
}
/// Slip estimates, controller → anyone.
pub fn slip(robot: &str) -> String {
    key(robot, "slip")
}
/// Controller status, controller → anyone.
pub fn status(robot: &str) -> String {
    key(robot, "status")
}
/// Plant truth, simulator → dashboards.
pub fn truth(robot: &str) -> String {
    key(robot, "truth")
}
/// Liveliness token the controller instance `id` (its Zenoh session id) declares while it
/// serves `robot`. A base binds to the one controller whose token it sees, and accepts
/// commands only with that id attached ([`controller_id_of`], `protocol/README.md`).
pub fn controller_alive(robot: &str, id: &str) -> String {
    key(robot, &format!("alive/controller/{id}"))
}
/// Every controller's liveliness token for `robot` (`wmr/<robot>/alive/controller/**`: it
/// also matches the id-less token of protocol-v3 controllers that predate per-controller
/// identity, which [`controller_id_of`] does not take as an identity).
pub fn controllers_alive(robot: &str) -> String {
    key(robot, "alive/controller/**")
}
/// The controller instance id of a token key `wmr/<robot>/alive/controller/<id>`.
pub fn controller_id_of(token_key: &str) -> Option<&str> {
    let rest = token_key.strip_prefix(PREFIX)?.strip_prefix('/')?;
    let (_, rest) = rest.split_once('/')?;
    let id = rest.strip_prefix("alive/controller/")?;
    (!id.is_empty() && !id.contains('/')).then_some(id)
}
/// Liveliness token the planner declares once its first horizon of references is out.
pub fn planner_alive(robot: &str) -> String {
    key(robot, "alive/planner")
}
/// Queryable answering with the controller's active config and counters (JSON).
pub fn config(robot: &str) -> String {
    key(robot, "config")
}
/// Everything about one robot (`wmr/<robot>/**`).
pub fn all(robot: &str) -> String {
    key(robot, "**")
}
/// Everything about every robot (`wmr/**`).
pub fn all_robots() -> String {
    format!("{PREFIX}/**")
}

/// Robot id of a key `wmr/<robot>/...`, if it is one.
pub fn robot_of(key: &str) -> Option<&str> {
    let rest = key.strip_prefix(PREFIX)?.strip_prefix('/')?;
    let (robot, _) = rest.split_once('/')?;
    Some(robot)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_have_the_documented_shape() {
        assert_eq!(sensors("r1"), "wmr/r1/sensors");
        assert_eq!(
            controller_alive("r1", "ab12"),
            "wmr/r1/alive/controller/ab12"
        );
        assert_eq!(
            controller_id_of("wmr/r1/alive/controller/ab12"),
            Some("ab12")
        );
        assert_eq!(controller_id_of("wmr/r1/alive/controller"), None);
        assert_eq!(controller_id_of("wmr/r1/alive/planner"), None);
        assert_eq!(robot_of("wmr/r1/torque"), Some("r1"));
        assert_eq!(wheel_speed("r1"), "wmr/r1/wheel_speed");
        assert_eq!(robot_of("other/r1/torque"), None);
    }

    #[test]
    fn robot_ids_with_wildcards_are_refused() {
        assert!(check_robot_id("robot_1-a").is_ok());
        for bad in ["", "a/b", "*", "a**", "$x", "a b", &"x".repeat(65)] {
            assert!(check_robot_id(bad).is_err(), "{bad:?} accepted");
        }
    }
}
