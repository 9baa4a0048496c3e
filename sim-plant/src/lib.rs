//! Simulated differential-drive robot with wheel slip (paper section V, corrected), its
//! sensors, scenarios, the closed-loop evaluation and its metrics.
//!
//! - [`plant`]: wheel-space dynamics M̄ η̇ + C̄ η + τ_d = τ, RK4, torque held per period;
//! - [`sensors`]: encoders, IMU yaw rate, pose, ground speed with rate/noise/bias, seeded;
//! - [`scenario`]: TOML scenarios (reference, slip schedule, sensors, limits, controller overrides);
//! - [`report`]: the result table printed by `wmr-eval` and `wmr-plant`;
//! - [`sim`]: [`Simulation`] (`sample` / `apply` / `record_slip_estimate` / `summary`) and
//!   [`run_closed_loop`].

// Units are written in brackets in doc comments ([m], [rad/s]); they are not intra-doc links.
#![allow(rustdoc::broken_intra_doc_links)]

pub mod plant;
pub mod report;
pub mod scenario;
pub mod sensors;
pub mod sim;

pub use scenario::{Scenario, ScenarioError};
pub use sim::{run_closed_loop, EvalSummary, Simulation};
