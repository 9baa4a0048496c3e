//! wmr-slip controller service: a long-lived process on the robot computer that serves one or
//! more robots over Zenoh.
//!
//! - [`config`]: the service's TOML configuration;
//! - [`robot`]: one robot's control loop, bytes in → bytes out, no I/O;
//! - [`reference`]: holding and ramping down a stale reference;
//! - [`checkpoint`]: FWNN weights saved and restored across restarts;
//! - [`server`]: the Zenoh declarations, watchdog, checkpoint tasks and graceful shutdown.

pub mod cadence;
pub mod checkpoint;
pub mod config;
pub mod reference;
pub mod robot;
pub mod server;
pub mod wire;
