//! Controller configuration: every gain, read by serde from TOML, with the working 1 kHz gain
//! set as [`Default`].

use crate::asmc::AsmcConfig;
use crate::estimator::EstimatorConfig;
use crate::fwnn::FwnnConfig;
use crate::kinematic::KinematicConfig;
use crate::observer::ObserverConfig;
use crate::robust::RobustConfig;
use crate::sample_clock::ClockConfig;
use crate::time_scale::TimeScaleConfig;
use crate::traction::TractionConfig;
use crate::velocity_output::{OutputMode, VelocityConfig};
use serde::{Deserialize, Serialize};
use std::str::FromStr;
use wmr_model::RobotParams;
use wmr_params::Params;

/// Error in a controller configuration or learned-weight file.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum ConfigError {
    /// The TOML did not parse into a config.
    #[error("config parse error: {0}")]
    Parse(String),
    /// A value is out of range.
    #[error("invalid config: {0}")]
    Invalid(String),
    /// Learned weights do not fit this controller.
    #[error("learned weights do not match: {0}")]
    Shape(String),
    /// Unknown controller name.
    #[error("unknown controller kind {0:?} (expected fwnn-smo, fwnn, asmc or asmc-smo)")]
    UnknownKind(String),
}

/// The slip estimate the dynamic loop runs on: one of the two independent choices a
/// controller is made of.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ObserverKind {
    /// The paper's sliding-mode slip observer: the loop acts on η̂ (eq 15–19).
    Smo,
    /// No estimation: η̂ = ω, the encoder speed (the paper's "direct control").
    None,
}

/// The dynamic loop's control law: the other independent choice.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LawKind {
    /// FWNN feedforward with the H∞ robust law (eq 38–43, 51).
    FwnnHinf,
    /// Adaptive sliding-mode control, the paper's comparison.
    Asmc,
}

/// Which controller runs: a preset of an observer and a law. The paper's three are
/// [`ControllerKind::PAPER`]; `asmc-smo` is the fourth combination (the paper's baseline law
/// on the slip observer).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// The paper's full controller: SMO slip observer + FWNN + H∞ law.
    #[default]
    FwnnSmo,
    /// The same without the observer (η̂ = ω): the paper's "direct control without estimation".
    Fwnn,
    /// Adaptive sliding-mode control, the paper's comparison (no observer).
    Asmc,
    /// Adaptive sliding-mode control on the slip observer (not in the paper).
    AsmcSmo,
}

impl ControllerKind {
    /// Every kind, in `--compare` order.
    pub const ALL: [ControllerKind; 4] = [
        ControllerKind::FwnnSmo,
        ControllerKind::Fwnn,
        ControllerKind::Asmc,
        ControllerKind::AsmcSmo,
    ];
    /// The paper's three controllers (its figures and the demo compare these).
    pub const PAPER: [ControllerKind; 3] = [
        ControllerKind::FwnnSmo,
        ControllerKind::Fwnn,
        ControllerKind::Asmc,
    ];
    /// The kebab-case name.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::FwnnSmo => "fwnn-smo",
            ControllerKind::Fwnn => "fwnn",
            ControllerKind::Asmc => "asmc",
            ControllerKind::AsmcSmo => "asmc-smo",
        }
    }
    /// Its observer.
    pub fn observer(self) -> ObserverKind {
        match self {
            ControllerKind::FwnnSmo | ControllerKind::AsmcSmo => ObserverKind::Smo,
            ControllerKind::Fwnn | ControllerKind::Asmc => ObserverKind::None,
        }
    }
    /// Its law.
    pub fn law(self) -> LawKind {
        match self {
            ControllerKind::FwnnSmo | ControllerKind::Fwnn => LawKind::FwnnHinf,
            ControllerKind::Asmc | ControllerKind::AsmcSmo => LawKind::Asmc,
        }
    }
    /// True for kinds that run the slip observer.
    pub fn has_observer(self) -> bool {
        self.observer() == ObserverKind::Smo
    }
}

impl FromStr for ControllerKind {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| ConfigError::UnknownKind(s.to_string()))
    }
}

impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The control law (docs/control.md explains every gain; docs/architecture.md the stages).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Params)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerConfig {
    /// Which controller, an observer and a law: `"fwnn-smo"` (the paper's), `"fwnn"` (no
    /// observer), `"asmc"` (the paper's comparison), `"asmc-smo"` (ASMC on the observer).
    #[param(default = ControllerKind::FwnnSmo)]
    pub kind: ControllerKind,
    /// What the controller outputs: `"torque"`, wheel torques on `wmr/<robot>/torque` (the
    /// paper's dynamic loop), or `"velocity"`, wheel speeds on `wmr/<robot>/wheel_speed` for a
    /// base with its own wheel-speed loop (most ROS 2 bases; `[controller.velocity]`).
    #[param(default = OutputMode::Torque)]
    pub mode: OutputMode,
    /// The velocity output's law and caps (used in mode `velocity`).
    #[param(section)]
    pub velocity: VelocityConfig,
    /// Nominal control period dt [s]: the base's sample period (first step, the sample clock's
    /// schedule). Not a configuration key: the service sets it from
    /// `service.control_period_s`, a scenario from `plant.dt_s` — one source of truth.
    #[serde(skip)]
    #[param(skip, default = 1e-3)]
    pub dt: f64,
    /// Sample clock: the interval each step integrates over, from the samples' stamps.
    #[param(section)]
    pub clock: ClockConfig,
    /// Encoder scale [s_l, s_r] [1]: each encoder speed is multiplied by it before use
    /// (effective rolling radius / `robot.r`; `wmr-calibrate` measures it).
    #[param(default = [1.0, 1.0], unit = "1", range = "[0.5, 2]")]
    pub encoder_scale: [f64; 2],
    /// Robot model the controller assumes.
    #[param(section)]
    pub robot: RobotParams,
    /// Kinematic auxiliary controller (eq 30).
    #[param(section)]
    pub kinematic: KinematicConfig,
    /// Slip observer (eq 15–19).
    #[param(section)]
    pub observer: ObserverConfig,
    /// FWNN (eq 38–43, 52).
    #[param(section)]
    pub fwnn: FwnnConfig,
    /// H∞ law and surface (eq 36, 51).
    #[param(section)]
    pub robust: RobustConfig,
    /// ASMC baseline.
    #[param(section)]
    pub asmc: AsmcConfig,
    /// State estimation.
    #[param(section)]
    pub estimator: EstimatorConfig,
    /// Traction control (slip kept below the tyre's peak).
    #[param(section)]
    pub traction: TractionConfig,
    /// Reference time scaling while traction-limited.
    #[param(section)]
    pub time_scale: TimeScaleConfig,
    /// Per-wheel torque limit |τ_k| ≤ torque_limit [N·m]. Always set: there is no unlimited
    /// torque (3 N·m is twice the paper robot's traction limit on a dry floor).
    #[param(default = 3.0, unit = "N·m", range = "(0, inf)")]
    pub torque_limit: f64,
    /// Largest discrete loop gain G·dt/I of the dynamic loop's feedback (G [N·m/(rad/s)] its
    /// slope on s: 1/(2χ²) + Kπ/(2φ_s), or ASMC's k_d + K̂π/(2φ); I the inertia it acts on: a
    /// wheel that lost grip, I_w, for the encoder-fed laws; the chassis, λ_min(M̄), for the
    /// observer-fed one) [1]; both slopes are scaled down to it at the measured dt (the
    /// switching amplitude is kept). Stable below 2, no sign-alternating mode below 1.
    #[param(default = 1.2, unit = "1", range = "(0, inf)")]
    pub loop_gain_max: f64,
    /// The observer-fed loop's crossover G/λ_min(M̄) is kept at k_layer / observer_loop_ratio
    /// or below [1] (0: no such bound): measured on the traction model, a crossover near the
    /// observer's layer (400 s⁻¹) and the tyre's slip compliance made a 40 Hz limit cycle.
    #[param(default = 2.0, unit = "1", range = "[0, inf)")]
    pub observer_loop_ratio: f64,
    /// Torque ramps in linearly over this time after a start or reset [s] (0: no ramp).
    #[param(default = 0.2, unit = "s", range = "[0, inf)")]
    pub soft_start_s: f64,
    /// Bound of the side-slip angle β the kinematic loop compensates [rad].
    #[param(default = 0.3, unit = "rad", range = "[0, inf)")]
    pub max_side_slip: f64,
    /// Commanded speed limit [m/s] on |v_c| and every wheel's ground speed; none if absent.
    #[param(default = None, unit = "m/s", range = "(0, inf)")]
    pub speed_limit: Option<f64>,
    /// Largest dt [s] accepted from sample times (longer gaps are clipped to it).
    #[param(default = 0.02, unit = "s", range = "(0, inf)")]
    pub dt_max: f64,
    /// Oldest checkpoint [s of sample time] whose slip estimate and integral state are still
    /// used as a warm-start prior after `Controller::load_learned` (learned weights and ASMC
    /// gains are restored at any age). 0 disables the priors.
    #[param(default = 1.0, unit = "s", range = "[0, inf)")]
    pub warm_start_max_age_s: f64,
}

/// A controller table must not set `dt`: the nominal period has one source of truth, named by
/// `source` in the error (`service.control_period_s`, `plant.dt_s`).
pub fn reject_period_key(controller: &toml::Table, source: &str) -> Result<(), ConfigError> {
    if controller.contains_key("dt") {
        return Err(ConfigError::Invalid(format!(
            "`dt` is not a controller key: the nominal period is {source} (one source of truth)"
        )));
    }
    Ok(())
}

impl ControllerConfig {
    /// Parse (missing fields take their defaults; unknown fields are an error) and validate.
    pub fn from_toml_str(s: &str) -> Result<Self, ConfigError> {
        let table: toml::Table =
            toml::from_str(s).map_err(|e| ConfigError::Parse(e.to_string()))?;
        reject_period_key(&table, "the caller's nominal period")?;
        let c: Self = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| ConfigError::Parse(e.to_string()))?;
        c.validate()?;
        Ok(c)
    }

    /// Checks every declared range and what ranges cannot say.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.check_ranges("")
            .map_err(|e| ConfigError::Invalid(e.to_string()))?;
        self.check_relations()
    }

    /// What the declared ranges cannot say: the nominal period (not a key) is plausible, the
    /// robot model can be accelerated, the FWNN's dilation box is not empty.
    pub fn check_relations(&self) -> Result<(), ConfigError> {
        if !(self.dt.is_finite() && (1e-5..=0.1).contains(&self.dt)) {
            return Err(ConfigError::Invalid(format!(
                "the nominal period must be in [10 µs, 100 ms], got {} s",
                self.dt
            )));
        }
        if !self.robot.is_valid() {
            return Err(ConfigError::Invalid(
                "robot parameters not physical: the wheel-space inertia M̄ is not positive \
                 definite"
                    .into(),
            ));
        }
        self.fwnn.check_relations().map_err(ConfigError::Invalid)
    }
}
