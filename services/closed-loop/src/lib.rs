//! The closed loop of wmr-slip: the systems (plant, planner, controller) joined into one
//! diagram, and everything that needs all of them.
//!
//! - [`scenario`]: scenario files = `[plant]` + `[planner]` + `[controller]` overrides;
//! - [`run`]: the diagram in one process (`wmr-eval`);
//! - [`evaluate`]: the evaluator (errors, slip-estimate error, torque) and its CSV;
//! - [`report`]: the one result table every binary prints;
//! - [`procs`]: real child processes (the binaries, guarded so none outlives its test),
//!   endpoints, and service configurations for runs across processes;
//! - [`remote`]: judging a run across processes from the plant's trace and the wire;
//! - [`sweep`]: evaluation campaigns (grid / Monte-Carlo sweeps, shards, merge);
//! - binaries: `wmr-eval`, `wmr-demo` (controller + planner + plant as processes over Zenoh),
//!   `wmr-latency` (the loop's round trip against raw Zenoh).

// Units are written in brackets in doc comments ([m], [rad/s]); they are not intra-doc links.
#![allow(rustdoc::broken_intra_doc_links)]

pub mod across;
pub mod calibrate;
pub mod cross_track;
pub mod evaluate;
pub mod procs;
pub mod remote;
pub mod report;
pub mod run;
pub mod scenario;
pub mod sweep;

pub use evaluate::{EvalSummary, Evaluator};
pub use run::run_closed_loop;
pub use scenario::{Output, Scenario, ScenarioError};
