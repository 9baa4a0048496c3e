//! Zenoh key expressions and sample attachments of the two ways ROS 2 speaks Zenoh.
//!
//! **rmw_zenoh** (`rmw_zenoh_cpp`, the ROS 2 middleware on Zenoh; read in its sources,
//! `rmw_zenoh_cpp/src/detail/liveliness_utils.cpp` (`TopicInfo`, `Entity`, `mangle_name`,
//! `qos_to_keyexpr`), `type_support_common.cpp` (`_create_type_name`),
//! `attachment_helpers.cpp` and `rmw_publisher_data.cpp`, rolling branch as indexed in 2025):
//!
//! - Data key: `<domain_id>/<topic>/<dds type>/<type hash>`, e.g.
//!   `0/cmd_vel/geometry_msgs::msg::dds_::TwistStamped_/RIHS01_…`. `<topic>` is the fully
//!   qualified topic name with its leading (and a trailing) `/` stripped; inner slashes stay
//!   (`/robot1/cmd_vel` → `robot1/cmd_vel`, several key chunks). `<dds type>` is
//!   `<pkg>::msg::dds_::<Name>_` (the DDS-style name Fast-CDR's type support gives).
//!   `<type hash>` is `RIHS01_<hex>` ([`crate::type_hash`]), or `TypeHashNotSupported` on
//!   Humble.
//! - Payload: the CDR bytes with their 4-byte encapsulation header ([`crate::cdr`]).
//! - Attachment of every published sample (zenoh-ext serialisation of
//!   `(int64 sequence_number, int64 source_timestamp, std::array<uint8_t,16> source_gid)`):
//!   33 bytes, `seq` i64 LE (from 1, +1 per sample of that publisher), source timestamp
//!   i64 LE [ns since the Unix epoch, system clock], `0x10` (the LEB128 sequence length 16
//!   that zenoh-cpp writes for a `std::array`), the 16-byte publisher GID. See [`RmwAttachment`].
//! - Liveliness token of each entity (discovery; see [`LivelinessEntity`]):
//!   `@ros2_lv/<domain>/<zid>/<nid>/<id>/<kind>/<enclave>/<namespace>/<node>` and, for
//!   publishers, subscriptions, services and clients,
//!   `/<topic>/<dds type>/<type hash>/<qos>`, with every `/` inside a name replaced by `%`
//!   (so the root namespace `/` is `%`, topic `/cmd_vel` is `%cmd_vel`). The GID rmw_zenoh
//!   reports is the XXH3-128 of this key string (not computed here: a bridge may use any
//!   16 bytes unique to its publisher). A token captured from a live system and published
//!   in another project's tests is reproduced exactly by a test here.
//!
//! **zenoh-bridge-ros2dds** (`zenoh-plugin-ros2dds/src/ros2_utils.rs`,
//! `ros2_name_to_key_expr`): the key is the ROS name without its leading `/`, prefixed with
//! the bridge's `namespace` setting (without its leading `/`) unless that is `/`:
//! `/cmd_vel` → `cmd_vel`, with namespace `/bot1` → `bot1/cmd_vel`. No type in the key, no
//! attachment on topic samples; the payload is the DDS sample's CDR bytes, header included.

use thiserror::Error;

/// The type-hash field rmw_zenoh uses on distributions without type hashes (Humble).
pub const TYPE_HASH_NOT_SUPPORTED: &str = "TypeHashNotSupported";

/// Admin space prefix of rmw_zenoh's liveliness tokens.
pub const LIVELINESS_ADMIN_SPACE: &str = "@ros2_lv";

/// The `<qos>` chunk of a liveliness token when every policy is rmw_zenoh's default
/// (reliable, volatile, keep-last 10, no deadline, lifespan or liveliness lease): empty
/// values in `reliability:durability:history,depth:deadline_s,deadline_ns:lifespan_s,
/// lifespan_ns:liveliness,lease_s,lease_ns`.
pub const QOS_ALL_DEFAULT: &str = "::,:,:,:,,";

/// Length of rmw_zenoh's sample attachment [bytes].
pub const RMW_ATTACHMENT_LEN: usize = 33;

/// A name that cannot be used in a key expression.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum KeyError {
    /// A topic or namespace that is not a valid ROS 2 name.
    #[error("{0:?} is not a ROS 2 topic name (tokens of [A-Za-z0-9_], not starting with a digit, separated by single '/')")]
    BadTopic(String),
    /// A type name that is not `pkg/msg/Name`.
    #[error("{0:?} is not a ROS 2 message type name (pkg/msg/Name)")]
    BadType(String),
    /// A type hash that is not `RIHS01_` + 64 lowercase hex digits (or `TypeHashNotSupported`).
    #[error("{0:?} is not a RIHS01 type hash")]
    BadTypeHash(String),
}

/// An rmw_zenoh attachment that could not be read.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum AttachmentError {
    /// Shorter or longer than the layout.
    #[error("rmw_zenoh attachment has {0} bytes; expected 8 + 8 + 1 + 16 = 33")]
    Length(usize),
    /// The GID's length prefix is not 16.
    #[error("rmw_zenoh attachment GID length prefix is {0:#04x}, expected 0x10 (16)")]
    GidLength(u8),
}

fn valid_token(t: &str) -> bool {
    !t.is_empty()
        && !t.as_bytes()[0].is_ascii_digit()
        && t.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_')
}

/// A ROS 2 topic name (absolute or relative) without its leading `/`; `/` alone is "".
fn topic_body(topic: &str) -> Result<&str, KeyError> {
    let body = topic.strip_prefix('/').unwrap_or(topic);
    if body.is_empty() || body.split('/').all(valid_token) {
        Ok(body)
    } else {
        Err(KeyError::BadTopic(topic.to_owned()))
    }
}

fn check_type(ros_type: &str) -> Result<(&str, &str, &str), KeyError> {
    let bad = || KeyError::BadType(ros_type.to_owned());
    let mut it = ros_type.split('/');
    let (Some(pkg), Some(kind), Some(name), None) = (it.next(), it.next(), it.next(), it.next())
    else {
        return Err(bad());
    };
    if !(valid_token(pkg) && valid_token(kind) && valid_token(name)) {
        return Err(bad());
    }
    Ok((pkg, kind, name))
}

fn check_hash(hash: &str) -> Result<(), KeyError> {
    let ok = hash == TYPE_HASH_NOT_SUPPORTED
        || hash.strip_prefix("RIHS01_").is_some_and(|h| {
            h.len() == 64
                && h.bytes()
                    .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
        });
    if ok {
        Ok(())
    } else {
        Err(KeyError::BadTypeHash(hash.to_owned()))
    }
}

/// DDS-style type name rmw_zenoh puts in keys: `geometry_msgs/msg/TwistStamped` →
/// `geometry_msgs::msg::dds_::TwistStamped_`.
pub fn dds_type_name(ros_type: &str) -> Result<String, KeyError> {
    let (pkg, kind, name) = check_type(ros_type)?;
    Ok(format!("{pkg}::{kind}::dds_::{name}_"))
}

/// rmw_zenoh's data key of a topic: `<domain>/<topic>/<dds type>/<type hash>`.
pub fn rmw_zenoh_topic_key(
    domain_id: u32,
    topic: &str,
    ros_type: &str,
    type_hash: &str,
) -> Result<String, KeyError> {
    // rmw_zenoh strips one leading and one trailing slash (`strip_slashes`).
    let trimmed = topic.strip_suffix('/').unwrap_or(topic);
    let body = topic_body(trimmed)?;
    if body.is_empty() {
        return Err(KeyError::BadTopic(topic.to_owned()));
    }
    check_hash(type_hash)?;
    Ok(format!(
        "{domain_id}/{body}/{}/{type_hash}",
        dds_type_name(ros_type)?
    ))
}

/// rmw_zenoh's data key for message type `M` on `topic`, with this crate's type hash.
pub fn rmw_zenoh_key<M: crate::msgs::RosMessage>(
    domain_id: u32,
    topic: &str,
) -> Result<String, KeyError> {
    rmw_zenoh_topic_key(
        domain_id,
        topic,
        M::TYPE_NAME,
        &crate::type_hash::type_hash_of::<M>(),
    )
}

/// zenoh-bridge-ros2dds's key of a topic: `namespace` is the bridge's `namespace` setting
/// (`/` or empty for none, e.g. `/bot1`), `topic` the ROS name (`/cmd_vel`; a relative name
/// is taken from the root).
pub fn bridge_topic_key(namespace: &str, topic: &str) -> Result<String, KeyError> {
    let body = topic_body(topic)?;
    if body.is_empty() {
        return Err(KeyError::BadTopic(topic.to_owned()));
    }
    let ns = topic_body(namespace)?;
    Ok(if ns.is_empty() {
        body.to_owned()
    } else {
        format!("{ns}/{body}")
    })
}

/// The attachment rmw_zenoh puts on every published sample (and expects on every received
/// one: it reads the sequence number, source timestamp and GID from it).
///
/// Layout (33 bytes, zenoh-ext serialisation as zenoh-cpp writes it):
///
/// | offset | size | field              | encoding |
/// |-------:|-----:|--------------------|----------|
/// | 0      | 8    | `sequence_number`  | `i64` LE; 1 for a publisher's first sample, +1 each |
/// | 8      | 8    | `source_timestamp` | `i64` LE; ns since the Unix epoch at publication |
/// | 16     | 1    | GID length         | LEB128 of 16: `0x10` |
/// | 17     | 16   | `source_gid`       | the publisher's GID bytes |
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RmwAttachment {
    /// Per-publisher sample counter, from 1.
    pub sequence_number: i64,
    /// Publication time [ns since the Unix epoch].
    pub source_timestamp: i64,
    /// The publisher's 16-byte GID.
    pub source_gid: [u8; 16],
}

impl RmwAttachment {
    /// The 33 attachment bytes.
    pub fn encode(&self) -> [u8; RMW_ATTACHMENT_LEN] {
        let mut out = [0u8; RMW_ATTACHMENT_LEN];
        out[0..8].copy_from_slice(&self.sequence_number.to_le_bytes());
        out[8..16].copy_from_slice(&self.source_timestamp.to_le_bytes());
        out[16] = 16;
        out[17..33].copy_from_slice(&self.source_gid);
        out
    }

    /// Reads the 33 attachment bytes.
    pub fn decode(bytes: &[u8]) -> Result<Self, AttachmentError> {
        let b: &[u8; RMW_ATTACHMENT_LEN] = bytes
            .try_into()
            .map_err(|_| AttachmentError::Length(bytes.len()))?;
        if b[16] != 16 {
            return Err(AttachmentError::GidLength(b[16]));
        }
        let mut i64_at = [0u8; 8];
        i64_at.copy_from_slice(&b[0..8]);
        let sequence_number = i64::from_le_bytes(i64_at);
        i64_at.copy_from_slice(&b[8..16]);
        let source_timestamp = i64::from_le_bytes(i64_at);
        let mut source_gid = [0u8; 16];
        source_gid.copy_from_slice(&b[17..33]);
        Ok(Self {
            sequence_number,
            source_timestamp,
            source_gid,
        })
    }
}

/// The kind of an rmw_zenoh entity, as its liveliness token names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EntityKind {
    /// A node (`NN`).
    Node,
    /// A message publisher (`MP`).
    Publisher,
    /// A message subscription (`MS`).
    Subscription,
    /// A service server (`SS`).
    Service,
    /// A service client (`SC`).
    Client,
}

impl EntityKind {
    /// The token's entity chunk.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Node => "NN",
            Self::Publisher => "MP",
            Self::Subscription => "MS",
            Self::Service => "SS",
            Self::Client => "SC",
        }
    }
}

/// Replaces every `/` by `%`, as rmw_zenoh does for names inside a liveliness token.
pub fn mangle_name(name: &str) -> String {
    name.replace('/', "%")
}

/// The topic part of a publisher's or subscription's liveliness token.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LivelinessTopic {
    /// Fully qualified topic name (`/cmd_vel`).
    pub name: String,
    /// ROS type (`geometry_msgs/msg/TwistStamped`); the token carries its DDS name.
    pub ros_type: String,
    /// `RIHS01_…`.
    pub type_hash: String,
    /// The QoS chunk ([`QOS_ALL_DEFAULT`] for rmw_zenoh's default profile).
    pub qos: String,
}

/// One rmw_zenoh entity, for its liveliness token ([`LivelinessEntity::key`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LivelinessEntity {
    /// ROS domain id.
    pub domain_id: u32,
    /// The Zenoh session id, as Zenoh prints it (lowercase hex).
    pub zid: String,
    /// Node id within the session (a counter).
    pub node_id: u64,
    /// Entity id within the session (a counter; the node id for a node).
    pub entity_id: u64,
    /// What the entity is.
    pub kind: EntityKind,
    /// Security enclave (`/` when none).
    pub enclave: String,
    /// Node namespace (`/` for the root).
    pub namespace: String,
    /// Node name.
    pub node_name: String,
    /// Topic, type, hash and QoS; `None` for a node.
    pub topic: Option<LivelinessTopic>,
}

impl LivelinessEntity {
    /// `@ros2_lv/<domain>/<zid>/<nid>/<id>/<kind>/<enclave>/<ns>/<node>[/<topic>/<type>/<hash>/<qos>]`.
    pub fn key(&self) -> Result<String, KeyError> {
        let mut k = format!(
            "{LIVELINESS_ADMIN_SPACE}/{}/{}/{}/{}/{}/{}/{}/{}",
            self.domain_id,
            self.zid,
            self.node_id,
            self.entity_id,
            self.kind.as_str(),
            mangle_name(&self.enclave),
            mangle_name(&self.namespace),
            mangle_name(&self.node_name),
        );
        if let Some(t) = &self.topic {
            topic_body(&t.name)?;
            check_hash(&t.type_hash)?;
            k.push('/');
            k.push_str(&mangle_name(&t.name));
            k.push('/');
            k.push_str(&dds_type_name(&t.ros_type)?);
            k.push('/');
            k.push_str(&t.type_hash);
            k.push('/');
            k.push_str(&t.qos);
        }
        Ok(k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const H: &str = "RIHS01_0123456789abcdef0123456789abcdef0123456789abcdef0123456789abcdef";

    #[test]
    fn rmw_zenoh_keys() {
        assert_eq!(
            rmw_zenoh_topic_key(0, "/cmd_vel", "geometry_msgs/msg/TwistStamped", H).unwrap(),
            format!("0/cmd_vel/geometry_msgs::msg::dds_::TwistStamped_/{H}")
        );
        assert_eq!(
            rmw_zenoh_topic_key(42, "/bot1/joint_states/", "sensor_msgs/msg/JointState", H)
                .unwrap(),
            format!("42/bot1/joint_states/sensor_msgs::msg::dds_::JointState_/{H}")
        );
        assert_eq!(
            rmw_zenoh_topic_key(0, "odom", "nav_msgs/msg/Odometry", TYPE_HASH_NOT_SUPPORTED)
                .unwrap(),
            "0/odom/nav_msgs::msg::dds_::Odometry_/TypeHashNotSupported"
        );
        for bad in [
            "", "/", "//x", "/a//b", "/a b", "/1abc", "/a/*", "/a/**", "/a$b",
        ] {
            assert!(
                rmw_zenoh_topic_key(0, bad, "a/msg/B", H).is_err(),
                "{bad:?}"
            );
        }
        assert!(rmw_zenoh_topic_key(0, "/a", "a/B", H).is_err());
        assert!(rmw_zenoh_topic_key(0, "/a", "a/msg/B/c", H).is_err());
        assert!(rmw_zenoh_topic_key(0, "/a", "a/msg/B", "RIHS01_00").is_err());
        assert!(rmw_zenoh_topic_key(0, "/a", "a/msg/B", &H.to_uppercase()).is_err());
    }

    #[test]
    fn bridge_keys() {
        assert_eq!(bridge_topic_key("/", "/cmd_vel").unwrap(), "cmd_vel");
        assert_eq!(bridge_topic_key("", "cmd_vel").unwrap(), "cmd_vel");
        assert_eq!(
            bridge_topic_key("/bot1", "/cmd_vel").unwrap(),
            "bot1/cmd_vel"
        );
        assert_eq!(
            bridge_topic_key("/fleet/bot1", "/diff_drive/odom").unwrap(),
            "fleet/bot1/diff_drive/odom"
        );
        assert!(bridge_topic_key("/", "/").is_err());
        assert!(bridge_topic_key("/b*", "/x").is_err());
    }

    #[test]
    fn attachment_layout() {
        let a = RmwAttachment {
            sequence_number: 1,
            source_timestamp: 0x0102_0304_0506_0708,
            source_gid: [0xa0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 0xff],
        };
        let b = a.encode();
        assert_eq!(&b[0..8], &[1, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(&b[8..16], &[8, 7, 6, 5, 4, 3, 2, 1]);
        assert_eq!(b[16], 0x10);
        assert_eq!(b[17], 0xa0);
        assert_eq!(b[32], 0xff);
        assert_eq!(RmwAttachment::decode(&b).unwrap(), a);
        assert_eq!(
            RmwAttachment::decode(&b[..32]),
            Err(AttachmentError::Length(32))
        );
        let mut bad = b;
        bad[16] = 0x11;
        assert_eq!(
            RmwAttachment::decode(&bad),
            Err(AttachmentError::GidLength(0x11))
        );
    }

    /// A `ros2` CLI node and its `/cmd_vel` subscription as rmw_zenoh announced them on a
    /// live system (published in another project's tests).
    #[test]
    fn captured_liveliness_tokens() {
        let node = LivelinessEntity {
            domain_id: 0,
            zid: "943f9ebc32acd3e072bfda12ce8c7ed2".into(),
            node_id: 0,
            entity_id: 0,
            kind: EntityKind::Node,
            enclave: "/".into(),
            namespace: "/".into(),
            node_name: "_ros2cli_31".into(),
            topic: None,
        };
        assert_eq!(
            node.key().unwrap(),
            "@ros2_lv/0/943f9ebc32acd3e072bfda12ce8c7ed2/0/0/NN/%/%/_ros2cli_31"
        );
        let sub = LivelinessEntity {
            entity_id: 4,
            kind: EntityKind::Subscription,
            topic: Some(LivelinessTopic {
                name: "/cmd_vel".into(),
                ros_type: "geometry_msgs/msg/TwistStamped".into(),
                type_hash: crate::type_hash::type_hash("geometry_msgs/msg/TwistStamped").unwrap(),
                qos: "2::,1:,:,:,,".into(),
            }),
            ..node
        };
        assert_eq!(
            sub.key().unwrap(),
            "@ros2_lv/0/943f9ebc32acd3e072bfda12ce8c7ed2/0/4/MS/%/%/_ros2cli_31/%cmd_vel/\
             geometry_msgs::msg::dds_::TwistStamped_/\
             RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64/2::,1:,:,:,,"
        );
    }

    #[test]
    fn liveliness_keys() {
        let node = LivelinessEntity {
            domain_id: 0,
            zid: "1b2c3d".into(),
            node_id: 0,
            entity_id: 0,
            kind: EntityKind::Node,
            enclave: "/".into(),
            namespace: "/".into(),
            node_name: "wmr_bridge".into(),
            topic: None,
        };
        assert_eq!(
            node.key().unwrap(),
            "@ros2_lv/0/1b2c3d/0/0/NN/%/%/wmr_bridge"
        );
        let publ = LivelinessEntity {
            entity_id: 3,
            kind: EntityKind::Publisher,
            namespace: "/bot1".into(),
            topic: Some(LivelinessTopic {
                name: "/bot1/cmd_vel".into(),
                ros_type: "geometry_msgs/msg/TwistStamped".into(),
                type_hash: H.into(),
                qos: QOS_ALL_DEFAULT.into(),
            }),
            ..node
        };
        assert_eq!(
            publ.key().unwrap(),
            format!(
                "@ros2_lv/0/1b2c3d/0/3/MP/%/%bot1/wmr_bridge/%bot1%cmd_vel/\
                 geometry_msgs::msg::dds_::TwistStamped_/{H}/::,:,:,:,,"
            )
        );
    }
}
