//! Control core of wmr-slip (pure Rust, no I/O): the controller of Zhu et al.'s paper
//! (sliding-mode slip observer, kinematic auxiliary controller, FWNN with H∞ robust law) and
//! the baselines it is compared with, for a differential-drive robot under wheel slip.
//!
//! Wheel order is always `[left, right]`. See `docs/control.md` for the derivation and every
//! correction made to the paper's equations.

// Units are written in brackets in doc comments ([m], [rad/s]); they are not intra-doc links.
#![allow(rustdoc::broken_intra_doc_links)]

pub mod actuator;
pub mod asmc;
pub mod calibration;
pub mod checkpoint;
pub mod config;
pub mod controller;
pub mod discrete;
pub mod dynamic_loop;
pub mod encoder_scale;
pub mod estimator;
pub mod flags;
pub mod fwnn;
pub mod kinematic;
pub mod law;
pub mod learned_bounds;
pub mod observer;
pub mod output;
pub mod robust;
pub mod sample_clock;
pub mod slip_stage;
pub mod time_scale;
pub mod traction;
pub mod velocity_output;
pub mod velocity_stage;

pub use calibration::{Calibration, CalibrationConfig, CalibrationError, Calibrator};
pub use config::{ConfigError, ControllerConfig, ControllerKind, LawKind, ObserverKind};
pub use controller::{ControlOutput, Controller, FwnnWeights, Learned};
pub use velocity_output::{OutputMode, VelocityConfig, VelocityLaw};
pub use wmr_model::{Measurement, Reference, RobotParams};
