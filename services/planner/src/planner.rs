//! The planner on the robot's clock: which reference to publish, for which time, and when.
//!
//! References lie on a fixed grid t_k = origin + k·period of the robot's clock (the `t_ns` of
//! its sensor samples); reference k carries `seq = k`. The planner keeps them published up to
//! `horizon_s` (1 s) ahead of the newest robot time it has seen (the binary learns it from
//! the controller's 50 Hz status), so the controller always holds the reference for the
//! sample it is stepping: on a base whose samples lie on the same grid (our
//! simulator), it uses exactly the reference a one-process run uses, and a run across
//! processes stays bit-identical to `wmr-eval`.
//!
//! The origin is robot time 0 (`start = "clock-zero"`, for simulators whose clock starts at
//! 0) or the first sample the planner sees (`start = "first-sample"`, for a real base whose
//! clock is e.g. time since boot: the path starts one horizon after that sample).

use crate::path::Path;
use serde::{Deserialize, Serialize};
use wmr_model::Reference;

/// Error in a planner description.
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
    #[error("planner parse error: {0}")]
    Parse(String),
    /// A value is out of range.
    #[error("invalid planner: {0}")]
    Invalid(String),
}

/// Where path time 0 lies on the robot's clock.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum Start {
    /// Path time 0 is robot time 0 (a simulator).
    #[default]
    ClockZero,
    /// Path time 0 is one horizon after the first sensor sample seen (a real base).
    FirstSample,
}

/// The `[planner]` table of a scenario (not `Copy`: its path may own a waypoint table).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerSpec {
    /// The path.
    pub path: Path,
    /// Grid period of the published references [s] (the base's sample period gives the
    /// controller an exact reference at every sample).
    pub period_s: f64,
    /// How far ahead of the newest robot time references are kept published [s].
    pub horizon_s: f64,
    /// Where path time 0 lies.
    pub start: Start,
}

impl Default for PlannerSpec {
    fn default() -> Self {
        PlannerSpec {
            path: Path::default(),
            period_s: 1e-3,
            horizon_s: 1.0,
            start: Start::ClockZero,
        }
    }
}

impl PlannerSpec {
    /// The `[planner]` table of a scenario file (other tables are left to other systems).
    pub fn load_scenario(path: &std::path::Path) -> Result<PlannerSpec, SpecError> {
        let text = std::fs::read_to_string(path).map_err(|e| SpecError::Io {
            path: path.display().to_string(),
            source: e,
        })?;
        let doc: toml::Table =
            toml::from_str(&text).map_err(|e| SpecError::Parse(e.to_string()))?;
        Self::from_scenario(&doc)
    }

    /// The planner of a parsed scenario document: its `[planner]` table (defaults if absent),
    /// the grid period defaulting to the plant's sample period `plant.dt_s` (so the reference
    /// of every sample is on the grid), validated.
    pub fn from_scenario(doc: &toml::Table) -> Result<PlannerSpec, SpecError> {
        let mut table = match doc.get("planner") {
            Some(toml::Value::Table(t)) => t.clone(),
            Some(_) => return Err(SpecError::Parse("planner must be a table".into())),
            None => toml::Table::new(),
        };
        if !table.contains_key("period_s") {
            let plant_dt = doc
                .get("plant")
                .and_then(|p| p.get("dt_s"))
                .and_then(toml::Value::as_float);
            if let Some(dt) = plant_dt {
                table.insert("period_s".into(), toml::Value::Float(dt));
            }
        }
        let spec: PlannerSpec = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| SpecError::Parse(format!("planner: {e}")))?;
        spec.validate()?;
        Ok(spec)
    }

    /// Check every value.
    pub fn validate(&self) -> Result<(), SpecError> {
        let bad = |m: &str| Err(SpecError::Invalid(m.to_string()));
        if let Err(e) = self.path.validate() {
            return Err(SpecError::Invalid(format!("path: {e}")));
        }
        if !(self.period_s.is_finite() && self.period_s >= 1e-5 && self.period_s <= 1.0) {
            return bad("period_s must be in [1e-5, 1] s");
        }
        if !(self.horizon_s.is_finite() && self.horizon_s >= 0.0 && self.horizon_s <= 10.0) {
            return bad("horizon_s must be in [0, 10] s");
        }
        Ok(())
    }

    /// Grid period [ns].
    pub fn period_ns(&self) -> u64 {
        (self.period_s * 1e9).round().max(1.0) as u64
    }
}

/// A planner following one robot's clock.
#[derive(Clone, Debug)]
pub struct Planner {
    spec: PlannerSpec,
    period_ns: u64,
    horizon_ns: u64,
    /// Robot time of path time 0 [ns], once known.
    origin_ns: Option<u64>,
    /// Next grid index to publish.
    next_k: u64,
}

impl Planner {
    /// A planner for a validated spec.
    pub fn new(spec: PlannerSpec) -> Self {
        Planner {
            period_ns: spec.period_ns(),
            horizon_ns: (spec.horizon_s * 1e9).round() as u64,
            origin_ns: match spec.start {
                Start::ClockZero => Some(0),
                Start::FirstSample => None,
            },
            next_k: 0,
            spec,
        }
    }

    /// The spec.
    pub fn spec(&self) -> &PlannerSpec {
        &self.spec
    }

    /// Robot time of path time 0 [ns], once known.
    pub fn origin_ns(&self) -> Option<u64> {
        self.origin_ns
    }

    /// The reference for robot time `t_ns` (before the origin: the path's start, at rest in
    /// time). Needs a known origin (always true for `clock-zero`).
    pub fn reference_at(&self, t_ns: u64) -> Reference {
        let origin = self.origin_ns.unwrap_or(0);
        let t = t_ns.saturating_sub(origin) as f64 * 1e-9;
        let p = self.spec.path.at(t);
        Reference {
            t_ns,
            x_r: p.x,
            y_r: p.y,
            theta_r: p.theta,
            v_r: p.v,
            w_r: p.w,
            v_r_dot: p.v_dot,
            w_r_dot: p.w_dot,
        }
    }

    /// Tell the planner the newest robot time seen [ns] (`None` before any sample) and
    /// collect the references now due, as (seq, reference), in order, into `out` (cleared
    /// first): every grid point up to `robot_t_ns + horizon` not yet published. A robot clock
    /// that went back by more than the horizon (a restarted base) restarts the grid there.
    pub fn due(&mut self, robot_t_ns: Option<u64>, out: &mut Vec<(u64, Reference)>) {
        out.clear();
        let now = match (robot_t_ns, self.origin_ns) {
            (Some(t), None) => {
                self.origin_ns = Some(t + self.horizon_ns);
                t
            }
            (Some(t), Some(_)) => t,
            (None, Some(o)) => o,
            (None, None) => return,
        };
        let origin = self.origin_ns.unwrap_or(0);
        let grid_t = |k: u64| origin + k * self.period_ns;
        if self.next_k > 0 && grid_t(self.next_k - 1) > now + 2 * self.horizon_ns + self.period_ns {
            // The robot's clock restarted: start again from the grid point at or before it.
            self.next_k = now.saturating_sub(origin) / self.period_ns;
        }
        if grid_t(self.next_k) + self.horizon_ns < now {
            // Far behind the robot (a late start on a running base): nothing in the past is
            // worth publishing.
            self.next_k = now.saturating_sub(origin) / self.period_ns;
        }
        let until = now + self.horizon_ns;
        while grid_t(self.next_k) <= until {
            let t = grid_t(self.next_k);
            out.push((self.next_k, self.reference_at(t)));
            self.next_k += 1;
        }
    }
}

impl Planner {
    /// The references already published that a controller joining now still needs, as
    /// (seq, reference), into `out` (cleared first): the grid point at or before the newest
    /// robot time seen, and every one after it up to the last published. A planner re-sends
    /// them when a new controller subscribes (a restarted controller starts with no track).
    pub fn window(&self, robot_t_ns: Option<u64>, out: &mut Vec<(u64, Reference)>) {
        out.clear();
        let Some(origin) = self.origin_ns else {
            return;
        };
        let now = robot_t_ns.unwrap_or(origin);
        let first = now.saturating_sub(origin) / self.period_ns;
        for k in first..self.next_k {
            out.push((k, self.reference_at(origin + k * self.period_ns)));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clock_zero_publishes_the_horizon_at_once_then_one_per_period() {
        let mut p = Planner::new(PlannerSpec::default());
        let mut out = Vec::new();
        p.due(None, &mut out);
        // 0 ..= 1 s on a 1 ms grid.
        assert_eq!(out.len(), 1001);
        assert_eq!(out[0].0, 0);
        assert_eq!(out[1000].1.t_ns, 1_000_000_000);
        p.due(Some(1_000_000), &mut out);
        assert_eq!(out.iter().map(|o| o.0).collect::<Vec<_>>(), vec![1001]);
        p.due(Some(1_000_000), &mut out);
        assert!(out.is_empty(), "nothing twice");
        // Exact grid values: the reference at a sample time is the one-process one.
        assert_eq!(p.reference_at(1_001_000_000).x_r, {
            let mut q = Planner::new(PlannerSpec::default());
            let mut v = Vec::new();
            q.due(Some(1_000_000), &mut v);
            v[1001].1.x_r
        });
    }

    #[test]
    fn a_joining_controller_gets_the_published_window_again() {
        let mut p = Planner::new(PlannerSpec::default());
        let mut out = Vec::new();
        p.due(Some(10_000_000), &mut out);
        let mut w = Vec::new();
        p.window(Some(10_500_000), &mut w);
        assert_eq!(
            w.first().map(|o| o.0),
            Some(10),
            "from the point at or before now"
        );
        assert_eq!(w.last().map(|o| o.0), out.last().map(|o| o.0));
        assert_eq!(w[0].1, p.reference_at(10_000_000));
    }

    #[test]
    fn first_sample_starts_one_horizon_later() {
        let spec = PlannerSpec {
            start: Start::FirstSample,
            ..PlannerSpec::default()
        };
        let mut p = Planner::new(spec);
        let mut out = Vec::new();
        p.due(None, &mut out);
        assert!(out.is_empty(), "no origin yet");
        let boot = 123_456_789_000;
        p.due(Some(boot), &mut out);
        assert_eq!(p.origin_ns(), Some(boot + 1_000_000_000));
        assert_eq!(
            out.len(),
            1,
            "the path's first point, published one horizon ahead"
        );
        assert_eq!(out[0].1.t_ns, boot + 1_000_000_000);
    }

    #[test]
    fn a_restarted_clock_restarts_the_grid() {
        let mut p = Planner::new(PlannerSpec::default());
        let mut out = Vec::new();
        p.due(Some(5_000_000_000), &mut out);
        assert_eq!(out.first().map(|o| o.0), Some(5000), "the past is skipped");
        assert_eq!(out.len(), 1001);
        p.due(Some(0), &mut out);
        assert_eq!(out.first().map(|o| o.0), Some(0));
        assert_eq!(out.len(), 1001);
    }
}
