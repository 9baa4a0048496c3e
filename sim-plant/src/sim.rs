//! The closed-loop simulation: plant + sensors + reference, step by step, with the metrics of
//! the evaluation and a CSV time series.

use crate::plant::{Plant, State};
use crate::scenario::{Scenario, ScenarioError};
use crate::sensors::{Sensors, TrueSignals};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;
use wmr_control::kinematic::wrap_angle;
use wmr_control::{Controller, ControllerKind};
use wmr_protocol::{PlantTruth, ReferenceSample, SensorSample};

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
}

/// Result of one evaluated run (the JSON of `wmr-eval --json`).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct EvalSummary {
    /// Scenario name.
    pub scenario: String,
    /// Controller name.
    pub controller: String,
    /// The plant state ran away (non-finite, |η| > 1e4 rad/s, or 100 m off the reference).
    pub diverged: bool,
    /// Control steps run.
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
    /// Steps in which the applied torque was at the actuator limit.
    pub saturated_steps: u64,
    /// Sensor profile.
    pub sensors: String,
    /// Wall time of the run [s].
    pub wall_s: f64,
}

/// One recorded control step.
#[derive(Clone, Copy, Debug, Default)]
struct Rec {
    t: f64,
    state: State,
    reference: [f64; 3],
    err: [f64; 3],
    omega: [f64; 2],
    slip: [f64; 2],
    tau: [f64; 2],
    i_hat: Option<[f64; 2]>,
}

/// A running simulation.
#[derive(Clone, Debug)]
pub struct Simulation {
    scenario: Scenario,
    plant: Plant,
    sensors: Sensors,
    state: State,
    k: u64,
    total: u64,
    dt_ns: u64,
    last_tau: [f64; 2],
    pending: Option<(SensorSample, ReferenceSample, PlantTruth)>,
    recs: Vec<Rec>,
    diverged: bool,
    saturated_steps: u64,
    pending_slip: Option<[f64; 2]>,
}

impl Simulation {
    /// Start a scenario at t = 0.
    pub fn new(s: &Scenario) -> Result<Self, ScenarioError> {
        let set = s.sensors.resolve().map_err(ScenarioError::Invalid)?;
        let plant = Plant::new(s.robot);
        let i = s.initial;
        let eta = s.robot.wheel_speeds(i.v, i.w);
        let total = s.steps();
        Ok(Self {
            scenario: s.clone(),
            plant,
            sensors: Sensors::new(set, s.dt_s, s.seed),
            state: [i.x, i.y, i.theta, eta.x, eta.y],
            k: 0,
            total,
            dt_ns: (s.dt_s * 1e9).round() as u64,
            last_tau: [0.0; 2],
            pending: None,
            recs: Vec::with_capacity(total as usize),
            diverged: false,
            saturated_steps: 0,
            pending_slip: None,
        })
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }
    /// True when every step ran or the plant diverged.
    pub fn is_done(&self) -> bool {
        self.diverged || self.k >= self.total
    }
    /// Whether the plant diverged.
    pub fn diverged(&self) -> bool {
        self.diverged
    }
    /// Steps of the full run.
    pub fn steps_total(&self) -> u64 {
        self.total
    }
    /// Index of the current step.
    pub fn step_index(&self) -> u64 {
        self.k
    }
    /// Current time [s].
    pub fn time(&self) -> f64 {
        self.k as f64 * self.scenario.dt_s
    }
    /// Current plant state [x, y, θ, η_l, η_r].
    pub fn state(&self) -> State {
        self.state
    }

    /// Sensor sample (seq = step index), reference and truth of the current step. Calling it
    /// again before `apply` returns the same values.
    pub fn sample(&mut self) -> (SensorSample, ReferenceSample, PlantTruth) {
        if let Some(p) = self.pending {
            return p;
        }
        let t = self.time();
        let t_ns = self.k * self.dt_ns;
        let s = self.state;
        let slip = self.scenario.slip.at(t);
        let (v, w) = self
            .plant
            .p
            .body_speeds(&nalgebra::Vector2::new(s[3], s[4]));
        let omega = [s[3] / (1.0 - slip[0]), s[4] / (1.0 - slip[1])];
        let tr = TrueSignals {
            omega,
            yaw_rate: w,
            pos: [s[0], s[1]],
            theta: s[2],
            v,
        };
        let meas = self.sensors.measure(self.k, t_ns, &tr);
        let r = self.scenario.reference.at(t);
        let reference = ReferenceSample {
            seq: self.k,
            t_ns,
            x_r: r[0],
            y_r: r[1],
            theta_r: r[2],
            v_r: r[3],
            w_r: r[4],
            v_r_dot: r[5],
            w_r_dot: r[6],
        };
        let td = self.scenario.disturbance.at(t);
        let truth = PlantTruth {
            seq: self.k,
            t_ns,
            x: s[0],
            y: s[1],
            theta: s[2],
            v,
            w,
            i_l: slip[0],
            i_r: slip[1],
            tau_d_l: td[0],
            tau_d_r: td[1],
            tau_l: self.last_tau[0],
            tau_r: self.last_tau[1],
        };
        self.pending = Some((meas, reference, truth));
        (meas, reference, truth)
    }

    /// Apply torque τ [N·m] over one control period (actuator limits applied), record the
    /// step's metrics and advance. No-op once done.
    pub fn apply(&mut self, tau: [f64; 2]) {
        if self.is_done() {
            return;
        }
        let (meas, reference, truth) = self.sample();
        self.pending = None;
        let mut tau = tau;
        let mut nonfinite = false;
        for v in tau.iter_mut() {
            if !v.is_finite() {
                nonfinite = true;
                *v = 0.0;
            }
        }
        if let Some(lim) = self.scenario.actuator.torque_limit {
            if tau.iter().any(|v| v.abs() >= lim) {
                self.saturated_steps += 1;
            }
            for v in tau.iter_mut() {
                *v = v.clamp(-lim, lim);
            }
        }
        let s = self.state;
        let (dx, dy) = (reference.x_r - s[0], reference.y_r - s[1]);
        let (sn, cs) = s[2].sin_cos();
        let err = [
            cs * dx + sn * dy,
            -sn * dx + cs * dy,
            wrap_angle(reference.theta_r - s[2]),
        ];
        let t = self.time();
        let slip = [truth.i_l, truth.i_r];
        self.recs.push(Rec {
            t,
            state: s,
            reference: [reference.x_r, reference.y_r, reference.theta_r],
            err,
            omega: [s[3] / (1.0 - slip[0]), s[4] / (1.0 - slip[1])],
            slip,
            tau,
            i_hat: self.pending_slip.take(),
        });
        let _ = meas;
        let n = self.scenario.plant_substeps.max(1);
        let h = self.scenario.dt_s / n as f64;
        let dist = self.scenario.disturbance;
        let mut st = s;
        for j in 0..n {
            st = self
                .plant
                .rk4(&st, t + j as f64 * h, h, tau, |tt| dist.at(tt));
        }
        self.state = st;
        self.last_tau = tau;
        self.k += 1;
        let r = self.scenario.reference.at(self.time());
        let off = ((r[0] - st[0]).powi(2) + (r[1] - st[1]).powi(2)).sqrt();
        if nonfinite
            || !st.iter().all(|v| v.is_finite())
            || st[3].abs() > 1e4
            || st[4].abs() > 1e4
            || off > 100.0
        {
            self.diverged = true;
        }
    }

    /// Slip estimate for step `seq` (may arrive late).
    pub fn record_slip_estimate(&mut self, seq: u64, i_hat: [f64; 2]) {
        if let Some(r) = self.recs.get_mut(seq as usize) {
            r.i_hat = Some(i_hat);
        } else if seq == self.k {
            // Estimate for the current step before apply(): keep it for the record.
            self.pending_slip = Some(i_hat);
        }
    }

    /// Metrics of the run so far.
    pub fn summary(&self, controller: &str, wall_s: f64) -> EvalSummary {
        let sc = &self.scenario;
        // A diverged run is judged over every recorded step, so its errors are not hidden.
        let from = if self.diverged {
            f64::NEG_INFINITY
        } else {
            sc.eval_from_s - 1e-9
        };
        let mut max = [0.0f64; 3];
        let mut sq = [0.0f64; 3];
        let mut n = 0usize;
        for r in self.recs.iter().filter(|r| r.t >= from) {
            for i in 0..3 {
                max[i] = max[i].max(r.err[i].abs());
                sq[i] += r.err[i] * r.err[i];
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
        for w in self.recs.windows(2) {
            if w[1].t >= 0.5 - 1e-9 {
                for k in 0..2 {
                    let d = w[1].tau[k] - w[0].tau[k];
                    dsq += d * d;
                    dn += 1;
                    peak = peak.max(w[1].tau[k].abs());
                }
            }
        }
        let has_obs = controller
            .parse::<ControllerKind>()
            .map(|k| k.has_observer())
            .unwrap_or(true);
        let changes = sc.slip.change_times();
        let slip = if has_obs && self.recs.iter().any(|r| r.i_hat.is_some()) {
            let mut st = SlipStats::default();
            let (mut s2, mut m) = ([0.0f64; 2], 0usize);
            for r in self.recs.iter().filter(|r| r.t >= from) {
                if changes
                    .iter()
                    .any(|&c| r.t >= c - 1e-9 && r.t < c + 0.1 - 1e-9)
                {
                    continue;
                }
                let Some(ih) = r.i_hat else { continue };
                let e = [ih[0] - r.slip[0], ih[1] - r.slip[1]];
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
        EvalSummary {
            scenario: sc.name.clone(),
            controller: controller.to_string(),
            diverged: self.diverged,
            steps: self.k,
            eval_from_s: sc.eval_from_s,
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
            },
            saturated_steps: self.saturated_steps,
            sensors: sc.sensors.profile.clone(),
            wall_s,
        }
    }

    /// Write the time series as CSV (f64 printed with `{}`: round-trip exact).
    pub fn write_csv(&self, path: &Path) -> std::io::Result<()> {
        let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
        writeln!(
            f,
            "step,t,x,y,theta,eta_l,eta_r,x_r,y_r,theta_r,x_e,y_e,theta_e,omega_l,omega_r,i_l,i_r,i_hat_l,i_hat_r,tau_l,tau_r"
        )?;
        for (k, r) in self.recs.iter().enumerate() {
            let (ihl, ihr) = match r.i_hat {
                Some(i) => (i[0].to_string(), i[1].to_string()),
                None => (String::new(), String::new()),
            };
            let s = r.state;
            writeln!(
                f,
                "{k},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{ihl},{ihr},{},{}",
                r.t,
                s[0],
                s[1],
                s[2],
                s[3],
                s[4],
                r.reference[0],
                r.reference[1],
                r.reference[2],
                r.err[0],
                r.err[1],
                r.err[2],
                r.omega[0],
                r.omega[1],
                r.slip[0],
                r.slip[1],
                r.tau[0],
                r.tau[1]
            )?;
        }
        f.flush()
    }

    /// The applied torque sequence [τ_l, τ_r] per step.
    pub fn torques(&self) -> Vec<[f64; 2]> {
        self.recs.iter().map(|r| r.tau).collect()
    }
}

/// Run a scenario closed loop in one process with the controller `kind`.
pub fn run_closed_loop(s: &Scenario, kind: ControllerKind) -> (EvalSummary, Simulation) {
    let start = std::time::Instant::now();
    let mut sim = Simulation::new(s).expect("scenario was validated at load");
    let mut ctrl = Controller::new(&s.controller_config(kind))
        .expect("controller config was validated at load");
    while !sim.is_done() {
        let (meas, reference, _truth) = sim.sample();
        let out = ctrl.step(&meas, &reference);
        if kind.has_observer() {
            sim.record_slip_estimate(meas.seq, out.i_hat);
        }
        sim.apply(out.tau);
    }
    let summary = sim.summary(kind.name(), start.elapsed().as_secs_f64());
    (summary, sim)
}
