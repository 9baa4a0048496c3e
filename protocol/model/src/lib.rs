//! The model every system of wmr-slip shares, and nothing else: the robot's parameters and
//! wheel-space matrices, its kinematics, the tracking error, the slip ratio, and the signal types that flow
//! between the systems of the diagram (plant → controller: [`Measurement`]; planner →
//! controller: [`Reference`]).
//!
//! Plant, planner and controller each depend on this crate and on no other system, so that
//! none of them imports another (Drake's diagram: systems joined only by declared ports).
//! Wheel order is always `[left, right]`; units in brackets in doc comments.

// Units are written in brackets in doc comments ([m], [rad/s]); they are not intra-doc links.
#![allow(rustdoc::broken_intra_doc_links)]

pub mod kinematics;
pub mod params;
pub mod signals;
pub mod slip;

pub use kinematics::{tracking_error, wrap_angle, TrackingError};
pub use params::RobotParams;
pub use signals::{measured, Measurement, Reference};
pub use slip::{eta_of_slip, slip_ratio};
