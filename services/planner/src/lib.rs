//! The planner system: a reference trajectory as a function of the robot's clock, and the
//! rule for publishing it ahead of that clock.
//!
//! - [`path`]: the paths (arc, line, figure eight, lemniscate, waypoint spline) with their speeds
//!   and accelerations (`docs/paths.md`);
//! - [`planner`]: [`PlannerSpec`] (the `[planner]` table of a scenario) and [`Planner`], which
//!   turns robot time into [`wmr_model::Reference`]s on a fixed grid, published a horizon
//!   ahead so that the controller always holds the reference of the sample it steps;
//! - [`wire`]: a reference as the protocol's `ReferenceSample`;
//! - the `wmr-planner` binary puts a planner on the wire (see its module doc).

// Units are written in brackets in doc comments ([m], [rad/s]); they are not intra-doc links.
#![allow(rustdoc::broken_intra_doc_links)]

pub mod path;
pub mod planner;
pub mod wire;

pub use path::Path;
pub use planner::{Planner, PlannerSpec, SpecError, Start};
