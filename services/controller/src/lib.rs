//! wmr-slip controller service: a long-lived process on the robot computer that serves one or
//! more robots over Zenoh.
//!
//! - [`config`]: the service's TOML configuration;
//! - [`robot`]: one robot's control loop, bytes in → bytes out, no I/O;
//! - [`reference`]: holding and ramping down a stale reference;
//! - [`sample_age`]: backlog detection (samples that waited while the controller was frozen);
//! - [`log_budget`]: rate-limited logging on every path a peer can trigger;
//! - [`rate_limit`]: token buckets for references and config queries;
//! - [`checkpoint`]: FWNN weights saved and restored across restarts;
//! - [`server`]: the Zenoh declarations, watchdog, checkpoint tasks and graceful shutdown;
//! - [`ros2`]: the ROS 2 profile (`[ros2]`): a ROS 2 robot's topics joined to its loop.

pub mod cadence;
pub mod checkpoint;
pub mod config;
pub mod log_budget;
pub mod rate_limit;
pub mod reference;
pub mod robot;
pub mod ros2;
pub mod sample_age;
pub mod server;
pub mod wire;
