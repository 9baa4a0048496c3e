//! Scenario files: one closed loop as a diagram of three systems, each configured by its
//! own table — `[plant]` (`wmr_sim::PlantSpec`), `[planner]` (`wmr_planner::PlannerSpec`) and
//! `[controller]` (overrides of the controller service's `[controller]` table, any subset of
//! `wmr_control::ControllerConfig`) — plus the evaluation settings at the top level.
//!
//! The controller's nominal period is the plant's sample period (`plant.dt_s`): one source of
//! truth, so the two cannot disagree. The planner's grid defaults to the same period.

use serde::{Deserialize, Serialize};
use std::path::Path;
use wmr_control::{ControllerConfig, ControllerKind, OutputMode, VelocityLaw};
use wmr_planner::PlannerSpec;
use wmr_sim::spec::BaseKind;
use wmr_sim::PlantSpec;

/// The three ways of driving the base that `docs/control.md` compares (`wmr-eval --output`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Output {
    /// Torque base, the controller's torques (the paper's dynamic loop).
    Torque,
    /// Velocity base, the controller's slip-compensated wheel speeds.
    Velocity,
    /// Velocity base, `diff_drive_controller`'s open-loop wheel speeds from the reference
    /// twist (no feedback, no slip compensation).
    OpenLoop,
}

impl Output {
    /// Its name (`torque`, `velocity`, `open-loop`).
    pub fn name(self) -> &'static str {
        match self {
            Output::Torque => "torque",
            Output::Velocity => "velocity",
            Output::OpenLoop => "open-loop",
        }
    }

    /// The controller overrides (TOML) that select it.
    pub fn controller_overrides(self) -> &'static str {
        match self {
            Output::Torque => "mode = \"torque\"",
            Output::Velocity => "mode = \"velocity\"\nvelocity.law = \"compensated\"",
            Output::OpenLoop => "mode = \"velocity\"\nvelocity.law = \"open-loop\"",
        }
    }

    /// The plant's base kind it needs.
    pub fn base(self) -> BaseKind {
        match self {
            Output::Torque => BaseKind::Torque,
            Output::Velocity | Output::OpenLoop => BaseKind::Velocity,
        }
    }
}

/// Error loading a scenario.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// File could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// TOML did not parse.
    #[error("scenario parse error: {0}")]
    Parse(String),
    /// The plant table is invalid.
    #[error(transparent)]
    Plant(#[from] wmr_sim::SpecError),
    /// The planner table is invalid.
    #[error(transparent)]
    Planner(#[from] wmr_planner::SpecError),
    /// The controller overrides do not make a valid controller config.
    #[error("controller overrides: {0}")]
    Controller(#[from] wmr_control::ConfigError),
    /// A value is out of range.
    #[error("invalid scenario: {0}")]
    Invalid(String),
}

/// A scenario file as written.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
#[serde(default, deny_unknown_fields)]
struct ScenarioFile {
    name: String,
    description: String,
    eval_from_s: Option<f64>,
    plant: PlantSpec,
    planner: toml::Table,
    controller: toml::Table,
}

/// A loaded, validated scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    /// Name (the file stem unless the file sets `name`).
    pub name: String,
    /// Free text.
    pub description: String,
    /// Errors are evaluated from this time on [s].
    pub eval_from_s: f64,
    /// The plant.
    pub plant: PlantSpec,
    /// The planner (its grid period defaults to the plant's period).
    pub planner: PlannerSpec,
    /// Overrides merged into the default `ControllerConfig` (same keys, any subset).
    pub controller_overrides: toml::Table,
    controller: ControllerConfig,
}

fn merge(base: &mut toml::Table, over: &toml::Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

impl Scenario {
    /// Load a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Io {
            path: path.display().to_string(),
            source: e,
        })?;
        let mut s = Self::from_toml_str(&text, path.parent())?;
        if s.name.is_empty() {
            s.name = path
                .file_stem()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
        }
        Ok(s)
    }

    /// Parse a scenario; `dir` resolves the plant's `robot_file`.
    pub fn from_toml_str(text: &str, dir: Option<&Path>) -> Result<Scenario, ScenarioError> {
        let doc: toml::Table =
            toml::from_str(text).map_err(|e| ScenarioError::Parse(e.to_string()))?;
        let f: ScenarioFile = toml::Value::Table(doc.clone())
            .try_into()
            .map_err(|e: toml::de::Error| ScenarioError::Parse(e.to_string()))?;
        let mut plant = f.plant;
        plant.resolve(dir)?;
        let planner = PlannerSpec::from_scenario(&doc)?;
        let eval_from_s = f.eval_from_s.unwrap_or(2.0);
        if !eval_from_s.is_finite() || eval_from_s < 0.0 {
            return Err(ScenarioError::Invalid("eval_from_s must be ≥ 0".into()));
        }
        let mut s = Scenario {
            name: f.name,
            description: f.description,
            eval_from_s,
            plant,
            planner,
            controller_overrides: f.controller,
            controller: ControllerConfig::default(),
        };
        s.resolve_controller()?;
        Ok(s)
    }

    /// The same scenario driven as `output`: the controller's `mode` (and `velocity.law`)
    /// and the plant's base kind set to match (the base's other `[plant.base]` values kept).
    pub fn with_output(mut self, output: Output) -> Result<Scenario, ScenarioError> {
        let mut base = self.plant.base_spec();
        base.kind = output.base();
        self.plant.base = base;
        self.plant.validate()?;
        self.with_controller_overrides(output.controller_overrides())
    }

    /// How this scenario drives the base.
    pub fn output(&self) -> Output {
        match (self.controller.mode, self.controller.velocity.law) {
            (OutputMode::Torque, _) => Output::Torque,
            (OutputMode::Velocity, VelocityLaw::Compensated) => Output::Velocity,
            (OutputMode::Velocity, VelocityLaw::OpenLoop) => Output::OpenLoop,
        }
    }

    /// Merge more controller overrides (a TOML fragment such as `fwnn.rules = 3`).
    pub fn with_controller_overrides(mut self, fragment: &str) -> Result<Scenario, ScenarioError> {
        let t: toml::Table =
            toml::from_str(fragment).map_err(|e| ScenarioError::Parse(e.to_string()))?;
        merge(&mut self.controller_overrides, &t);
        self.resolve_controller()?;
        Ok(self)
    }

    fn resolve_controller(&mut self) -> Result<(), ScenarioError> {
        if self.controller_overrides.contains_key("dt") {
            return Err(ScenarioError::Invalid(
                "[controller] dt is the plant's period: set plant.dt_s instead".into(),
            ));
        }
        let base = toml::Value::try_from(ControllerConfig::default())
            .map_err(|e| ScenarioError::Parse(e.to_string()))?;
        let toml::Value::Table(mut table) = base else {
            return Err(ScenarioError::Invalid(
                "internal: config is not a table".into(),
            ));
        };
        merge(&mut table, &self.controller_overrides);
        let mut cfg: ControllerConfig = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| ScenarioError::Parse(format!("controller: {e}")))?;
        cfg.dt = self.plant.dt_s;
        cfg.validate()?;
        let velocity_base = self.plant.base_spec().kind == BaseKind::Velocity;
        if velocity_base != (cfg.mode == OutputMode::Velocity) {
            return Err(ScenarioError::Invalid(format!(
                "controller mode {:?} does not drive a base of kind {:?}: set [controller] mode \
                 and [plant.base] kind together (wmr-eval --output does)",
                cfg.mode.name(),
                self.plant.base_spec().kind
            )));
        }
        self.controller = cfg;
        Ok(())
    }

    /// The controller configuration a run of this scenario uses for `kind`.
    pub fn controller_config(&self, kind: ControllerKind) -> ControllerConfig {
        let mut c = self.controller.clone();
        c.kind = kind;
        c
    }
}
