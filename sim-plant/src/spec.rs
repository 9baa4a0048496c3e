//! What the simulated plant is: the `[plant]` table of a scenario file (robot, initial state,
//! slip schedule, disturbance, sensors, actuator limits and torque report, the link to the
//! controller, the wheels' true radii, duration and period).
//!
//! The fault tables (`[plant.link]`, `[plant.wheels]`, `actuator.report_torque`, a sinusoid
//! on a slip segment) default to "no fault": a scenario without them runs exactly as before
//! (`docs/sim-faults.md`).
//!
//! A scenario file (`sim-plant/scenarios/*.toml`) describes a whole diagram: `[plant]` here,
//! `[planner]` for `wmr-planner` and `[controller]` overrides for the controller service; each
//! system reads only its own table (the closed-loop crate `wmr-loop` reads all three).

pub use crate::actuator::Actuator;
pub use crate::base::{BaseKind, BaseSpec};
use crate::floor::Floor;
use crate::link::LinkSpec;
use crate::payload::Payload;
use crate::sensors::SensorSpec;
use crate::tyre::TyreParams;
use crate::wheels::WheelSpec;
use serde::{Deserialize, Serialize};
use std::path::Path;
use wmr_model::RobotParams;

/// Error loading a plant description.
#[derive(Debug, thiserror::Error)]
pub enum SpecError {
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

/// One slip segment on one wheel: `value` on from_s ≤ t < to_s, or a linear ramp from `value`
/// to `to_value` over the segment, plus an optional sinusoid A·sin(2π(t − from_s)/T).
/// Overlapping segments add; the sum is clamped to [0, 0.95].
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
    /// Amplitude A of a sinusoid added on the segment [1] (needs `sine_period_s`).
    #[serde(default)]
    pub sine_amplitude: Option<f64>,
    /// Period T of that sinusoid [s] (needs `sine_amplitude`).
    #[serde(default)]
    pub sine_period_s: Option<f64>,
}

impl SlipSegment {
    /// This segment's slip at t [s] (0 outside from_s ≤ t < to_s), before the clamp [1].
    pub fn at(&self, t: f64) -> f64 {
        if !(t >= self.from_s && t < self.to_s) {
            return 0.0;
        }
        let base = match self.to_value {
            Some(e) => {
                self.value + (e - self.value) * (t - self.from_s) / (self.to_s - self.from_s)
            }
            None => self.value,
        };
        match (self.sine_amplitude, self.sine_period_s) {
            (Some(a), Some(p)) => base + a * (std::f64::consts::TAU * (t - self.from_s) / p).sin(),
            _ => base,
        }
    }

    /// Check the values: from_s < to_s, value and to_value in [0, 0.95), and either no
    /// sinusoid or both |A| ≤ 0.95 and T > 0.
    pub fn validate(&self) -> Result<(), String> {
        let vals_ok = (0.0..0.95).contains(&self.value)
            && self.to_value.is_none_or(|v| (0.0..0.95).contains(&v));
        if !(self.from_s.is_finite() && self.to_s > self.from_s && vals_ok) {
            return Err("slip segments need from_s < to_s and 0 ≤ value < 0.95".into());
        }
        match (self.sine_amplitude, self.sine_period_s) {
            (None, None) => Ok(()),
            (Some(a), Some(p)) => {
                if !(a.is_finite() && a.abs() <= 0.95) {
                    return Err(format!(
                        "slip segment sine_amplitude must be finite with |A| ≤ 0.95, got {a}"
                    ));
                }
                if !(p.is_finite() && p > 0.0) {
                    return Err(format!("slip segment sine_period_s must be > 0 s, got {p}"));
                }
                Ok(())
            }
            _ => {
                Err("slip segment: sine_amplitude and sine_period_s must be given together".into())
            }
        }
    }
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
                i += s.at(t);
            }
        }
        i.clamp(0.0, 0.95)
    }
    /// [i_l, i_r] at t [s]: the sum of the segments covering t, clamped to [0, 0.95] (a scan
    /// of every segment: the definition; the simulation looks it up in a
    /// [`crate::slip_timeline::SlipTimeline`], which gives the same bits faster).
    pub fn at(&self, t: f64) -> [f64; 2] {
        [Self::wheel(&self.left, t), Self::wheel(&self.right, t)]
    }
    /// Times [s] where either wheel's slip steps (segment boundaries), sorted. A sinusoid or
    /// a ramp changes it continuously and adds no time here.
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
    /// dτ_d/dt at t [N·m/s].
    pub fn rate(&self, t: f64) -> [f64; 2] {
        let f = self.frequency;
        [
            self.amplitude[0] * f * (f * t).cos(),
            -self.amplitude[1] * f * (f * t).sin(),
        ]
    }
}

/// The simulated plant of one run.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct PlantSpec {
    /// Duration [s].
    pub duration_s: f64,
    /// Sample period of the base: sensor sample and torque hold [s].
    pub dt_s: f64,
    /// Integration steps per period: RK4 steps of the scheduled model; the traction model
    /// takes at least `traction::MIN_SUBSTEPS` (4) ROS2 steps.
    pub plant_substeps: u32,
    /// RNG seed of the sensor noise (stream 0), the link (streams 1, 2) and the torque
    /// report (stream 3).
    pub seed: u64,
    /// Plant robot parameters (the paper's robot by default).
    pub robot: RobotParams,
    /// Plant robot parameters from a TOML file (relative to the scenario), overrides `robot`.
    pub robot_file: Option<String>,
    /// Initial state.
    pub initial: InitialState,
    /// Slip schedule (scheduled-slip model only).
    pub slip: SlipSchedule,
    /// Floor map: its presence selects the traction model.
    pub floor: Option<Floor>,
    /// Tyre parameters of the traction model (default [`TyreParams::default`]).
    pub tyre: Option<TyreParams>,
    /// A payload added during the run (both models).
    pub payload: Option<Payload>,
    /// The robot file's `[tyre]` table, if it has one (set by `resolve`).
    #[serde(skip)]
    pub robot_file_tyre: Option<TyreParams>,
    /// Disturbance torque.
    pub disturbance: Disturbance,
    /// Sensors.
    pub sensors: SensorSpec,
    /// Actuator limits and torque report.
    pub actuator: Actuator,
    /// The command the base takes: torques, or wheel speeds through its own PI loop
    /// (`[plant.base]`; the robot file's `[base]` table if the scenario has none).
    pub base: BaseSpec,
    /// The robot file's `[base]` table, if it has one (set by `resolve`).
    #[serde(skip)]
    pub robot_file_base: Option<BaseSpec>,
    /// What the wire does to the sensor samples (default: nothing).
    pub link: LinkSpec,
    /// The wheels' true rolling radii (default: the nominal r).
    pub wheels: WheelSpec,
}

impl Default for PlantSpec {
    fn default() -> Self {
        Self {
            duration_s: 20.0,
            dt_s: 1e-3,
            plant_substeps: 1,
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
            slip: SlipSchedule::default(),
            floor: None,
            tyre: None,
            payload: None,
            robot_file_tyre: None,
            disturbance: Disturbance::default(),
            sensors: SensorSpec::default(),
            actuator: Actuator::default(),
            base: BaseSpec::default(),
            robot_file_base: None,
            link: LinkSpec::default(),
            wheels: WheelSpec::default(),
        }
    }
}

/// The part of a scenario file the plant reads: its name and `[plant]`.
#[derive(Deserialize)]
struct ScenarioPlantView {
    #[serde(default)]
    name: String,
    #[serde(default)]
    plant: PlantSpec,
}

impl PlantSpec {
    /// The `[plant]` table of a scenario file, with the scenario's name (the file stem unless
    /// the file sets `name`). Other tables are left to the other systems.
    pub fn load_scenario(path: &Path) -> Result<(String, PlantSpec), SpecError> {
        let text = std::fs::read_to_string(path).map_err(|e| SpecError::Io {
            path: path.display().to_string(),
            source: e,
        })?;
        let view: ScenarioPlantView =
            toml::from_str(&text).map_err(|e| SpecError::Parse(e.to_string()))?;
        let mut spec = view.plant;
        spec.resolve(path.parent())?;
        let name = if view.name.is_empty() {
            path.file_stem()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default()
        } else {
            view.name
        };
        Ok((name, spec))
    }

    /// Load `robot_file` (relative to `dir`; its optional `[tyre]` table is the traction
    /// model's tyre unless the scenario has `[plant.tyre]`: both is an error) and validate
    /// every value.
    pub fn resolve(&mut self, dir: Option<&Path>) -> Result<(), SpecError> {
        if let Some(f) = &self.robot_file {
            let p = dir.map(|d| d.join(f)).unwrap_or_else(|| f.into());
            let t = std::fs::read_to_string(&p).map_err(|e| SpecError::Io {
                path: p.display().to_string(),
                source: e,
            })?;
            let parse = |e: toml::de::Error| SpecError::Parse(format!("{}: {e}", p.display()));
            let mut table: toml::Table = toml::from_str(&t).map_err(parse)?;
            self.robot_file_tyre = match table.remove("tyre") {
                Some(v) => Some(v.try_into().map_err(parse)?),
                None => None,
            };
            self.robot_file_base = match table.remove("base") {
                Some(v) => Some(v.try_into().map_err(parse)?),
                None => None,
            };
            self.robot = toml::Value::Table(table).try_into().map_err(parse)?;
        }
        self.validate()
    }

    /// The base in use: `[plant.base]` if the scenario sets anything in it, else the robot
    /// file's `[base]`, else the defaults (a torque base).
    pub fn base_spec(&self) -> BaseSpec {
        if self.base == BaseSpec::default() {
            self.robot_file_base.unwrap_or(self.base)
        } else {
            self.base
        }
    }

    /// True if the plant runs the traction model (it has a floor).
    pub fn is_traction(&self) -> bool {
        self.floor.is_some()
    }

    /// The traction model's tyre: `[plant.tyre]`, else the robot file's `[tyre]`, else the
    /// defaults.
    pub fn tyre_params(&self) -> TyreParams {
        self.tyre.or(self.robot_file_tyre).unwrap_or_default()
    }

    /// Check every value (called by `resolve`).
    pub fn validate(&self) -> Result<(), SpecError> {
        let bad = |m: &str| Err(SpecError::Invalid(m.to_string()));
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
        for seg in self.slip.left.iter().chain(self.slip.right.iter()) {
            seg.validate().map_err(SpecError::Invalid)?;
        }
        self.sensors.validate().map_err(SpecError::Invalid)?;
        if self.tyre.is_some() && self.robot_file_tyre.is_some() {
            return bad("tyre parameters both in [plant.tyre] and in the robot file's [tyre]");
        }
        if let Some(floor) = &self.floor {
            if !(self.slip.left.is_empty() && self.slip.right.is_empty()) {
                return bad(
                    "[plant.floor] and a [plant.slip] schedule exclude each other: with a floor \
                     slip emerges from the traction model",
                );
            }
            floor.validate().map_err(SpecError::Invalid)?;
            let ty = self.tyre_params();
            ty.validate().map_err(SpecError::Invalid)?;
            let mut robot = self.robot;
            if let Some(p) = &self.payload {
                robot = p.loaded(&robot);
            }
            for r in [self.robot, robot] {
                if r.m_c * r.d / r.mass() >= ty.caster_x || r.d < 0.0 {
                    return bad("tyre.caster_x must lie ahead of the centre of mass (d ≥ 0)");
                }
            }
        }
        if let Some(p) = &self.payload {
            p.validate().map_err(SpecError::Invalid)?;
        }
        self.actuator.validate().map_err(SpecError::Invalid)?;
        self.base_spec()
            .validate(&self.robot, self.dt_s, self.floor.is_some())
            .map_err(SpecError::Invalid)?;
        self.link.validate(self.dt_s).map_err(SpecError::Invalid)?;
        self.wheels.validate().map_err(SpecError::Invalid)?;
        Ok(())
    }

    /// Number of periods of the run.
    pub fn steps(&self) -> u64 {
        (self.duration_s / self.dt_s).round() as u64
    }

    /// The period [ns].
    pub fn dt_ns(&self) -> u64 {
        (self.dt_s * 1e9).round() as u64
    }
}
