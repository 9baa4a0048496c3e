//! wmr-slip controller service: a long-lived process on the robot computer that serves one or
//! more robots over Zenoh.
//!
//! - [`config`]: the service's TOML configuration;
//! - [`robot`]: one robot's control loop, typed messages in and out, no I/O;
//! - [`base`]: the seam to a kind of base (the wmr wire protocol, the ROS 2 profile): its
//!   payloads to the loop's messages and back;
//! - [`reference`]: holding and ramping down a stale reference;
//! - [`sample_age`]: backlog detection (samples that waited while the controller was frozen);
//! - [`log_budget`]: rate-limited logging on every path a peer can trigger;
//! - [`rate_limit`]: token buckets for references and config queries;
//! - [`checkpoint`]: FWNN weights saved and restored across restarts;
//! - [`server`]: the Zenoh declarations, checkpoint tasks and graceful shutdown;
//! - [`served`]: one served robot on Zenoh (its lock, publishers, rate limits, callbacks);
//! - [`watchdog`]: the thread that stops every robot on time when its samples stop;
//! - [`ros2`]: the ROS 2 profile (`[ros2]`) as a kind of base;
//! - [`wire`]: wire messages to the control core's signal types.

pub mod base;
pub mod cadence;
pub mod checkpoint;
pub mod config;
pub mod log_budget;
pub mod rate_limit;
pub mod reference;
pub mod robot;
pub mod ros2;
pub mod sample_age;
pub mod served;
pub mod server;
pub mod watchdog;
pub mod wire;
