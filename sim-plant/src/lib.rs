//! Simulated differential-drive robot with wheel slip (paper section V, corrected) and its
//! sensors: the plant system of the diagram. It depends only on the model crate; the
//! `wmr-plant` node puts it on the wire.
//!
//! Two plant models: the paper's scheduled slip (slip ratios prescribed, [`plant`]) and a
//! traction model in which slip emerges from tyre forces on a floor map ([`traction`],
//! [`tyre`], [`floor`]; `docs/traction-model.md`). A scenario with `[plant.floor]` runs the
//! traction model.
//!
//! - [`plant`]: wheel-space dynamics M̄ η̇ + C̄ η + τ_d = τ, RK4, torque held per period;
//! - [`traction`]: rigid chassis + two tyres + caster + wheel spin, ROS2 (L-stable);
//! - [`tyre`]: magic formula, normalised combined slip, `[plant.tyre]`;
//! - [`floor`]: μ everywhere and rectangular patches, `[plant.floor]`;
//! - [`payload`]: mass added at a time, `[plant.payload]` (both models);
//! - [`sensors`]: encoders, IMU yaw rate, pose, ground speed with rate/noise/bias, seeded;
//! - [`actuator`]: torque limit and the torque report, `[plant.actuator]`;
//! - [`base`]: what the base takes, torques or wheel speeds through its own PI loop,
//!   `[plant.base]`;
//! - [`link`]: loss bursts, timestamp jitter and latency of the samples, `[plant.link]`;
//! - [`wheels`]: the wheels' true rolling radii, `[plant.wheels]`;
//! - [`spec`]: the `[plant]` table of a scenario (robot, initial state, slip schedule or
//!   floor and tyre, payload, disturbance, sensors, actuator, link, wheels, period,
//!   duration);
//! - [`sim`]: [`Simulation`] (`sample` → measurement, what reaches the controller, truth;
//!   `apply` torque);
//! - [`trace`]: the plant's record of a run (CSV).

// Units are written in brackets in doc comments ([m], [rad/s]); they are not intra-doc links.
#![allow(rustdoc::broken_intra_doc_links)]

pub mod actuator;
pub mod base;
pub mod floor;
pub mod link;
pub mod payload;
pub mod plant;
pub mod sensors;
pub mod sim;
pub mod slip_timeline;
pub mod spec;
pub mod trace;
pub mod traction;
pub mod tyre;
pub mod wheels;

pub use sim::{PlantStep, Simulation, Truth};
pub use spec::{PlantSpec, SpecError};
pub use trace::{Trace, TraceRow};
