//! The composed controller: estimator → slip observer → kinematic loop → dynamic loop
//! (FWNN + H∞ law, or ASMC) → torque saturation with anti-windup.
//!
//! One value per robot, no global state, deterministic: the output is a pure function of the
//! configuration and the sequence of (sample, reference) inputs (time comes from
//! `sample.t_ns`, never from a wall clock). `step` allocates nothing (fixed-size nalgebra types).

use crate::asmc::Asmc;
use crate::config::{ConfigError, ControllerConfig, ControllerKind};
use crate::estimator::Estimator;
use crate::fwnn::{Fwnn, MAX_RULES, N_IN};
use crate::kinematic::{auxiliary, tracking_error};
use crate::observer::{sine_sat, SlipObserver};
use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};
use wmr_protocol::{saturation, slip_flags, ReferenceSample, SensorSample};

/// What one control step produced.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ControlOutput {
    /// [τ_l, τ_r] [N·m] after saturation.
    pub tau: [f64; 2],
    /// `wmr_protocol::saturation` bits.
    pub saturated: u32,
    /// Published slip estimate [î_l, î_r] [1] (observer î low-passed with
    /// `observer.report_tau_s`; zero without observer).
    pub i_hat: [f64; 2],
    /// Observer sliding variables [s₁, s₂] [rad].
    pub s_obs: [f64; 2],
    /// `wmr_protocol::slip_flags` bits (NO_OBSERVER for fwnn / asmc).
    pub slip_flags: u32,
    /// Longitudinal error x_e [m] (estimated pose).
    pub x_e: f64,
    /// Lateral error y_e [m].
    pub y_e: f64,
    /// Heading error θ_e [rad].
    pub theta_e: f64,
    /// Dynamic-loop sliding variable s [rad/s].
    pub s: [f64; 2],
    /// FWNN output û [N·m] (ASMC: its model feedforward).
    pub u_hat: [f64; 2],
    /// The state went non-finite in this step; the controller was reset and τ = 0.
    pub numerical_fault: bool,
}

/// Learned FWNN parameters, enough to restore a network.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct FwnnWeights {
    /// Rule count n.
    pub rules: usize,
    /// Input count m (8).
    pub inputs: usize,
    /// Ŵ, one [left, right] row per rule [N·m].
    pub w: Vec<[f64; 2]>,
    /// â, n rows of m.
    pub a: Vec<Vec<f64>>,
    /// b̂, n rows of m.
    pub b: Vec<Vec<f64>>,
    /// Per-input scale (m values).
    pub input_scale: Vec<f64>,
}

/// Static dispatch over the control laws. The FWNN variant is large (fixed-size storage for
/// 15 rules) on purpose: boxing it would put the network behind a heap pointer for no gain.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug)]
enum Law {
    Hinf(Fwnn),
    Asmc(Asmc),
}

/// A controller for one robot.
#[derive(Clone, Debug)]
pub struct Controller {
    cfg: ControllerConfig,
    m_bar: Matrix2<f64>,
    est: Estimator,
    obs: SlipObserver,
    law: Law,
    e_i: Vector2<f64>,
    last_t_ns: Option<u64>,
    last_i_hat: Vector2<f64>,
}

fn vec2(a: Vector2<f64>) -> [f64; 2] {
    [a.x, a.y]
}

impl Controller {
    /// Build from a validated config.
    pub fn new(cfg: &ControllerConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        let law = match cfg.kind {
            ControllerKind::FwnnSmo | ControllerKind::Fwnn => Law::Hinf(Fwnn::new(&cfg.fwnn)),
            ControllerKind::Asmc => Law::Asmc(Asmc::new(&cfg.asmc)),
        };
        Ok(Self {
            cfg: cfg.clone(),
            m_bar: cfg.robot.m_bar(),
            est: Estimator::new(),
            obs: SlipObserver::new(),
            law,
            e_i: Vector2::zeros(),
            last_t_ns: None,
            last_i_hat: Vector2::zeros(),
        })
    }

    /// The configured kind.
    pub fn kind(&self) -> ControllerKind {
        self.cfg.kind
    }

    /// The configuration in use.
    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }

    /// Clear dynamic state (integrator, observer, estimator, last time, ASMC gains); keep the
    /// learned FWNN weights.
    pub fn reset(&mut self) {
        self.est.reset();
        self.obs.reset();
        self.e_i = Vector2::zeros();
        self.last_t_ns = None;
        self.last_i_hat = Vector2::zeros();
        match &mut self.law {
            Law::Hinf(f) => {
                if !f.is_finite() {
                    *f = Fwnn::new(&self.cfg.fwnn);
                }
            }
            Law::Asmc(a) => *a = Asmc::new(&self.cfg.asmc),
        }
    }

    /// Learned FWNN parameters (None for ASMC).
    pub fn learned(&self) -> Option<FwnnWeights> {
        match &self.law {
            Law::Hinf(f) => Some(FwnnWeights {
                rules: f.n,
                inputs: N_IN,
                w: (0..f.n).map(|j| [f.w[(j, 0)], f.w[(j, 1)]]).collect(),
                a: (0..f.n)
                    .map(|j| (0..N_IN).map(|i| f.a[(j, i)]).collect())
                    .collect(),
                b: (0..f.n)
                    .map(|j| (0..N_IN).map(|i| f.b[(j, i)]).collect())
                    .collect(),
                input_scale: f.scale.iter().copied().collect(),
            }),
            Law::Asmc(_) => None,
        }
    }

    /// Restore learned parameters (shape- and finiteness-checked).
    pub fn load_learned(&mut self, wts: &FwnnWeights) -> Result<(), ConfigError> {
        let Law::Hinf(f) = &mut self.law else {
            return Err(ConfigError::Shape(format!(
                "controller {} has no FWNN",
                self.cfg.kind
            )));
        };
        let n = f.n;
        if wts.rules != n || wts.inputs != N_IN || n > MAX_RULES {
            return Err(ConfigError::Shape(format!(
                "expected {n} rules × {N_IN} inputs, got {} × {}",
                wts.rules, wts.inputs
            )));
        }
        let rows_ok = |m: &Vec<Vec<f64>>| {
            m.len() == n
                && m.iter()
                    .all(|r| r.len() == N_IN && r.iter().all(|v| v.is_finite()))
        };
        if wts.w.len() != n
            || !wts.w.iter().flatten().all(|v| v.is_finite())
            || !rows_ok(&wts.a)
            || !rows_ok(&wts.b)
            || wts.input_scale.len() != N_IN
            || !wts.input_scale.iter().all(|v| v.is_finite() && *v > 0.0)
        {
            return Err(ConfigError::Shape(
                "row lengths, non-finite or non-positive scale".into(),
            ));
        }
        let mut g = *f;
        for j in 0..n {
            g.w[(j, 0)] = wts.w[j][0];
            g.w[(j, 1)] = wts.w[j][1];
            for i in 0..N_IN {
                g.a[(j, i)] = wts.a[j][i];
                g.b[(j, i)] = wts.b[j][i];
            }
        }
        for i in 0..N_IN {
            g.scale[i] = wts.input_scale[i];
        }
        *f = g;
        Ok(())
    }

    fn state_finite(&self) -> bool {
        let law_ok = match &self.law {
            Law::Hinf(f) => f.is_finite(),
            Law::Asmc(a) => a.is_finite(),
        };
        law_ok
            && self.est.is_finite()
            && self.obs.is_finite()
            && self.e_i.iter().all(|v| v.is_finite())
    }

    /// One control step; dt from `sample.t_ns` (first step: the nominal dt). Never panics,
    /// never allocates. Missing signals are predicted/held; a non-finite state resets the
    /// controller, outputs zero torque and sets `numerical_fault`.
    pub fn step(&mut self, sample: &SensorSample, reference: &ReferenceSample) -> ControlOutput {
        let out = self.step_inner(sample, reference);
        let finite = out.tau.iter().all(|v| v.is_finite()) && self.state_finite();
        if finite {
            out
        } else {
            self.reset();
            ControlOutput {
                numerical_fault: true,
                slip_flags: if self.cfg.kind.has_observer() {
                    0
                } else {
                    slip_flags::NO_OBSERVER
                },
                ..ControlOutput::default()
            }
        }
    }

    fn step_inner(&mut self, sample: &SensorSample, r: &ReferenceSample) -> ControlOutput {
        let cfg = &self.cfg;
        let dt = match self.last_t_ns {
            Some(t0) if sample.t_ns > t0 => ((sample.t_ns - t0) as f64 * 1e-9).min(cfg.dt_max),
            _ => cfg.dt,
        };
        self.last_t_ns = Some(sample.t_ns);
        let p = &cfg.robot;
        let st = self
            .est
            .update(&cfg.estimator, sample, dt, cfg.robot.r, self.last_i_hat);

        // Slip observer (fwnn-smo) or η̂ = ω (no estimation).
        let (eta_hat, i_hat, s_obs, flags) = if cfg.kind.has_observer() {
            let o = self
                .obs
                .update(&cfg.observer, p, st.theta, st.v, st.omega, dt);
            self.last_i_hat = o.i_hat;
            (o.eta_hat, o.i_report, o.s, o.flags)
        } else {
            (
                st.omega,
                Vector2::zeros(),
                Vector2::zeros(),
                slip_flags::NO_OBSERVER,
            )
        };

        // Kinematic loop.
        let err = tracking_error(st.x, st.y, st.theta, r);
        let kin = auxiliary(&cfg.kinematic, p, err, st.v, st.w, r, cfg.speed_limit);

        // Dynamic loop.
        let rb = &cfg.robust;
        let e = kin.eta_d - eta_hat;
        let e_i_prev = self.e_i;
        let e_i = (self.e_i + e * dt).map(|v| v.clamp(-rb.e_i_max, rb.e_i_max));
        let lam = rb.lambda;
        let s = e + e_i * lam;
        let u_model =
            self.m_bar * (kin.eta_d_dot + e * lam) + p.c_bar(st.w) * (kin.eta_d + e_i * lam);

        let (tau_raw, u_hat, eval) = match &self.law {
            Law::Hinf(f) => {
                let x = f.input(e_i, e, kin.eta_d, kin.eta_d_dot);
                let ev = f.eval(&x);
                let u_hat = if cfg.fwnn.enabled {
                    f.output(&ev)
                } else {
                    Vector2::zeros()
                };
                let g = 1.0 / (2.0 * rb.chi * rb.chi);
                let mut tau = u_hat + s * g + e_i * rb.n;
                tau.x += rb.k * sine_sat(s.x, rb.phi_s);
                tau.y += rb.k * sine_sat(s.y, rb.phi_s);
                if rb.model_feedforward {
                    tau += u_model;
                }
                (tau, u_hat, Some(ev))
            }
            Law::Asmc(a) => (u_model + a.feedback(&cfg.asmc, s), u_model, None),
        };

        // Saturation and anti-windup (conditional integration).
        let mut tau = tau_raw;
        let mut sat = 0u32;
        if let Some(lim) = cfg.torque_limit {
            for k in 0..2 {
                if tau_raw[k].abs() > lim {
                    tau[k] = tau_raw[k].clamp(-lim, lim);
                    sat |= if k == 0 {
                        saturation::LEFT
                    } else {
                        saturation::RIGHT
                    };
                }
            }
        }
        let mut e_i_new = e_i;
        for k in 0..2 {
            let bit = if k == 0 {
                saturation::LEFT
            } else {
                saturation::RIGHT
            };
            if sat & bit != 0 && tau_raw[k] * e[k] > 0.0 {
                e_i_new[k] = e_i_prev[k];
            }
        }
        self.e_i = e_i_new;

        // Adaptation, frozen while saturating or speed-limited.
        if sat == 0 && !kin.limited {
            match &mut self.law {
                Law::Hinf(f) => {
                    if cfg.fwnn.enabled {
                        if let Some(ev) = &eval {
                            f.adapt(&cfg.fwnn, ev, s, dt);
                        }
                    }
                }
                Law::Asmc(a) => a.adapt(&cfg.asmc, s, dt),
            }
        }

        ControlOutput {
            tau: vec2(tau),
            saturated: sat,
            i_hat: vec2(i_hat),
            s_obs: vec2(s_obs),
            slip_flags: flags,
            x_e: err.0,
            y_e: err.1,
            theta_e: err.2,
            s: vec2(s),
            u_hat: vec2(u_hat),
            numerical_fault: false,
        }
    }
}
