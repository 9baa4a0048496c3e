//! The ROS 2 profile's names on Zenoh: the key of each topic in the configured format, and
//! the liveliness keys of the controller's node in rmw_zenoh's graph.

use wmr_ros2::keys::{
    bridge_topic_key, rmw_zenoh_key, rmw_zenoh_topic_key, EntityKind, LivelinessEntity,
    LivelinessTopic, QOS_ALL_DEFAULT,
};
use wmr_ros2::msgs::{Float64MultiArray, Imu, JointState, Odometry, RosMessage, TwistStamped};

use super::settings::{KeyFormat, Ros2Settings};

/// The Zenoh key of a ROS 2 topic of type `M` in the configured format.
pub fn topic_key<M: RosMessage>(s: &Ros2Settings, topic: &str) -> Result<String, String> {
    let name = s.resolve(topic);
    match s.key_format {
        KeyFormat::RmwZenoh => rmw_zenoh_key::<M>(s.domain_id, &name),
        KeyFormat::RmwZenohHumble => rmw_zenoh_topic_key(
            s.domain_id,
            &name,
            M::TYPE_NAME,
            wmr_ros2::keys::TYPE_HASH_NOT_SUPPORTED,
        ),
        KeyFormat::Bridge => bridge_topic_key(&s.bridge_namespace, &name),
    }
    .map_err(|e| format!("ros2 topic {name}: {e}"))
}

/// The name of the node the controller appears as in the ROS graph.
pub const NODE_NAME: &str = "wmr_controller";

/// rmw_zenoh's graph: the liveliness keys of the controller's node (on the session `zid`)
/// and of each of its publishers and subscriptions (`@ros2_lv/...`), so that `ros2 node
/// list`, `ros2 topic list` and `ros2 topic info` on the robot see them; none for the bridge
/// format (the bridge makes its own DDS entities).
pub fn graph_keys(s: &Ros2Settings, zid: &str) -> Result<Vec<String>, String> {
    if !s.key_format.is_rmw_zenoh() {
        return Ok(vec![]);
    }
    let zid = zid.to_string();
    let namespace = if s.namespace.trim_matches('/').is_empty() {
        "/".to_string()
    } else {
        format!("/{}", s.namespace.trim_matches('/'))
    };
    let entity =
        |id: u64, kind: EntityKind, topic: Option<(&str, &str)>| -> Result<String, String> {
            let topic = match topic {
                None => None,
                Some((name, ty)) => Some(LivelinessTopic {
                    name: s.resolve(name),
                    ros_type: ty.to_string(),
                    type_hash: s
                        .key_format
                        .type_hash(ty)
                        .ok_or_else(|| format!("no type hash for {ty}"))?,
                    qos: QOS_ALL_DEFAULT.to_string(),
                }),
            };
            LivelinessEntity {
                domain_id: s.domain_id,
                zid: zid.clone(),
                node_id: 0,
                entity_id: id,
                kind,
                enclave: "/".into(),
                namespace: namespace.clone(),
                node_name: NODE_NAME.into(),
                topic,
            }
            .key()
            .map_err(|e| e.to_string())
        };
    let multi = Float64MultiArray::TYPE_NAME;
    let keys = [
        entity(0, EntityKind::Node, None)?,
        entity(1, EntityKind::Publisher, Some((&s.command_topic, multi)))?,
        entity(2, EntityKind::Publisher, Some((&s.slip_topic, multi)))?,
        entity(
            3,
            EntityKind::Publisher,
            Some((&s.corrected_odom_topic, Odometry::TYPE_NAME)),
        )?,
        entity(
            4,
            EntityKind::Subscription,
            Some((&s.joint_states_topic, JointState::TYPE_NAME)),
        )?,
        entity(
            5,
            EntityKind::Subscription,
            Some((&s.imu_topic, Imu::TYPE_NAME)),
        )?,
        entity(
            6,
            EntityKind::Subscription,
            Some((&s.odom_topic, Odometry::TYPE_NAME)),
        )?,
        entity(
            7,
            EntityKind::Subscription,
            Some((&s.cmd_vel_topic, TwistStamped::TYPE_NAME)),
        )?,
    ];
    Ok(keys.to_vec())
}
