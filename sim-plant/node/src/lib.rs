//! `wmr-plant`: the simulated robot as a separate process that speaks exactly what a real
//! base speaks over Zenoh: sensor samples out, torque commands in (and, being a simulator,
//! the truth). It plans nothing and judges nothing: `wmr-planner` publishes the reference
//! and `wmr-loop` evaluates the run from the trace this node writes.
//!
//! - [`binding`]: which controller the base takes commands from;
//! - [`link`]: the plant's Zenoh endpoints (publishers, validated torque subscriber);
//! - [`wire`]: simulator signals as wire messages;
//! - [`lockstep`]: deterministic stepping, one step per answered sensor sample;
//! - [`realtime`]: wall-clock stepping with a bounded zero-order hold;
//! - [`stats`]: round-trip and timing statistics of the loop;
//! - [`report`]: the end-of-run report.

pub mod binding;
pub mod link;
pub mod lockstep;
pub mod realtime;
pub mod report;
pub mod stats;
pub mod wire;
