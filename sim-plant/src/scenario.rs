//! Scenario files (`sim-plant/scenarios/*.toml`): robot, initial state, reference, slip
//! schedule, disturbance, sensors, actuator limits and controller overrides.

use crate::sensors::SensorSpec;
use serde::{Deserialize, Serialize};
use std::path::Path;
use wmr_control::{ControllerConfig, ControllerKind, RobotParams};

/// Error loading or running a scenario.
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
    /// A value is out of range.
    #[error("invalid scenario: {0}")]
    Invalid(String),
    /// The controller overrides do not make a valid controller config.
    #[error("controller overrides: {0}")]
    Controller(#[from] wmr_control::ConfigError),
}

/// Initial plant state; η = [(v − b w)/r, (v + b w)/r].
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct InitialState {
    /// x [m].
    pub x: f64,
    /// y [m].
    pub y: f64,
    /// θ [rad].
    pub theta: f64,
    /// Ground speed v [m/s].
    pub v: f64,
    /// Yaw rate w [rad/s].
    pub w: f64,
}

/// Reference trajectory (the simulator acts as the planner).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Reference {
    /// Constant v, w from (x0, y0, θ0): a circle (or a line for w = 0). The paper's circle
    /// x = cos t, y = sin t is x0 = 1, y0 = 0, θ0 = π/2, v = w = 1.
    Arc {
        /// Start x [m].
        x0: f64,
        /// Start y [m].
        y0: f64,
        /// Start heading [rad].
        theta0: f64,
        /// Linear speed v_r [m/s].
        v: f64,
        /// Angular speed w_r [rad/s].
        w: f64,
    },
    /// Figure eight x = cx + A sin(Ω t), y = cy + (A/2) sin(2Ω t): speed and curvature vary
    /// all the time (v between AΩ/√2·… and AΩ√2), so M̄ η̇_d and C̄ η_d are never constant.
    FigureEight {
        /// Centre x [m].
        cx: f64,
        /// Centre y [m].
        cy: f64,
        /// Amplitude A [m].
        amplitude: f64,
        /// Angular rate Ω [rad/s].
        omega: f64,
    },
}

impl Default for Reference {
    fn default() -> Self {
        Reference::Arc {
            x0: 1.0,
            y0: 0.0,
            theta0: std::f64::consts::FRAC_PI_2,
            v: 1.0,
            w: 1.0,
        }
    }
}

impl Reference {
    /// (x_r, y_r, θ_r, v_r, w_r, v̇_r, ẇ_r) at time t [s].
    pub fn at(&self, t: f64) -> [f64; 7] {
        match *self {
            Reference::Arc {
                x0,
                y0,
                theta0,
                v,
                w,
            } => {
                let th = theta0 + w * t;
                let (x, y) = if w.abs() > 1e-12 {
                    (
                        x0 + v / w * (th.sin() - theta0.sin()),
                        y0 - v / w * (th.cos() - theta0.cos()),
                    )
                } else {
                    (x0 + v * t * theta0.cos(), y0 + v * t * theta0.sin())
                };
                [x, y, th, v, w, 0.0, 0.0]
            }
            Reference::FigureEight {
                cx,
                cy,
                amplitude: a,
                omega: om,
            } => {
                let (s1, c1) = (om * t).sin_cos();
                let (s2, c2) = (2.0 * om * t).sin_cos();
                let (xd, yd) = (a * om * c1, a * om * c2);
                let (xdd, ydd) = (-a * om * om * s1, -2.0 * a * om * om * s2);
                let (xddd, yddd) = (-a * om.powi(3) * c1, -4.0 * a * om.powi(3) * c2);
                let d = xd * xd + yd * yd;
                let v = d.sqrt();
                let n = xd * ydd - yd * xdd;
                let w = n / d;
                let v_dot = (xd * xdd + yd * ydd) / v;
                let n_dot = xd * yddd - yd * xddd;
                let d_dot = 2.0 * (xd * xdd + yd * ydd);
                let w_dot = (n_dot * d - n * d_dot) / (d * d);
                [
                    cx + a * s1,
                    cy + 0.5 * a * s2,
                    yd.atan2(xd),
                    v,
                    w,
                    v_dot,
                    w_dot,
                ]
            }
        }
    }
}

/// One slip segment on one wheel: `value` on from_s ≤ t < to_s, or a linear ramp from `value`
/// to `to_value` over the segment. Overlapping segments add.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SlipSegment {
    /// Start [s].
    pub from_s: f64,
    /// End [s] (exclusive).
    pub to_s: f64,
    /// Slip ratio at the start [1].
    pub value: f64,
    /// Slip ratio at the end, for a ramp [1].
    #[serde(default)]
    pub to_value: Option<f64>,
}

/// Per-wheel slip schedules.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct SlipSchedule {
    /// Left wheel.
    pub left: Vec<SlipSegment>,
    /// Right wheel.
    pub right: Vec<SlipSegment>,
}

impl SlipSchedule {
    fn wheel(segs: &[SlipSegment], t: f64) -> f64 {
        let mut i = 0.0;
        for s in segs {
            if t >= s.from_s && t < s.to_s {
                i += match s.to_value {
                    Some(e) => s.value + (e - s.value) * (t - s.from_s) / (s.to_s - s.from_s),
                    None => s.value,
                };
            }
        }
        i.clamp(0.0, 0.95)
    }
    /// [i_l, i_r] at t [s].
    pub fn at(&self, t: f64) -> [f64; 2] {
        [Self::wheel(&self.left, t), Self::wheel(&self.right, t)]
    }
    /// Times [s] where either wheel's slip changes (segment boundaries), sorted.
    pub fn change_times(&self) -> Vec<f64> {
        let mut v: Vec<f64> = self
            .left
            .iter()
            .chain(self.right.iter())
            .flat_map(|s| [s.from_s, s.to_s])
            .collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v
    }
}

/// External disturbance τ_d = [A_l sin(f t), A_r cos(f t)] [N·m].
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct Disturbance {
    /// [A_l, A_r] [N·m].
    pub amplitude: [f64; 2],
    /// Angular frequency f [rad/s].
    pub frequency: f64,
}

impl Default for Disturbance {
    fn default() -> Self {
        Self {
            amplitude: [0.1, 0.1],
            frequency: 1.0,
        }
    }
}

impl Disturbance {
    /// τ_d(t) [N·m].
    pub fn at(&self, t: f64) -> [f64; 2] {
        [
            self.amplitude[0] * (self.frequency * t).sin(),
            self.amplitude[1] * (self.frequency * t).cos(),
        ]
    }
}

/// Actuator limits of the plant.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct Actuator {
    /// Per-wheel torque saturation |τ| ≤ torque_limit [N·m]; none if absent.
    pub torque_limit: Option<f64>,
}

/// A scenario.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// Name (defaults to the file stem).
    pub name: String,
    /// Free text.
    pub description: String,
    /// Duration [s].
    pub duration_s: f64,
    /// Control period, torque held over it [s].
    pub dt_s: f64,
    /// RK4 steps per control period.
    pub plant_substeps: u32,
    /// Errors are evaluated from this time on [s].
    pub eval_from_s: f64,
    /// RNG seed of the sensor noise.
    pub seed: u64,
    /// Plant robot parameters (the paper's robot by default).
    pub robot: RobotParams,
    /// Plant robot parameters from a TOML file (relative to the scenario), overrides `robot`.
    pub robot_file: Option<String>,
    /// Initial state.
    pub initial: InitialState,
    /// Reference trajectory.
    pub reference: Reference,
    /// Slip schedule.
    pub slip: SlipSchedule,
    /// Disturbance torque.
    pub disturbance: Disturbance,
    /// Sensors.
    pub sensors: SensorSpec,
    /// Actuator limits.
    pub actuator: Actuator,
    /// Overrides merged into the default `ControllerConfig` (same keys, any subset).
    pub controller: toml::Table,
    #[serde(skip)]
    resolved: Option<ControllerConfig>,
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            name: String::new(),
            description: String::new(),
            duration_s: 20.0,
            dt_s: 1e-3,
            plant_substeps: 1,
            eval_from_s: 2.0,
            seed: 1,
            robot: RobotParams::default(),
            robot_file: None,
            initial: InitialState {
                x: 1.0,
                y: 0.0,
                theta: std::f64::consts::FRAC_PI_2,
                v: 1.0,
                w: 1.0,
            },
            reference: Reference::default(),
            slip: SlipSchedule::default(),
            disturbance: Disturbance::default(),
            sensors: SensorSpec::default(),
            actuator: Actuator::default(),
            controller: toml::Table::new(),
            resolved: None,
        }
    }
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
        let io = |e| ScenarioError::Io {
            path: path.display().to_string(),
            source: e,
        };
        let text = std::fs::read_to_string(path).map_err(io)?;
        let mut s = Self::from_toml_str(&text, path.parent())?;
        if s.name.is_empty() {
            s.name = path
                .file_stem()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
        }
        Ok(s)
    }

    /// Parse a scenario; `dir` resolves `robot_file`.
    pub fn from_toml_str(text: &str, dir: Option<&Path>) -> Result<Scenario, ScenarioError> {
        let mut s: Scenario =
            toml::from_str(text).map_err(|e| ScenarioError::Parse(e.to_string()))?;
        if let Some(f) = &s.robot_file {
            let p = dir.map(|d| d.join(f)).unwrap_or_else(|| f.into());
            let t = std::fs::read_to_string(&p).map_err(|e| ScenarioError::Io {
                path: p.display().to_string(),
                source: e,
            })?;
            s.robot = toml::from_str(&t)
                .map_err(|e| ScenarioError::Parse(format!("{}: {e}", p.display())))?;
        }
        s.finish()?;
        Ok(s)
    }

    /// Merge more controller overrides (a TOML fragment such as `fwnn.rules = 3`).
    pub fn with_controller_overrides(mut self, fragment: &str) -> Result<Scenario, ScenarioError> {
        let t: toml::Table =
            toml::from_str(fragment).map_err(|e| ScenarioError::Parse(e.to_string()))?;
        let mut c = std::mem::take(&mut self.controller);
        merge(&mut c, &t);
        self.controller = c;
        self.finish()?;
        Ok(self)
    }

    fn finish(&mut self) -> Result<(), ScenarioError> {
        let bad = |m: &str| Err(ScenarioError::Invalid(m.to_string()));
        if !(self.dt_s.is_finite() && self.dt_s > 0.0 && self.dt_s <= 0.1) {
            return bad("dt_s must be in (0, 0.1]");
        }
        if !(self.duration_s.is_finite()
            && self.duration_s > 0.0
            && self.duration_s / self.dt_s < 1e8)
        {
            return bad("duration_s must be > 0 and < 1e8 steps");
        }
        if self.plant_substeps == 0 || self.plant_substeps > 1000 {
            return bad("plant_substeps must be in 1..=1000");
        }
        if !self.robot.is_valid() {
            return bad("robot parameters not physical");
        }
        if !self.eval_from_s.is_finite() || self.eval_from_s < 0.0 {
            return bad("eval_from_s must be ≥ 0");
        }
        for seg in self.slip.left.iter().chain(self.slip.right.iter()) {
            let vals_ok = (0.0..0.95).contains(&seg.value)
                && seg.to_value.is_none_or(|v| (0.0..0.95).contains(&v));
            if !(seg.from_s.is_finite() && seg.to_s > seg.from_s && vals_ok) {
                return bad("slip segments need from_s < to_s and 0 ≤ value < 0.95");
            }
        }
        self.sensors.validate().map_err(ScenarioError::Invalid)?;
        if let Some(t) = self.actuator.torque_limit {
            if !(t.is_finite() && t > 0.0) {
                return bad("actuator.torque_limit must be > 0");
            }
        }
        let base = toml::Value::try_from(ControllerConfig::default())
            .map_err(|e| ScenarioError::Parse(e.to_string()))?;
        let mut table = match base {
            toml::Value::Table(t) => t,
            _ => return bad("internal: config is not a table"),
        };
        merge(&mut table, &self.controller);
        let mut cfg: ControllerConfig = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| ScenarioError::Parse(format!("controller: {e}")))?;
        if !self.controller.contains_key("dt") {
            cfg.dt = self.dt_s;
        }
        cfg.validate()?;
        self.resolved = Some(cfg);
        Ok(())
    }

    /// The controller configuration a run of this scenario uses for `kind`.
    pub fn controller_config(&self, kind: ControllerKind) -> ControllerConfig {
        let mut c = self.resolved.clone().unwrap_or_else(|| ControllerConfig {
            dt: self.dt_s,
            ..ControllerConfig::default()
        });
        c.kind = kind;
        c
    }

    /// Number of control steps.
    pub fn steps(&self) -> u64 {
        (self.duration_s / self.dt_s).round() as u64
    }
}
