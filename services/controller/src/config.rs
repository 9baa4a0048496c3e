//! Configuration of the controller service, read from one TOML file.
//!
//! `[service]` holds what the service itself does (robots, rates, watchdog, checkpoints),
//! `[limits]` the physical ranges inputs are checked against, and `[controller]` the control
//! law (`wmr_control::ControllerConfig`: robot geometry, gains, FWNN size and rates, torque
//! limit). `services/controller/config/default.toml` is the documented default.

use std::path::{Path, PathBuf};
use wmr_params::Params;

use serde::{Deserialize, Serialize};
use wmr_control::ControllerConfig;
use wmr_protocol::Limits;

/// What the service itself does: the robots it serves, its rates, the sensor watchdog, the
/// handling of references and the FWNN checkpoints.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(default, deny_unknown_fields)]
pub struct ServiceSettings {
    /// Robot ids served by this process.
    #[param(default = vec!["r1".to_string()])]
    pub robots: Vec<String>,
    /// Nominal control period [s] (the base's sensor period).
    #[param(default = 0.001, unit = "s", range = "[1e-5, 0.1]")]
    pub control_period_s: f64,
    /// Sensor watchdog: safe-stop after this many control periods without a sample [1].
    #[param(default = 5, unit = "1", range = "[1, inf)")]
    pub watchdog_periods: u32,
    /// A reference older than this is stale [s, sensor clock].
    #[param(default = 0.1, unit = "s", range = "(0, inf)")]
    pub reference_stale_s: f64,
    /// At start, wait at most this long for the first reference before taking sensor samples
    /// [s, wall clock] (a restarted controller then resumes with the planner's window).
    #[param(default = 0.5, unit = "s", range = "[0, 10]")]
    pub reference_wait_s: f64,
    /// A stale reference's speed is ramped to zero over this time [s].
    #[param(default = 0.5, unit = "s", range = "(0, inf)")]
    pub reference_ramp_s: f64,
    /// Publish the status every this many accepted sensor samples (and on mode changes) [1].
    #[param(default = 20, unit = "1", range = "[1, inf)")]
    pub status_every: u32,
    /// Directory of FWNN checkpoints (`<robot>.fwnn.json`); empty disables checkpoints.
    #[param(default = PathBuf::new())]
    pub checkpoint_dir: PathBuf,
    /// Checkpoint period [s, wall clock]; a checkpoint is also written at shutdown.
    #[param(default = 1.0, unit = "s", range = "(0, inf)")]
    pub checkpoint_period_s: f64,
    /// A sensor sample that waited longer than this beyond the fastest arrival (a backlog
    /// after the controller was frozen) is dropped unanswered [s]; 0 disables the check.
    /// Judged only for a base whose clock runs at wall-clock rate (`sample_age.rs`).
    #[param(default = 0.02, unit = "s", range = "[0, 10]")]
    pub max_sample_age_s: f64,
    /// A reference stamped further than this ahead of the robot's clock is refused [s]
    /// (at least the planner's horizon).
    #[param(default = 2.0, unit = "s", range = "(0, inf)")]
    pub reference_max_lead_s: f64,
    /// References accepted per accepted sensor sample at most, over a burst of
    /// `reference_burst` [1]: the budget follows the robot's own clock (a lockstep simulator
    /// ten times faster than real time gets ten times the references a second); beyond it,
    /// references are dropped before taking the robot's lock (counted, logged rate-limited).
    #[param(default = 4.0, unit = "1", range = "(0, inf)")]
    pub references_per_sample: f64,
    /// Burst size of the reference rate limit (a planner's first horizon comes at once) [1].
    #[param(default = 8192, unit = "1", range = "[1, inf)")]
    pub reference_burst: u32,
    /// Config queries answered per second at most (burst of 10) [1/s].
    #[param(default = 20.0, unit = "1/s", range = "(0, inf)")]
    pub query_rate_max: f64,
    /// The watchdog thread woke this much later than due: the process was frozen or
    /// starved; counted and logged [s].
    #[param(default = 0.05, unit = "s", range = "(0, inf)")]
    pub stall_s: f64,
    /// Real-time options (`SCHED_FIFO`, `mlockall`, CPU affinity; `wmr_link::realtime`),
    /// applied to every thread once the service runs; off by default. The watchdog thread
    /// runs one priority above (at 10 when the priority is 0).
    #[param(section)]
    pub realtime: wmr_link::realtime::Realtime,
}

/// The controller service's configuration: one TOML file, `[service]`, `[limits]`,
/// `[controller]` and `[ros2]`.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(default, deny_unknown_fields)]
pub struct ServiceConfig {
    /// `[service]`.
    #[param(section)]
    pub service: ServiceSettings,
    /// `[limits]`.
    #[param(section)]
    pub limits: Limits,
    /// `[controller]`.
    #[param(section)]
    pub controller: ControllerConfig,
    /// `[ros2]`: the ROS 2 profile (off by default).
    #[param(section)]
    pub ros2: crate::ros2::Ros2Settings,
}

/// Why a configuration was refused.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Read {
        /// File.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The TOML did not parse or has unknown keys.
    #[error("{path}: {message}")]
    Parse {
        /// File.
        path: PathBuf,
        /// What toml said.
        message: String,
    },
    /// A value is outside what the service accepts.
    #[error("invalid configuration: {0}")]
    Invalid(String),
}

impl ServiceConfig {
    /// Reads and checks a configuration file. Besides the values' ranges, the file must give
    /// the base's actuator torque limit (`controller.torque_limit`: there is no default a
    /// robot could be driven with by accident) and must not give `controller.dt` (the
    /// controller's nominal period is `service.control_period_s`).
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text).map_err(|e| match e {
            ConfigError::Parse { message, .. } => ConfigError::Parse {
                path: path.to_path_buf(),
                message,
            },
            ConfigError::Invalid(m) => ConfigError::Invalid(format!("{}: {m}", path.display())),
            other => other,
        })
    }

    /// Parses and checks a configuration file's text (see [`ServiceConfig::load`]).
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let parse = |message: String| ConfigError::Parse {
            path: PathBuf::new(),
            message,
        };
        let table: toml::Table = toml::from_str(text).map_err(|e| parse(e.to_string()))?;
        let controller = table.get("controller").and_then(|v| v.as_table());
        if let Some(c) = controller {
            wmr_control::config::reject_period_key(c, "service.control_period_s")
                .map_err(|e| ConfigError::Invalid(e.to_string()))?;
        }
        let has_limit = controller.is_some_and(|c| c.contains_key("torque_limit"));
        let mut config: ServiceConfig = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| parse(e.to_string()))?;
        config.controller.dt = config.service.control_period_s;
        config.validate()?;
        if !has_limit {
            return Err(ConfigError::Invalid(
                "controller.torque_limit is missing: set the base's actuator torque limit per \
                 wheel [N·m] in [controller] (the service does not start without it)"
                    .into(),
            ));
        }
        Ok(config)
    }

    /// Checks every declared range, then what ranges cannot say: robot ids, the ROS 2
    /// profile's names, the controller's relations.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.check_ranges("")
            .map_err(|e| ConfigError::Invalid(e.to_string()))?;
        let s = &self.service;
        self.ros2
            .check(&s.robots, self.controller.mode)
            .map_err(ConfigError::Invalid)?;
        if s.robots.is_empty() {
            return Err(ConfigError::Invalid("service.robots is empty".into()));
        }
        for r in &s.robots {
            wmr_protocol::keys::check_robot_id(r)
                .map_err(|e| ConfigError::Invalid(e.to_string()))?;
        }
        let mut sorted = s.robots.clone();
        sorted.sort();
        sorted.dedup();
        if sorted.len() != s.robots.len() {
            return Err(ConfigError::Invalid("service.robots has duplicates".into()));
        }
        if self.controller.dt != s.control_period_s {
            return Err(ConfigError::Invalid(format!(
                "controller period {} s differs from service.control_period_s = {} s",
                self.controller.dt, s.control_period_s
            )));
        }
        self.controller
            .check_relations()
            .map_err(|e| ConfigError::Invalid(format!("controller: {e}")))
    }

    /// Sensor watchdog time [s].
    pub fn watchdog_s(&self) -> f64 {
        self.service.control_period_s * self.service.watchdog_periods as f64
    }
}
