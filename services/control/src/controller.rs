//! The composed controller: estimator → slip observer → reference time scaling → kinematic
//! loop → dynamic loop (FWNN + H∞ law, or ASMC) → traction control → torque limit with
//! anti-windup → soft start. In output mode `velocity` the kinematic loop's η_d goes to the
//! velocity output instead of the dynamic loop (`crate::velocity_output`: ω_d = η_d/(1 − î),
//! capped, rate-limited), and the torque is zero.
//!
//! One value per robot, no global state, deterministic: the output is a pure function of the
//! configuration and the sequence of (sample, reference) inputs (time comes from
//! `sample.t_ns`, never from a wall clock). `step` allocates nothing (fixed-size nalgebra types).
//!
//! One file (~480 lines) on purpose: the step is one pipeline whose stages share the
//! controller's private state (integral, observer, warm-start priors); each stage's law lives
//! in its own module (`observer`, `kinematic`, `fwnn`, `robust`, `asmc`, `estimator`).

use crate::asmc::Asmc;
use crate::config::{ConfigError, ControllerConfig, ControllerKind};
use crate::estimator::Estimator;
use crate::flags::{saturation, slip as slip_flags};
use crate::fwnn::{Fwnn, MAX_RULES, N_IN};
use crate::kinematic::auxiliary;
use crate::observer::{sine_sat, SlipObserver};
use crate::sample_clock::SampleClock;
use crate::time_scale::TimeScaler;
use crate::traction::TractionControl;
use crate::velocity_output::{self, OutputMode, RateLimiter, SlipFilter, VelocityLaw};
use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};
use wmr_model::{measured, tracking_error, Measurement, Reference};

/// What one control step produced.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ControlOutput {
    /// [τ_l, τ_r] [N·m] after saturation.
    pub tau: [f64; 2],
    /// `crate::flags::saturation` bits.
    pub saturated: u32,
    /// Published slip estimate [î_l, î_r] [1] (observer î low-passed with
    /// `observer.report_tau_s`; zero without observer).
    pub i_hat: [f64; 2],
    /// Observer sliding variables [s₁, s₂] [rad].
    pub s_obs: [f64; 2],
    /// `crate::flags::slip` bits (NO_OBSERVER for fwnn / asmc).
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
    /// Estimated lateral (side-slip) velocity of the axle midpoint, robot frame, + left [m/s].
    pub v_lat_hat: f64,
    /// How far the tracked reference lags the given one along its path [s] (traction
    /// control's time scaling; 0 when it has caught up).
    pub ref_delay_s: f64,
    /// Output mode `velocity`: encoder wheel speed set-points [ω_d,l, ω_d,r] [rad/s]
    /// (zero in mode `torque`).
    pub omega_d: [f64; 2],
    /// Output mode `velocity`: wheels whose ω_d a cap changed
    /// (`velocity_output::LIMITED_LEFT` / `LIMITED_RIGHT`).
    pub wheel_limited: u32,
    /// The kinematic loop's ground-referred wheel speeds η_d [rad/s].
    pub eta_d: [f64; 2],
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

/// What a restarted controller warm-starts from (the service checkpoints it).
///
/// Slow, learned state is restored unconditionally: the FWNN parameters and the ASMC adaptive
/// gains. Two slowly varying *states* are restored as priors for the first step, only when the
/// checkpoint is at most `warm_start_max_age_s` of sample time older than that step (and not
/// from the future, e.g. a restarted robot clock): the slip estimate (the observer starts on
/// the sliding surface it implies instead of the no-slip one) and, from a checkpoint younger
/// than 1/Λ, the integral e_I (the torque offset it carries: C̄η_d, τ_d, and the point the
/// FWNN learned its weights at, since e_I is an FWNN input). Fast states (observer headings θ̂, estimator pose, last sample time) are never
/// restored. The JSON of the FWNN part is flattened, so a checkpoint holding only FWNN weights
/// (the earlier format) still loads.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct Learned {
    /// FWNN parameters (None for ASMC).
    #[serde(flatten, default)]
    pub fwnn: Option<FwnnWeights>,
    /// ASMC adaptive gains K̂ [N·m] (None for the FWNN controllers).
    #[serde(default)]
    pub asmc_k_hat: Option<[f64; 2]>,
    /// Observer slip estimate î [1] at the checkpoint (None without observer or before the
    /// first step).
    #[serde(default)]
    pub slip: Option<[f64; 2]>,
    /// Integral state e_I [rad] at the checkpoint (None before the first step).
    #[serde(default)]
    pub e_i: Option<[f64; 2]>,
    /// `t_ns` of the last sample stepped before the checkpoint (dates `slip` and `e_i`).
    #[serde(default)]
    pub t_ns: Option<u64>,
}

/// Warm-start priors waiting for the first step after `load_learned`.
#[derive(Clone, Copy, Debug)]
struct WarmPrior {
    t_ns: u64,
    slip: Option<Vector2<f64>>,
    e_i: Option<Vector2<f64>>,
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
    /// Smallest eigenvalue of M̄ [kg·m²]: the chassis inertia a gripping wheel drives.
    lambda_min: f64,
    est: Estimator,
    obs: SlipObserver,
    law: Law,
    tcs: TractionControl,
    scaler: TimeScaler,
    e_i: Vector2<f64>,
    last_t_ns: Option<u64>,
    /// The sampling schedule the steps' intervals come from.
    clock: SampleClock,
    /// The torque commanded at the last step [N·m] (compared with a measured torque).
    last_cmd: Option<Vector2<f64>>,
    /// Last η̂/ω per wheel (the estimator's encoder propagation of v̂) [1].
    last_ratio: Vector2<f64>,
    /// Sample time of the first step since construction or reset (soft start; a warm start
    /// sets it one ramp back) [ns].
    start_t_ns: Option<u64>,
    /// The last step was traction-limited with the reference ahead: slow the reference.
    slow: bool,
    warm: Option<WarmPrior>,
    /// Output mode `velocity`: the rate limit's last command.
    rate: RateLimiter,
    /// Output mode `velocity`: the slip estimate the compensation uses, low-passed.
    slip_lp: SlipFilter,
}

/// A measured torque this far short of the command [N·m] ...
const BASE_CLIP_ABS: f64 = 0.02;
/// ... plus this fraction of the command [1] means the base clipped it.
const BASE_CLIP_REL: f64 = 0.02;

/// The reference `r` moved by δ [s] along itself (first order in the pose, the speeds by their
/// derivatives).
fn shift_reference(r: &Reference, delta_s: f64) -> Reference {
    if delta_s == 0.0 {
        return *r;
    }
    let (sn, cs) = r.theta_r.sin_cos();
    Reference {
        x_r: r.x_r + r.v_r * cs * delta_s,
        y_r: r.y_r + r.v_r * sn * delta_s,
        theta_r: r.theta_r + r.w_r * delta_s,
        v_r: r.v_r + r.v_r_dot * delta_s,
        w_r: r.w_r + r.w_r_dot * delta_s,
        ..*r
    }
}

fn vec2(a: Vector2<f64>) -> [f64; 2] {
    [a.x, a.y]
}

/// The floor cannot deliver the path's longitudinal acceleration: traction control holds both
/// wheels (`held`) while they push the same way (`push`: the torques [N·m] or the wheel-speed
/// set-points [rad/s]), the reference ahead (x_e > 0 [m]): then the reference is slowed. (One
/// wheel held is a yaw demand: slowing the path does little for it, and the catch-up then asks
/// for more.)
fn floor_cannot_follow(held: [bool; 2], push: Vector2<f64>, x_e: f64) -> bool {
    held[0] && held[1] && push[0] * push[1] > 0.0 && x_e > 0.0
}

/// Slip flags per wheel: `TRACTION_*` where traction control held it, `SPIN_*` where the
/// encoder speed ω [rad/s] is over 1.5 × the ground-referred speed η̂ + 5 rad/s.
fn wheel_flags(held: [bool; 2], omega: Vector2<f64>, eta_ground: Vector2<f64>) -> u32 {
    let mut flags = 0;
    for k in 0..2 {
        let (traction, spin) = if k == 0 {
            (slip_flags::TRACTION_LEFT, slip_flags::SPIN_LEFT)
        } else {
            (slip_flags::TRACTION_RIGHT, slip_flags::SPIN_RIGHT)
        };
        if held[k] {
            flags |= traction;
        }
        if omega[k].abs() > 1.5 * eta_ground[k].abs() + 5.0 {
            flags |= spin;
        }
    }
    flags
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
            lambda_min: cfg.robot.m_bar().symmetric_eigenvalues().min(),
            est: Estimator::new(),
            obs: SlipObserver::new(),
            law,
            tcs: TractionControl::new(),
            scaler: TimeScaler::default(),
            e_i: Vector2::zeros(),
            last_t_ns: None,
            clock: SampleClock::new(),
            last_cmd: None,
            last_ratio: Vector2::new(1.0, 1.0),
            start_t_ns: None,
            slow: false,
            warm: None,
            rate: RateLimiter::new(),
            slip_lp: SlipFilter::default(),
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

    /// Clear dynamic state (integrator, observer, estimator, traction control, time scaling,
    /// last time, ASMC gains, pending warm-start priors) and restart the soft start; keep the
    /// learned FWNN weights.
    pub fn reset(&mut self) {
        self.est.reset();
        self.obs.reset();
        self.tcs.reset();
        self.scaler.reset();
        self.e_i = Vector2::zeros();
        self.last_t_ns = None;
        self.clock.reset();
        self.last_cmd = None;
        self.last_ratio = Vector2::new(1.0, 1.0);
        self.start_t_ns = None;
        self.slow = false;
        self.warm = None;
        self.rate.reset();
        self.slip_lp = SlipFilter::default();
        match &mut self.law {
            Law::Hinf(f) => {
                if !f.is_finite() {
                    *f = Fwnn::new(&self.cfg.fwnn);
                }
            }
            Law::Asmc(a) => *a = Asmc::new(&self.cfg.asmc),
        }
    }

    /// What a restart should warm-start from (see [`Learned`]); Some for every kind.
    pub fn learned(&self) -> Option<Learned> {
        let (fwnn, asmc_k_hat) = match &self.law {
            Law::Hinf(f) => (
                Some(FwnnWeights {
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
                None,
            ),
            Law::Asmc(a) => (None, Some(vec2(a.k_hat))),
        };
        let stepped = self.last_t_ns.is_some();
        Some(Learned {
            fwnn,
            asmc_k_hat,
            slip: (self.cfg.kind.has_observer() && self.obs.is_initialised())
                .then(|| vec2(self.obs.slip())),
            e_i: stepped.then(|| vec2(self.e_i)),
            t_ns: self.last_t_ns,
        })
    }

    /// Restore a checkpoint (shape-, range- and finiteness-checked against the configuration
    /// by [`crate::learned_bounds::check_learned`]; nothing changes on error, and the error
    /// names the field and value). The learned parameters take effect at once; the slip and
    /// e_I priors at the next step, if the checkpoint is recent enough then
    /// (`warm_start_max_age_s`) and the controller has not stepped since it was built or reset.
    pub fn load_learned(&mut self, l: &Learned) -> Result<(), ConfigError> {
        crate::learned_bounds::check_learned(l, &self.cfg)?;
        let kind = self.cfg.kind;
        match &mut self.law {
            Law::Hinf(f) => {
                let Some(wts) = &l.fwnn else {
                    return Err(ConfigError::Shape(format!(
                        "checkpoint has no FWNN weights for controller {kind}"
                    )));
                };
                *f = Self::checked_fwnn(f, wts)?;
            }
            Law::Asmc(a) => {
                let Some(k) = l.asmc_k_hat else {
                    return Err(ConfigError::Shape(format!(
                        "checkpoint has no ASMC gains for controller {kind}"
                    )));
                };
                let k_max = self.cfg.asmc.k_max;
                a.k_hat = Vector2::new(k[0].clamp(0.0, k_max), k[1].clamp(0.0, k_max));
            }
        }
        let e_max = self.cfg.robust.e_i_max;
        self.warm = match l.t_ns {
            Some(t_ns) if self.last_t_ns.is_none() && self.cfg.warm_start_max_age_s > 0.0 => {
                Some(WarmPrior {
                    t_ns,
                    slip: l
                        .slip
                        .filter(|_| kind.has_observer())
                        .map(|p| Vector2::new(p[0], p[1])),
                    e_i: l
                        .e_i
                        .map(|p| Vector2::new(p[0], p[1]).map(|v| v.clamp(-e_max, e_max))),
                })
            }
            _ => None,
        };
        Ok(())
    }

    fn checked_fwnn(f: &Fwnn, wts: &FwnnWeights) -> Result<Fwnn, ConfigError> {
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
        Ok(g)
    }

    /// Apply pending warm-start priors on the first step after `load_learned` if the
    /// checkpoint is at most `warm_start_max_age_s` older than `t_ns`; drop them otherwise.
    fn apply_warm(&mut self, t_ns: u64) {
        let Some(w) = self.warm.take() else {
            return;
        };
        if t_ns < w.t_ns {
            return;
        }
        let age_s = (t_ns - w.t_ns) as f64 * 1e-9;
        if age_s > self.cfg.warm_start_max_age_s {
            return;
        }
        // e_I carries a time-varying offset (disturbance, operating point); once the checkpoint
        // is older than the integrator's own settling time 1/Λ a cold e_I re-converges as fast
        // as a stale one would be corrected, so it is only restored from a fresher checkpoint.
        let lam = self.cfg.robust.lambda;
        if let Some(e_i) = w.e_i.filter(|_| lam <= 0.0 || age_s * lam <= 1.0) {
            self.e_i = e_i;
        }
        if w.slip.is_some() || w.e_i.is_some() {
            // Restored state: the restart is not a cold start, so no soft start either (it
            // would only delay the torque the priors already make right).
            let ramp_ns = (self.cfg.soft_start_s * 1e9) as u64;
            self.start_t_ns = Some(t_ns.saturating_sub(ramp_ns));
        }
        if let Some(p) = w.slip {
            self.obs.set_prior(p);
            let i_max = self.cfg.observer.i_max;
            self.last_ratio = p.map(|v| wmr_model::eta_of_slip(1.0, v.clamp(-i_max, i_max)));
        }
    }

    fn state_finite(&self) -> bool {
        let law_ok = match &self.law {
            Law::Hinf(f) => f.is_finite(),
            Law::Asmc(a) => a.is_finite(),
        };
        law_ok
            && self.est.is_finite()
            && self.obs.is_finite()
            && self.tcs.is_finite()
            && self.scaler.is_finite()
            && self.e_i.iter().all(|v| v.is_finite())
    }

    /// One control step; dt from `sample.t_ns` (first step: the nominal dt). Never panics,
    /// never allocates. Missing signals are predicted/held; a non-finite state resets the
    /// controller, outputs zero torque and sets `numerical_fault`.
    pub fn step(&mut self, sample: &Measurement, reference: &Reference) -> ControlOutput {
        let r = reference;
        let reference_finite = [r.x_r, r.y_r, r.theta_r, r.v_r, r.w_r, r.v_r_dot, r.w_r_dot]
            .iter()
            .all(|v| v.is_finite());
        // A non-finite reference is a fault even where a bounded stage (the kinematic
        // corrections) would turn it into a finite torque.
        let out = if reference_finite {
            self.step_inner(sample, reference)
        } else {
            ControlOutput {
                tau: [f64::NAN; 2],
                ..ControlOutput::default()
            }
        };
        let finite = out
            .tau
            .iter()
            .chain(out.omega_d.iter())
            .all(|v| v.is_finite())
            && self.state_finite();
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

    fn step_inner(&mut self, sample: &Measurement, r_given: &Reference) -> ControlOutput {
        if self.warm.is_some() {
            self.apply_warm(sample.t_ns);
        }
        let cfg = &self.cfg;
        // The interval this step integrates over: the sample clock's, from the stamps (lost
        // samples bridged, stamp jitter attenuated), clipped to dt_max.
        let interval = self.clock.interval(&cfg.clock, sample.t_ns, cfg.dt);
        let dt = interval.dt.min(cfg.dt_max);
        // The interval the torque computed now will be held for: the base's period as the
        // clock tracks it. Gains that set a discrete loop's step (the observer's layer, the
        // feedback bound, the wheel-speed loop) are scheduled from it, not from the elapsed
        // interval: a lost sample must not change them for one step (a sliding-mode layer
        // that changes width moves the equivalent injection, measured as a 0.02 jump of the
        // slip estimate and a torque spike to the limit after every lost sample).
        let period = self.clock.period_s().unwrap_or(cfg.dt).min(cfg.dt_max);
        self.last_t_ns = Some(sample.t_ns);
        // Encoders through the calibrated scale (effective radius / model radius).
        let scaled;
        let sample = if cfg.encoder_scale != [1.0, 1.0] {
            let mut m = *sample;
            m.omega_l *= cfg.encoder_scale[0];
            m.omega_r *= cfg.encoder_scale[1];
            scaled = m;
            &scaled
        } else {
            sample
        };
        let t_start = *self.start_t_ns.get_or_insert(sample.t_ns);
        let p = &cfg.robot;
        let st = self
            .est
            .update(&cfg.estimator, sample, dt, cfg.robot.r, self.last_ratio);

        // Ground-referred wheel speeds from the ground-speed and yaw-rate sensors,
        // η = (v̂ ∓ b θ̇)/r: traction control's reference (it must not depend on the observer's
        // health) and the observer's health guard.
        let eta_ground = p.wheel_speeds(st.v, st.w);

        // Slip observer (fwnn-smo) or η̂ = ω (no estimation).
        let (eta_hat, i_hat, i_inst, s_obs, mut flags) = if cfg.kind.has_observer() {
            let mut o =
                self.obs
                    .update(&cfg.observer, p, st.theta, st.v, st.w, st.omega, dt, period);
            let oc = &cfg.observer;
            for k in 0..2 {
                let off = (o.eta_hat[k] - eta_ground[k]).abs();
                if oc.guard_rel > 0.0 && off > oc.guard_rel * eta_ground[k].abs() + oc.guard_abs {
                    o.eta_hat[k] = eta_ground[k];
                    self.obs.reseed(k, eta_ground[k]);
                }
            }
            for k in 0..2 {
                if st.omega[k].abs() > cfg.observer.omega_min {
                    self.last_ratio[k] = (o.eta_hat[k] / st.omega[k]).clamp(0.0, 2.0);
                }
            }
            (o.eta_hat, o.i_report, o.i_hat, o.s, o.flags)
        } else {
            (
                st.omega,
                Vector2::zeros(),
                Vector2::zeros(),
                Vector2::zeros(),
                slip_flags::NO_OBSERVER,
            )
        };
        // The reference was looked up at the sample's stamp; move it to the instant the clock
        // says the sample was taken (first order along the path: a stamp ±100 µs off at 1 m/s
        // is ±0.1 mm of reference, k1·0.1 mm of speed demand, per step).
        let shifted = shift_reference(r_given, self.clock.offset_s());
        // Reference time scaling (slowed while the floor cannot deliver).
        let r = self.scaler.step(&cfg.time_scale, &shifted, self.slow, dt);

        // Kinematic loop on the velocity direction θ + β (β: side-slip angle from v̂_lat), so
        // that a robot creeping sideways in a turn steers its path, not its heading, onto the
        // reference. The reported errors use the heading itself.
        let v_min = 0.05;
        let beta = (st.v_lat * st.v / (st.v * st.v + v_min * v_min))
            .atan()
            .clamp(-cfg.max_side_slip, cfg.max_side_slip);
        let err = tracking_error(st.x, st.y, st.theta, &r);
        let err_ctl = tracking_error(st.x, st.y, st.theta + beta, &r);
        // The error derivatives in η̇_d take the smoothed yaw rate (gyro noise there is
        // multiplied by M̄ in the feedforward, see EstimatorConfig::rate_tau_s); the speed
        // stays raw (its lag, not its noise, mattered: a smoothed v̂ in a braking skid biased
        // ẋ_e and tripled the slip-estimate error on the wet line).
        let kin = auxiliary(
            &cfg.kinematic,
            p,
            err_ctl,
            st.v,
            st.w_smooth,
            &r,
            cfg.speed_limit,
        );

        if cfg.mode == OutputMode::Velocity {
            // The base closes the wheel-speed loop: no dynamic loop, no torque.
            // Slip compensation only where slip is kinematic (traction control off: the paper's
            // prescribed slip, which costs no force). On a tyre the slip is what the wheel
            // speed makes, î = 1 − η̂/ω, and ω_d = η_d ω/η̂ feeds ω back with unit slope: on the
            // dry-floor circle the braking inner wheel ran away into a skid (3.3 m off, against
            // 4.9 mm uncompensated). There the traction window below takes its place.
            let i_comp = if cfg.traction.enabled {
                Vector2::zeros()
            } else {
                self.slip_lp
                    .step(cfg.velocity.slip_tau_s, cfg.velocity.slip_jump, i_inst, dt)
            };
            let mut cmd = match cfg.velocity.law {
                VelocityLaw::Compensated => {
                    velocity_output::compensate(&cfg.velocity, kin.eta_d, i_comp)
                }
                VelocityLaw::OpenLoop => {
                    velocity_output::open_loop(&cfg.velocity, r_given.v_r, r_given.w_r, p.r, p.b)
                }
            };
            // Traction: the set-point inside the window the tyre's peak slip allows (as torque
            // mode's traction control), and the reference slowed while both wheels are held
            // there driving the same way with the robot behind (as in torque mode).
            let held = if cfg.traction.enabled {
                velocity_output::traction_window(
                    &mut cmd,
                    eta_ground,
                    cfg.traction.peak_slip,
                    cfg.traction.omega_margin,
                )
            } else {
                0
            };
            let held = [
                held & velocity_output::LIMITED_LEFT != 0,
                held & velocity_output::LIMITED_RIGHT != 0,
            ];
            let cmd = self.rate.step(&cfg.velocity, cmd, st.omega, dt);
            self.slow = floor_cannot_follow(held, cmd.omega_d, err_ctl.x_e);
            flags |= wheel_flags(held, st.omega, eta_ground);
            return ControlOutput {
                i_hat: vec2(i_hat),
                s_obs: vec2(s_obs),
                slip_flags: flags,
                x_e: err.x_e,
                y_e: err.y_e,
                theta_e: err.theta_e,
                v_lat_hat: st.v_lat,
                ref_delay_s: self.scaler.delay_s(),
                omega_d: vec2(cmd.omega_d),
                wheel_limited: cmd.limited,
                eta_d: vec2(kin.eta_d),
                ..ControlOutput::default()
            };
        }

        // Dynamic loop.
        let rb = &cfg.robust;
        let e = kin.eta_d - eta_hat;
        let e_i_prev = self.e_i;
        let e_i = (self.e_i + e * dt).map(|v| v.clamp(-rb.e_i_max, rb.e_i_max));
        let lam = rb.lambda;
        let s = e + e_i * lam;
        // Nominal model u = M̄(η̇_d + Λe) + C̄(η_d + Λe_I), its term on e kept apart: it is a
        // feedback too (slope M̄Λ on e) and is bounded with the others below.
        let u_model_ff = self.m_bar * kin.eta_d_dot + p.c_bar(st.w) * (kin.eta_d + e_i * lam);
        let u_model_e = self.m_bar * (e * lam);
        let slope_model = self.m_bar[(0, 0)] * lam;

        // Discrete stability of the feedback on s, on the inertia it acts on: the encoder loop
        // (no observer) acts on a wheel that may have lost grip, I_w; the observer loop on the
        // chassis, λ_min(M̄). Its slope on s, G [N·m/(rad/s)] (linear gain plus the sine
        // saturation's slope), is bounded so that G·dt/I ≤ loop_gain_max at the measured dt
        // (see docs/control.md).
        let inertia = if cfg.kind.has_observer() {
            self.lambda_min
        } else {
            p.i_w
        };
        let mut g_max = cfg.loop_gain_max * inertia / period;
        if cfg.kind.has_observer() && cfg.observer_loop_ratio > 0.0 {
            // The observer-fed loop also sees the observer's layer (k_layer [1/s]) and a
            // tyre's slip compliance: its crossover G/λ_min stays k_layer/ratio below it.
            let (k_layer, _) = SlipObserver::scheduled_gains(&cfg.observer, period);
            g_max = g_max.min(inertia * k_layer / cfg.observer_loop_ratio);
        }
        let (tau_law, u_hat, eval) = match &self.law {
            Law::Hinf(f) => {
                let x = f.input(e_i, e, kin.eta_d, kin.eta_d_dot);
                let ev = f.eval(&x);
                let u_hat = if cfg.fwnn.enabled {
                    f.output(&ev)
                } else {
                    Vector2::zeros()
                };
                // Slope on s: g + Kπ/(2φ_s); above the bound both slopes shrink by the same
                // factor (g scaled, the boundary layer widened: K's amplitude is kept).
                let g0 = 1.0 / (2.0 * rb.chi * rb.chi);
                let ff = if rb.model_feedforward { 1.0 } else { 0.0 };
                let slope = g0 + rb.k * std::f64::consts::FRAC_PI_2 / rb.phi_s + ff * slope_model;
                let kappa = (g_max / slope).min(1.0);
                let (g, phi) = (g0 * kappa, rb.phi_s / kappa);
                let mut tau = u_hat + s * g + e_i * rb.n;
                tau.x += rb.k * sine_sat(s.x, phi);
                tau.y += rb.k * sine_sat(s.y, phi);
                if rb.model_feedforward {
                    tau += u_model_ff + u_model_e * kappa;
                }
                (tau, u_hat, Some(ev))
            }
            Law::Asmc(a) => {
                let k_hat = a.k_hat.x.max(a.k_hat.y);
                let slope =
                    cfg.asmc.k_d + k_hat * std::f64::consts::FRAC_PI_2 / cfg.asmc.phi + slope_model;
                let kappa = (g_max / slope.max(1e-12)).min(1.0);
                let u_model = u_model_ff + u_model_e * kappa;
                (u_model + a.feedback(&cfg.asmc, s, kappa), u_model, None)
            }
        };

        // Traction control.
        let tau_meas = (sample.valid & measured::MEASURED_TORQUE != 0
            && sample.tau_meas_l.is_finite()
            && sample.tau_meas_r.is_finite())
        .then(|| Vector2::new(sample.tau_meas_l, sample.tau_meas_r));
        let tc = self.tcs.limit(
            &cfg.traction,
            p.i_w,
            tau_law,
            st.omega,
            eta_ground,
            tau_meas,
            dt,
            period,
        );
        let mut tau_raw = tc.tau;

        // Soft start: torque ramps in over soft_start_s after a (re)start.
        let ramp = if cfg.soft_start_s > 0.0 {
            ((sample.t_ns.saturating_sub(t_start)) as f64 * 1e-9 / cfg.soft_start_s).min(1.0)
        } else {
            1.0
        };
        tau_raw *= ramp;

        // Torque limit and anti-windup (conditional integration).
        let lim = cfg.torque_limit;
        let mut tau = tau_raw;
        let mut sat = 0u32;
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
        // The base's own limit: when it reports the torque it applied (motor current), a
        // measured torque short of the last command, in the command's direction, means the base
        // clipped below the configured limit; the wheel is saturated all the same.
        if let (Some(m), Some(c)) = (tau_meas, self.last_cmd) {
            for k in 0..2 {
                let short = c[k].abs() - m[k].abs();
                if c[k] * m[k] >= 0.0 && short > BASE_CLIP_ABS + BASE_CLIP_REL * c[k].abs() {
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
            let wound = (sat & bit != 0 && tau_raw[k] * e[k] > 0.0) || tc.limited[k];
            if wound {
                e_i_new[k] = e_i_prev[k];
            }
        }
        self.e_i = e_i_new;
        self.tcs.applied(st.omega, tau);
        self.last_cmd = Some(tau);
        let limited = tc.limited[0] || tc.limited[1];
        self.slow = floor_cannot_follow(tc.limited, tau, err_ctl.x_e);

        // Adaptation, frozen while saturating, traction-limited, speed-limited or ramping.
        if sat == 0 && !limited && !kin.limited && ramp >= 1.0 {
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

        flags |= wheel_flags(tc.limited, st.omega, eta_ground);

        ControlOutput {
            tau: vec2(tau),
            saturated: sat,
            i_hat: vec2(i_hat),
            s_obs: vec2(s_obs),
            slip_flags: flags,
            x_e: err.x_e,
            y_e: err.y_e,
            theta_e: err.theta_e,
            s: vec2(s),
            u_hat: vec2(u_hat),
            numerical_fault: false,
            v_lat_hat: st.v_lat,
            ref_delay_s: self.scaler.delay_s(),
            omega_d: [0.0; 2],
            wheel_limited: 0,
            eta_d: vec2(kin.eta_d),
        }
    }
}
