//! Shared by the golden and fuzz tests: the golden directory and a per-type dispatch.

#![allow(dead_code)] // each test binary uses a part

use std::path::PathBuf;

use serde_json::Value;
use wmr_ros2::msgs::{
    DiagnosticArray, Float64MultiArray, Imu, JointState, Odometry, RosMessage, TwistStamped,
};
use wmr_ros2::CdrError;

/// `protocol/ros2/golden/`.
pub fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("golden")
}

/// `values.json`: `{"messages": {name: {"type": ..., "value": ...}}}`.
pub fn golden_values() -> Value {
    let path = golden_dir().join("values.json");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).expect("values.json is JSON")
}

/// The golden messages as (name, ROS type, value).
pub fn golden_messages() -> Vec<(String, String, Value)> {
    let v = golden_values();
    let msgs = v["messages"].as_object().expect("messages object");
    msgs.iter()
        .map(|(name, m)| {
            (
                name.clone(),
                m["type"].as_str().expect("type").to_owned(),
                m["value"].clone(),
            )
        })
        .collect()
}

fn encode_as<M: RosMessage + serde::de::DeserializeOwned>(value: &Value) -> Vec<u8> {
    let m: M = serde_json::from_value(value.clone())
        .unwrap_or_else(|e| panic!("{} value does not fit the Rust struct: {e}", M::TYPE_NAME));
    m.to_cdr()
}

fn decode_as<M: RosMessage + serde::Serialize>(payload: &[u8]) -> Result<Value, CdrError> {
    M::from_cdr(payload).map(|m| serde_json::to_value(m).expect("serialisable"))
}

macro_rules! dispatch {
    ($ty:expr, $f:ident, $arg:expr) => {
        match $ty {
            "geometry_msgs/msg/TwistStamped" => $f::<TwistStamped>($arg),
            "sensor_msgs/msg/Imu" => $f::<Imu>($arg),
            "sensor_msgs/msg/JointState" => $f::<JointState>($arg),
            "nav_msgs/msg/Odometry" => $f::<Odometry>($arg),
            "std_msgs/msg/Float64MultiArray" => $f::<Float64MultiArray>($arg),
            "diagnostic_msgs/msg/DiagnosticArray" => $f::<DiagnosticArray>($arg),
            other => panic!("no Rust message for golden type {other}"),
        }
    };
}

/// Rust's encoding of a JSON value of ROS type `ty`.
pub fn encode(ty: &str, value: &Value) -> Vec<u8> {
    dispatch!(ty, encode_as, value)
}

/// Rust's decoding of a payload of ROS type `ty`, as JSON.
pub fn decode(ty: &str, payload: &[u8]) -> Result<Value, CdrError> {
    dispatch!(ty, decode_as, payload)
}

/// Every ROS type with a Rust message.
pub const TYPES: &[&str] = &[
    "geometry_msgs/msg/TwistStamped",
    "sensor_msgs/msg/Imu",
    "sensor_msgs/msg/JointState",
    "nav_msgs/msg/Odometry",
    "std_msgs/msg/Float64MultiArray",
    "diagnostic_msgs/msg/DiagnosticArray",
];
