//! The evaluator: what a run did against what was asked, as the paper reports it — max and
//! RMS tracking error, slip-estimate error, torque peak and chatter — and the run's time
//! series as CSV.
//!
//! It reads the plant's record of each period ([`wmr_sim::TraceRow`]), the reference of that
//! period and, when the controller has an observer, its slip estimate. The same code judges a
//! one-process run (`wmr-eval`) and a run across processes (the plant's trace CSV, the
//! planner's path and the slip estimates seen on the wire).

use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;
use wmr_model::{tracking_error, Reference, TrackingError};
use wmr_sim::TraceRow;

use crate::cross_track::Polyline;

/// Max / RMS of the tracking errors.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct ErrorStats {
    /// x_e [m].
    pub x_e: f64,
    /// y_e [m].
    pub y_e: f64,
    /// θ_e [rad].
    pub theta_e: f64,
}

/// Slip estimate error (outside 0.1 s after each slip change, t ≥ eval_from_s).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct SlipStats {
    /// max |î_l − i_l| [1].
    pub max_err_l: f64,
    /// max |î_r − i_r| [1].
    pub max_err_r: f64,
    /// RMS of î_l − i_l [1].
    pub rms_err_l: f64,
    /// RMS of î_r − i_r [1].
    pub rms_err_r: f64,
}

/// Torque statistics after 0.5 s.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct TorqueStats {
    /// max |τ_k| [N·m].
    pub peak: f64,
    /// RMS over both wheels of the per-step change of τ [N·m].
    pub chatter_rms: f64,
    /// max |τ_k| in the first 50 ms [N·m] (a start-up spike; soft start).
    #[serde(default)]
    pub start_peak: f64,
    /// max |τ_k| from 1 s on [N·m] (the run's peak once started).
    #[serde(default)]
    pub peak_after_1s: f64,
}

/// What matters on a floor that does not always grip (t ≥ eval_from_s unless said).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct TractionStats {
    /// Max distance between the true position and the reference position of the same time
    /// [m] (the along-path lag of a time-scaled reference included).
    pub max_position: f64,
    /// Max distance from the true position to the reference path [m]: the nearest segment of
    /// the recorded reference path from 3 s before to 1 s after the period's own point.
    pub max_cross_track: f64,
    /// Longest time a wheel spun faster than 1.5 × its ground-referred speed + 5 rad/s [s]
    /// (whole run).
    pub max_spin_s: f64,
    /// Largest |true slip| of either wheel [1] (whole run).
    pub max_abs_slip: f64,
}

/// Spin criterion of [`TractionStats::max_spin_s`]: |ω| > 1.5 |η| + 5 rad/s.
pub fn spinning(omega: f64, eta: f64) -> bool {
    omega.abs() > 1.5 * eta.abs() + 5.0
}

/// Result of one evaluated run (the JSON of `wmr-eval --json`).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct EvalSummary {
    /// Scenario name.
    pub scenario: String,
    /// Controller name.
    pub controller: String,
    /// The run diverged: the plant ran away (non-finite, |η| > 1e4 rad/s) or the robot ended
    /// 100 m off the reference.
    pub diverged: bool,
    /// Periods evaluated.
    pub steps: u64,
    /// Errors evaluated from [s].
    pub eval_from_s: f64,
    /// Max |error|, t ≥ eval_from_s (true pose; every step if diverged).
    pub max_abs: ErrorStats,
    /// RMS error, t ≥ eval_from_s.
    pub rms: ErrorStats,
    /// Slip estimate errors; null without an observer.
    pub slip: Option<SlipStats>,
    /// Torque statistics (t ≥ 0.5 s).
    pub torque: TorqueStats,
    /// Traction statistics.
    #[serde(default)]
    pub traction: TractionStats,
    /// Periods in which the applied torque was at the actuator limit.
    pub saturated_steps: u64,
    /// Sensor profile.
    pub sensors: String,
    /// Wall time of the run [s].
    pub wall_s: f64,
}

/// One evaluated period.
#[derive(Clone, Copy, Debug, Default)]
struct Rec {
    row: TraceRow,
    reference: Reference,
    err: TrackingError,
    i_hat: Option<[f64; 2]>,
}

/// Distance from the reference beyond which a run counts as diverged [m].
pub const DIVERGED_OFF_M: f64 = 100.0;

/// Collects the periods of one run and judges them.
#[derive(Clone, Debug)]
pub struct Evaluator {
    scenario: String,
    controller: String,
    sensors: String,
    eval_from_s: f64,
    slip_change_times: Vec<f64>,
    recs: Vec<Rec>,
    plant_diverged: bool,
    off_path: bool,
}

impl Evaluator {
    /// An evaluator for one run: `slip_change_times` [s] are excluded (0.1 s after each) from
    /// the slip-estimate statistics, which are computed only when `has_observer`.
    pub fn new(
        scenario: &str,
        controller: &str,
        sensors: &str,
        eval_from_s: f64,
        slip_change_times: Vec<f64>,
        capacity: usize,
    ) -> Self {
        Evaluator {
            scenario: scenario.to_string(),
            controller: controller.to_string(),
            sensors: sensors.to_string(),
            eval_from_s,
            slip_change_times,
            recs: Vec::with_capacity(capacity),
            plant_diverged: false,
            off_path: false,
        }
    }

    /// Record one period: what the plant did, the reference of that period, the slip
    /// estimate the controller published for it (if any).
    pub fn record(&mut self, row: TraceRow, reference: Reference, i_hat: Option<[f64; 2]>) {
        let s = row.state;
        let err = tracking_error(s[0], s[1], s[2], &reference);
        let off = (reference.x_r - s[0]).hypot(reference.y_r - s[1]);
        if off.is_nan() || off > DIVERGED_OFF_M {
            self.off_path = true;
        }
        self.recs.push(Rec {
            row,
            reference,
            err,
            i_hat,
        });
    }

    /// The plant reported that it ran away.
    pub fn mark_plant_diverged(&mut self) {
        self.plant_diverged = true;
    }

    /// Whether the run has diverged so far.
    pub fn diverged(&self) -> bool {
        self.plant_diverged || self.off_path
    }

    /// Periods recorded.
    pub fn len(&self) -> usize {
        self.recs.len()
    }

    /// No period recorded.
    pub fn is_empty(&self) -> bool {
        self.recs.is_empty()
    }

    /// The tracking error of every recorded period, in order.
    pub fn errors(&self) -> Vec<TrackingError> {
        self.recs.iter().map(|r| r.err).collect()
    }

    /// The applied torque sequence [τ_l, τ_r] per period.
    pub fn torques(&self) -> Vec<[f64; 2]> {
        self.recs.iter().map(|r| r.row.tau).collect()
    }

    /// Metrics of the run so far; `saturated_steps` comes from the plant.
    pub fn summary(&self, saturated_steps: u64, wall_s: f64) -> EvalSummary {
        let diverged = self.diverged();
        // A diverged run is judged over every recorded step, so its errors are not hidden.
        let from = if diverged {
            f64::NEG_INFINITY
        } else {
            self.eval_from_s - 1e-9
        };
        let t = |r: &Rec| r.row.t_ns as f64 * 1e-9;
        let mut max = [0.0f64; 3];
        let mut sq = [0.0f64; 3];
        let mut n = 0usize;
        for r in self.recs.iter().filter(|r| t(r) >= from) {
            let e = [r.err.x_e, r.err.y_e, r.err.theta_e];
            for i in 0..3 {
                max[i] = max[i].max(e[i].abs());
                sq[i] += e[i] * e[i];
            }
            n += 1;
        }
        let rms = |i: usize| {
            if n > 0 {
                (sq[i] / n as f64).sqrt()
            } else {
                0.0
            }
        };
        // Torque after 0.5 s.
        let mut peak = 0.0f64;
        let mut dsq = 0.0;
        let mut dn = 0usize;
        let (mut start_peak, mut peak_after_1s) = (0.0f64, 0.0f64);
        for r in &self.recs {
            let m = r.row.tau[0].abs().max(r.row.tau[1].abs());
            if t(r) < 0.05 - 1e-9 {
                start_peak = start_peak.max(m);
            } else if t(r) >= 1.0 - 1e-9 {
                peak_after_1s = peak_after_1s.max(m);
            }
        }
        for w in self.recs.windows(2) {
            if t(&w[1]) >= 0.5 - 1e-9 {
                for k in 0..2 {
                    let d = w[1].row.tau[k] - w[0].row.tau[k];
                    dsq += d * d;
                    dn += 1;
                    peak = peak.max(w[1].row.tau[k].abs());
                }
            }
        }
        let slip = if self.recs.iter().any(|r| r.i_hat.is_some()) {
            let mut st = SlipStats::default();
            let (mut s2, mut m) = ([0.0f64; 2], 0usize);
            let mut changes = self.slip_change_times.clone();
            changes.sort_by(f64::total_cmp);
            for r in self.recs.iter().filter(|r| t(r) >= from) {
                let tr = t(r);
                // Within 0.1 s after a change: the latest change at or before tr (sorted
                // times, a binary search; hundreds of segments made a scan per period slow).
                let i = changes.partition_point(|&c| c - 1e-9 <= tr);
                if i > 0 && tr < changes[i - 1] + 0.1 - 1e-9 {
                    continue;
                }
                let Some(ih) = r.i_hat else { continue };
                let e = [ih[0] - r.row.slip[0], ih[1] - r.row.slip[1]];
                st.max_err_l = st.max_err_l.max(e[0].abs());
                st.max_err_r = st.max_err_r.max(e[1].abs());
                s2[0] += e[0] * e[0];
                s2[1] += e[1] * e[1];
                m += 1;
            }
            if m > 0 {
                st.rms_err_l = (s2[0] / m as f64).sqrt();
                st.rms_err_r = (s2[1] / m as f64).sqrt();
            }
            Some(st)
        } else {
            None
        };
        let traction = self.traction_stats(from);
        EvalSummary {
            scenario: self.scenario.clone(),
            controller: self.controller.clone(),
            traction,
            diverged,
            steps: self.recs.len() as u64,
            eval_from_s: self.eval_from_s,
            max_abs: ErrorStats {
                x_e: max[0],
                y_e: max[1],
                theta_e: max[2],
            },
            rms: ErrorStats {
                x_e: rms(0),
                y_e: rms(1),
                theta_e: rms(2),
            },
            slip,
            torque: TorqueStats {
                peak,
                chatter_rms: if dn > 0 {
                    (dsq / dn as f64).sqrt()
                } else {
                    0.0
                },
                start_peak,
                peak_after_1s,
            },
            saturated_steps,
            sensors: self.sensors.clone(),
            wall_s,
        }
    }

    fn traction_stats(&self, from: f64) -> TractionStats {
        let mut st = TractionStats::default();
        let t = |r: &Rec| r.row.t_ns as f64 * 1e-9;
        let mut spin_since = None::<f64>;
        let path = Polyline::new(self.recs.iter().map(|r| [r.reference.x_r, r.reference.y_r]));
        for (k, r) in self.recs.iter().enumerate() {
            let s = r.row.state;
            let tk = t(r);
            let spin = (0..2).any(|w| spinning(r.row.omega[w], s[3 + w]));
            match (spin, spin_since) {
                (true, None) => spin_since = Some(tk),
                (false, Some(_)) => spin_since = None,
                _ => {}
            }
            if let Some(t0) = spin_since {
                st.max_spin_s = st.max_spin_s.max(tk - t0);
            }
            for w in 0..2 {
                st.max_abs_slip = st.max_abs_slip.max(r.row.slip[w].abs());
            }
            // Nearest reference point from 3 s before to 1 s after this period's (a delayed
            // or early robot is still matched; a circle's other laps are not).
            let near = if tk >= from && self.recs.len() > 1 {
                let p = [s[0], s[1]];
                let end = (k + 1000).min(self.recs.len() - 1);
                path.nearest(p, k.saturating_sub(3000)..end, path.point_distance(k, p))
            } else {
                0.0
            };
            if tk >= from {
                let p = (r.reference.x_r - s[0]).hypot(r.reference.y_r - s[1]);
                st.max_position = st.max_position.max(p);
                st.max_cross_track = st.max_cross_track.max(near);
            }
        }
        st
    }

    /// Write the time series as CSV (f64 printed with `{}`: round-trip exact).
    pub fn write_csv(&self, path: &Path) -> std::io::Result<()> {
        let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
        writeln!(
            f,
            "step,t,x,y,theta,eta_l,eta_r,x_r,y_r,theta_r,x_e,y_e,theta_e,omega_l,omega_r,i_l,i_r,i_hat_l,i_hat_r,tau_l,tau_r"
        )?;
        for r in &self.recs {
            let (ihl, ihr) = match r.i_hat {
                Some(i) => (i[0].to_string(), i[1].to_string()),
                None => (String::new(), String::new()),
            };
            let s = r.row.state;
            writeln!(
                f,
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{ihl},{ihr},{},{}",
                r.row.k,
                r.row.t_ns as f64 * 1e-9,
                s[0],
                s[1],
                s[2],
                s[3],
                s[4],
                r.reference.x_r,
                r.reference.y_r,
                r.reference.theta_r,
                r.err.x_e,
                r.err.y_e,
                r.err.theta_e,
                r.row.omega[0],
                r.row.omega[1],
                r.row.slip[0],
                r.row.slip[1],
                r.row.tau[0],
                r.row.tau[1]
            )?;
        }
        f.flush()
    }
}
