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

/// Every parameter of a controller.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerConfig {
    /// Which controller.
    pub kind: ControllerKind,
    /// What the controller outputs: wheel torques (`torque`, the paper's dynamic loop) or
    /// slip-compensated wheel speeds for a base with its own wheel-speed loop (`velocity`,
    /// `crate::velocity_output`).
    pub mode: OutputMode,
    /// The velocity output's law and caps (used in mode `velocity`).
    pub velocity: VelocityConfig,
    /// Nominal control period dt [s]: the base's sample period (first step, the sample clock's
    /// schedule). Not a configuration key: the service sets it from
    /// `service.control_period_s`, a scenario from `plant.dt_s` — one source of truth.
    #[serde(skip)]
    pub dt: f64,
    /// Sample clock: the interval each step integrates over, from the samples' stamps.
    pub clock: ClockConfig,
    /// Encoder scale [s_l, s_r] [1]: each encoder speed is multiplied by it before use
    /// (effective rolling radius / `robot.r`; `wmr-calibrate` measures it).
    pub encoder_scale: [f64; 2],
    /// Robot model the controller assumes.
    pub robot: RobotParams,
    /// Kinematic auxiliary controller (eq 30).
    pub kinematic: KinematicConfig,
    /// Slip observer (eq 15–19).
    pub observer: ObserverConfig,
    /// FWNN (eq 38–43, 52).
    pub fwnn: FwnnConfig,
    /// H∞ law and surface (eq 36, 51).
    pub robust: RobustConfig,
    /// ASMC baseline.
    pub asmc: AsmcConfig,
    /// State estimation.
    pub estimator: EstimatorConfig,
    /// Traction control (slip kept below the tyre's peak).
    pub traction: TractionConfig,
    /// Reference time scaling while traction-limited.
    pub time_scale: TimeScaleConfig,
    /// Per-wheel torque limit |τ_k| ≤ torque_limit [N·m]. Always set: there is no unlimited
    /// torque (3 N·m is twice the paper robot's traction limit on a dry floor).
    pub torque_limit: f64,
    /// Largest discrete loop gain G·dt/I of the dynamic loop's feedback (G [N·m/(rad/s)] its
    /// slope on s: 1/(2χ²) + Kπ/(2φ_s), or ASMC's k_d + K̂π/(2φ); I the inertia it acts on: a
    /// wheel that lost grip, I_w, for the encoder-fed laws; the chassis, λ_min(M̄), for the
    /// observer-fed one) [1]; both slopes are scaled down to it at the measured dt (the
    /// switching amplitude is kept). Stable below 2, no sign-alternating mode below 1.
    pub loop_gain_max: f64,
    /// The observer-fed loop's crossover G/λ_min(M̄) is kept at k_layer / observer_loop_ratio
    /// or below [1] (0: no such bound): measured on the traction model, a crossover near the
    /// observer's layer (400 s⁻¹) and the tyre's slip compliance made a 40 Hz limit cycle.
    pub observer_loop_ratio: f64,
    /// Torque ramps in linearly over this time after a start or reset [s] (0: no ramp).
    pub soft_start_s: f64,
    /// Bound of the side-slip angle β the kinematic loop compensates [rad].
    pub max_side_slip: f64,
    /// Commanded speed limit [m/s] on |v_c| and every wheel's ground speed; none if absent.
    pub speed_limit: Option<f64>,
    /// Largest dt [s] accepted from sample times (longer gaps are clipped to it).
    pub dt_max: f64,
    /// Oldest checkpoint [s of sample time] whose slip estimate and integral state are still
    /// used as a warm-start prior after `Controller::load_learned` (learned weights and ASMC
    /// gains are restored at any age). 0 disables the priors.
    pub warm_start_max_age_s: f64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            kind: ControllerKind::FwnnSmo,
            mode: OutputMode::Torque,
            velocity: VelocityConfig::default(),
            dt: 1e-3,
            clock: ClockConfig::default(),
            encoder_scale: [1.0, 1.0],
            robot: RobotParams::default(),
            kinematic: KinematicConfig::default(),
            observer: ObserverConfig::default(),
            fwnn: FwnnConfig::default(),
            robust: RobustConfig::default(),
            asmc: AsmcConfig::default(),
            estimator: EstimatorConfig::default(),
            traction: TractionConfig::default(),
            time_scale: TimeScaleConfig::default(),
            torque_limit: 3.0,
            loop_gain_max: 1.2,
            observer_loop_ratio: 2.0,
            soft_start_s: 0.2,
            max_side_slip: 0.3,
            speed_limit: None,
            dt_max: 0.02,
            warm_start_max_age_s: 1.0,
        }
    }
}

fn pos(name: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::Invalid(format!(
            "{name} must be finite and > 0, got {v}"
        )))
    }
}
fn nonneg(name: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::Invalid(format!(
            "{name} must be finite and ≥ 0, got {v}"
        )))
    }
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

    /// Check every value's range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(self.dt.is_finite() && (1e-5..=0.1).contains(&self.dt)) {
            return Err(ConfigError::Invalid(format!(
                "the nominal period must be in [10 µs, 100 ms], got {} s",
                self.dt
            )));
        }
        self.clock.validate().map_err(ConfigError::Invalid)?;
        if !self
            .encoder_scale
            .iter()
            .all(|s| s.is_finite() && (0.5..=2.0).contains(s))
        {
            return Err(ConfigError::Invalid(format!(
                "encoder_scale must be in [0.5, 2], got {:?}",
                self.encoder_scale
            )));
        }
        pos("dt_max", self.dt_max)?;
        nonneg("warm_start_max_age_s", self.warm_start_max_age_s)?;
        if !self.robot.is_valid() {
            return Err(ConfigError::Invalid("robot parameters not physical".into()));
        }
        let k = &self.kinematic;
        nonneg("kinematic.k1", k.k1)?;
        nonneg("kinematic.k2", k.k2)?;
        nonneg("kinematic.k3", k.k3)?;
        nonneg("kinematic.max_dv", k.max_dv)?;
        nonneg("kinematic.max_dw", k.max_dw)?;
        let o = &self.observer;
        nonneg("observer.l_lin", o.l_lin)?;
        pos("observer.l0", o.l0)?;
        pos("observer.kappa", o.kappa)?;
        pos("observer.k_layer", o.k_layer)?;
        pos("observer.omega_tau_s", o.omega_tau_s)?;
        nonneg("observer.omega_min", o.omega_min)?;
        if !(o.i_max.is_finite() && (0.0..1.0).contains(&o.i_max)) {
            return Err(ConfigError::Invalid(
                "observer.i_max must be in [0, 1)".into(),
            ));
        }
        nonneg("observer.report_tau_s", o.report_tau_s)?;
        nonneg("observer.guard_rel", o.guard_rel)?;
        nonneg("observer.guard_abs", o.guard_abs)?;
        self.fwnn.validate().map_err(ConfigError::Invalid)?;
        let r = &self.robust;
        pos("robust.chi", r.chi)?;
        nonneg("robust.k", r.k)?;
        pos("robust.phi_s", r.phi_s)?;
        nonneg("robust.n", r.n)?;
        nonneg("robust.lambda", r.lambda)?;
        pos("robust.e_i_max", r.e_i_max)?;
        let a = &self.asmc;
        nonneg("asmc.k_d", a.k_d)?;
        nonneg("asmc.k0", a.k0)?;
        nonneg("asmc.gamma", a.gamma)?;
        nonneg("asmc.k_max", a.k_max)?;
        nonneg("asmc.leakage", a.leakage)?;
        pos("asmc.phi", a.phi)?;
        let e = &self.estimator;
        nonneg("estimator.k_theta", e.k_theta)?;
        nonneg("estimator.k_pos", e.k_pos)?;
        nonneg("estimator.k_v", e.k_v)?;
        pos("torque_limit", self.torque_limit)?;
        pos("loop_gain_max", self.loop_gain_max)?;
        nonneg("observer_loop_ratio", self.observer_loop_ratio)?;
        nonneg("soft_start_s", self.soft_start_s)?;
        nonneg("max_side_slip", self.max_side_slip)?;
        nonneg("estimator.k_lat", e.k_lat)?;
        nonneg("estimator.rate_tau_s", e.rate_tau_s)?;
        if !e.ground_speed_bias.is_finite() || e.ground_speed_bias.abs() > 1.0 {
            return Err(ConfigError::Invalid(
                "estimator.ground_speed_bias must be finite, |b| ≤ 1 m/s".into(),
            ));
        }
        nonneg("estimator.v_lat_max", e.v_lat_max)?;
        let t = &self.traction;
        if !(t.peak_slip.is_finite() && t.peak_slip > 0.0 && t.peak_slip < 1.0) {
            return Err(ConfigError::Invalid(
                "traction.peak_slip must be in (0, 1)".into(),
            ));
        }
        nonneg("traction.omega_margin", t.omega_margin)?;
        pos("traction.wheel_tau_s", t.wheel_tau_s)?;
        pos("traction.dob_tau_s", t.dob_tau_s)?;
        let ts = &self.time_scale;
        pos("time_scale.slow_rate", ts.slow_rate)?;
        pos("time_scale.recover_rate", ts.recover_rate)?;
        nonneg("time_scale.catch_up", ts.catch_up)?;
        pos("time_scale.catch_up_span_s", ts.catch_up_span_s)?;
        nonneg("time_scale.max_delay_s", ts.max_delay_s)?;
        if let Some(v) = self.speed_limit {
            pos("speed_limit", v)?;
        }
        self.velocity.validate().map_err(ConfigError::Invalid)?;
        Ok(())
    }
}
