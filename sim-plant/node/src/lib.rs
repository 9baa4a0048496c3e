//! `wmr-plant`: the simulated robot as a separate process that speaks exactly what a real
//! base speaks over Zenoh.
//!
//! - [`link`]: the plant's Zenoh endpoints (publishers, torque and slip subscribers);
//! - [`lockstep`]: deterministic stepping, one step per answered sensor sample;
//! - [`realtime`]: wall-clock stepping at the scenario rate with zero-order hold;
//! - [`stats`]: round-trip and timing statistics of the loop;
//! - [`report`]: the result table and JSON summary.

pub mod link;
pub mod lockstep;
pub mod realtime;
pub mod report;
pub mod stats;
