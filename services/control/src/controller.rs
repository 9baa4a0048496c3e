//! The composed controller: a pipeline of named stages, each a type with its own state and
//! its own config section, run in this order by [`Controller::step`]:
//!
//! 1. sample clock (`sample_clock`): the interval this step integrates over and the base's
//!    period;
//! 2. encoder scale (`encoder_scale`): the calibrated effective radius;
//! 3. estimator (`estimator`): pose, speeds, yaw rate, side slip;
//! 4. slip stage (`slip_stage`): η̂ from the slip observer (`smo`) or the encoders (`none`);
//! 5. reference (`time_scale`): moved to the sample's instant, slowed while the floor cannot
//!    deliver;
//! 6. kinematic loop (`kinematic`): η_d, η̇_d on the velocity direction;
//! 7. in output mode `velocity`: the velocity stage (`velocity_stage`) and done; in mode
//!    `torque`, the dynamic loop: surface (`dynamic_loop`), law (`law`: FWNN + H∞ or ASMC),
//!    traction control (`traction`), soft start, then the torque limit with anti-windup
//!    (`actuator`), and the law's adaptation.
//!
//! One value per robot, no global state, deterministic: the output is a pure function of the
//! configuration and the sequence of (sample, reference) inputs (time comes from
//! `sample.t_ns`, never from a wall clock). `step` allocates nothing (fixed-size nalgebra types).

use crate::actuator::{measured_torque, SoftStart, TorqueLimit};
use crate::checkpoint::{self, WarmPrior};
use crate::config::{ConfigError, ControllerConfig, ControllerKind};
use crate::dynamic_loop::{slope_bound, NominalModel, Surface};
use crate::encoder_scale::scaled;
use crate::estimator::{EstState, Estimator};
use crate::flags::slip as slip_flags;
use crate::kinematic::{track, Tracking};
use crate::law::Law;
use crate::observer::ObserverOutput;
use crate::sample_clock::SampleClock;
use crate::slip_stage::SlipStage;
use crate::time_scale::{shift_reference, TimeScaler};
use crate::traction::{floor_cannot_follow, wheel_flags, TractionControl};
use crate::velocity_output::OutputMode;
use crate::velocity_stage::VelocityStage;
use nalgebra::{Matrix2, Vector2};
use wmr_model::{Measurement, Reference};

pub use crate::checkpoint::{FwnnWeights, Learned};
pub use crate::output::ControlOutput;

/// A controller for one robot.
#[derive(Clone, Debug)]
pub struct Controller {
    cfg: ControllerConfig,
    m_bar: Matrix2<f64>,
    /// Smallest eigenvalue of M̄ [kg·m²]: the chassis inertia a gripping wheel drives.
    lambda_min: f64,
    clock: SampleClock,
    est: Estimator,
    slip: SlipStage,
    scaler: TimeScaler,
    velocity: VelocityStage,
    surface: Surface,
    law: Law,
    tcs: TractionControl,
    soft_start: SoftStart,
    limit: TorqueLimit,
    /// The last step was traction-limited with the reference ahead: slow the reference.
    slow: bool,
    /// `t_ns` of the last sample stepped.
    last_t_ns: Option<u64>,
    warm: Option<WarmPrior>,
}

/// The intervals of one step [s].
#[derive(Clone, Copy, Debug)]
struct Timing {
    /// The interval this step integrates over: the sample clock's, from the stamps (lost
    /// samples bridged, stamp jitter attenuated), clipped to dt_max.
    dt: f64,
    /// The interval the torque computed now will be held for: the base's period as the clock
    /// tracks it. Gains that set a discrete loop's step (the observer's layer, the feedback
    /// bound, the wheel-speed loop) are scheduled from it, not from the elapsed interval: a
    /// lost sample must not change them for one step (a sliding-mode layer that changes width
    /// moves the equivalent injection, measured as a 0.02 jump of the slip estimate and a
    /// torque spike to the limit after every lost sample).
    period: f64,
}

/// What the stages shared by both output modes produced.
struct Shared<'a> {
    sample: &'a Measurement,
    r_given: &'a Reference,
    timing: Timing,
    st: EstState,
    /// Ground-referred wheel speeds from the ground-speed and yaw-rate sensors,
    /// η = (v̂ ∓ b θ̇)/r [rad/s]: traction control's reference (it must not depend on the
    /// observer's health) and the observer's health guard.
    eta_ground: Vector2<f64>,
    slip: ObserverOutput,
    track: Tracking,
}

impl Controller {
    /// Build from a validated config.
    pub fn new(cfg: &ControllerConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        Ok(Self {
            cfg: cfg.clone(),
            m_bar: cfg.robot.m_bar(),
            lambda_min: cfg.robot.m_bar().symmetric_eigenvalues().min(),
            clock: SampleClock::new(),
            est: Estimator::new(),
            slip: SlipStage::new(cfg.kind.observer()),
            scaler: TimeScaler::default(),
            velocity: VelocityStage::default(),
            surface: Surface::default(),
            law: Law::new(cfg),
            tcs: TractionControl::new(),
            soft_start: SoftStart::default(),
            limit: TorqueLimit::default(),
            slow: false,
            last_t_ns: None,
            warm: None,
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

    /// Clear dynamic state (every stage's, the last time, ASMC gains, pending warm-start
    /// priors) and restart the soft start; keep the learned FWNN weights.
    pub fn reset(&mut self) {
        self.clock.reset();
        self.est.reset();
        self.slip.reset();
        self.scaler.reset();
        self.velocity.reset();
        self.surface = Surface::default();
        self.law.reset(&self.cfg);
        self.tcs.reset();
        self.soft_start.reset();
        self.limit.reset();
        self.slow = false;
        self.last_t_ns = None;
        self.warm = None;
    }

    /// What a restart should warm-start from (see [`Learned`]); Some for every kind.
    pub fn learned(&self) -> Option<Learned> {
        let stepped = self.last_t_ns.is_some();
        let e_i = stepped.then(|| self.surface.e_i());
        Some(checkpoint::take(
            &self.law,
            self.slip.slip(),
            e_i,
            self.last_t_ns,
        ))
    }

    /// Restore a checkpoint (shape-, range- and finiteness-checked against the configuration
    /// by [`crate::learned_bounds::check_learned`]; nothing changes on error, and the error
    /// names the field and value). The learned parameters take effect at once; the slip and
    /// e_I priors at the next step, if the checkpoint is recent enough then
    /// (`warm_start_max_age_s`) and the controller has not stepped since it was built or reset.
    pub fn load_learned(&mut self, l: &Learned) -> Result<(), ConfigError> {
        crate::learned_bounds::check_learned(l, &self.cfg)?;
        checkpoint::restore_law(&mut self.law, l, &self.cfg)?;
        self.warm = WarmPrior::of(l, &self.cfg, self.last_t_ns.is_none());
        Ok(())
    }

    fn state_finite(&self) -> bool {
        self.law.is_finite()
            && self.est.is_finite()
            && self.slip.is_finite()
            && self.tcs.is_finite()
            && self.scaler.is_finite()
            && self.surface.is_finite()
    }

    /// One control step; dt from `sample.t_ns` (first step: the nominal dt). Never panics,
    /// never allocates. Missing signals are predicted/held; a non-finite reference or state
    /// resets the controller, outputs zero torque and sets `numerical_fault`.
    pub fn step(&mut self, sample: &Measurement, r_given: &Reference) -> ControlOutput {
        // A non-finite reference is a fault even where a bounded stage (the kinematic
        // corrections) would turn it into a finite torque.
        if !reference_finite(r_given) {
            return self.fault();
        }
        if let Some(w) = self.warm.take() {
            let (surface, slip) = (&mut self.surface, &mut self.slip);
            w.apply(&self.cfg, sample.t_ns, surface, &mut self.soft_start, slip);
        }
        let timing = self.timing(sample.t_ns);
        let sample = &scaled(self.cfg.encoder_scale, sample);
        self.soft_start.start(sample.t_ns);
        let st = self.estimate(sample, timing);
        let eta_ground = self.cfg.robot.wheel_speeds(st.v, st.w);
        let slip = self.observe(&st, eta_ground, timing);
        let r = self.reference(r_given, timing);
        let track = self.track(&st, &r);
        let shared = Shared {
            sample,
            r_given,
            timing,
            st,
            eta_ground,
            slip,
            track,
        };
        let out = match self.cfg.mode {
            OutputMode::Velocity => self.velocity_output(&shared),
            OutputMode::Torque => self.torque_output(&shared),
        };
        self.checked(out)
    }

    /// The estimator's stage.
    fn estimate(&mut self, sample: &Measurement, t: Timing) -> EstState {
        let cfg = &self.cfg;
        let ratio = self.slip.ratio();
        self.est
            .update(&cfg.estimator, sample, t.dt, cfg.robot.r, ratio)
    }

    /// The slip stage.
    fn observe(&mut self, st: &EstState, eta_ground: Vector2<f64>, t: Timing) -> ObserverOutput {
        let cfg = &self.cfg;
        self.slip
            .step(&cfg.observer, &cfg.robot, st, eta_ground, t.dt, t.period)
    }

    /// The reference stage: moved to the sample's instant, then time-scaled.
    fn reference(&mut self, r_given: &Reference, t: Timing) -> Reference {
        let shifted = shift_reference(r_given, self.clock.offset_s());
        self.scaler
            .step(&self.cfg.time_scale, &shifted, self.slow, t.dt)
    }

    /// The kinematic stage.
    fn track(&self, st: &EstState, r: &Reference) -> Tracking {
        let cfg = &self.cfg;
        track(
            &cfg.kinematic,
            &cfg.robot,
            st,
            r,
            cfg.max_side_slip,
            cfg.speed_limit,
        )
    }

    /// `out` if it and the state are finite, else a numerical fault.
    fn checked(&mut self, out: ControlOutput) -> ControlOutput {
        let finite = out
            .tau
            .iter()
            .chain(out.omega_d.iter())
            .all(|v| v.is_finite());
        if finite && self.state_finite() {
            out
        } else {
            self.fault()
        }
    }

    /// A numerical fault: reset, zero command.
    fn fault(&mut self) -> ControlOutput {
        self.reset();
        ControlOutput {
            numerical_fault: true,
            slip_flags: if self.slip.has_observer() {
                0
            } else {
                slip_flags::NO_OBSERVER
            },
            ..ControlOutput::default()
        }
    }

    /// The sample clock's stage: this step's intervals.
    fn timing(&mut self, t_ns: u64) -> Timing {
        let cfg = &self.cfg;
        let interval = self.clock.interval(&cfg.clock, t_ns, cfg.dt);
        self.last_t_ns = Some(t_ns);
        Timing {
            dt: interval.dt.min(cfg.dt_max),
            period: self.clock.period_s().unwrap_or(cfg.dt).min(cfg.dt_max),
        }
    }

    /// Output mode `velocity`: the base closes the wheel-speed loop; no dynamic loop, no
    /// torque. The reference is slowed while both wheels are held in the traction window
    /// driving the same way with the robot behind (as in torque mode).
    fn velocity_output(&mut self, c: &Shared) -> ControlOutput {
        let kin = &c.track.kin;
        let v = self.velocity.step(
            &self.cfg,
            kin.eta_d,
            c.slip.i_hat,
            c.eta_ground,
            c.st.omega,
            c.r_given,
            c.timing.dt,
        );
        self.slow = floor_cannot_follow(v.held, v.cmd.omega_d, c.track.err_ctl.x_e);
        ControlOutput {
            omega_d: [v.cmd.omega_d.x, v.cmd.omega_d.y],
            wheel_limited: v.cmd.limited,
            slip_flags: c.slip.flags | wheel_flags(v.held, c.st.omega, c.eta_ground),
            ..self.report(c)
        }
    }

    /// Output mode `torque`: the dynamic loop.
    fn torque_output(&mut self, c: &Shared) -> ControlOutput {
        let (cfg, kin) = (&self.cfg, &c.track.kin);
        let x = self
            .surface
            .advance(&cfg.robust, kin.eta_d - c.slip.eta_hat, c.timing.dt);
        let model = NominalModel::at(&self.m_bar, &cfg.robot, cfg.robust.lambda, c.st.w, kin, &x);
        let g_max = slope_bound(
            cfg,
            self.slip.has_observer(),
            self.lambda_min,
            c.timing.period,
        );
        let law = self.law.command(cfg, kin, &x, &model, g_max);
        let tau_meas = measured_torque(c.sample);
        let (dt, period) = (c.timing.dt, c.timing.period);
        let (omega, eta_ground) = (c.st.omega, c.eta_ground);
        let tc = self.tcs.limit(
            &cfg.traction,
            cfg.robot.i_w,
            law.tau,
            omega,
            eta_ground,
            tau_meas,
            dt,
            period,
        );
        let ramp = self.soft_start.ramp(cfg.soft_start_s, c.sample.t_ns);
        let tau_raw = tc.tau * ramp;
        let (tau, sat) = self.limit.apply(cfg.torque_limit, tau_raw, tau_meas);
        self.surface.commit(&x, sat, tau_raw, tc.limited);
        self.tcs.applied(omega, tau);
        self.slow = floor_cannot_follow(tc.limited, tau, c.track.err_ctl.x_e);
        // Adaptation, frozen while saturating, traction-limited, speed-limited or ramping.
        let limited = tc.limited[0] || tc.limited[1];
        if sat == 0 && !limited && !kin.limited && ramp >= 1.0 {
            self.law.adapt(&self.cfg, &law, x.s, dt);
        }
        ControlOutput {
            tau: [tau.x, tau.y],
            saturated: sat,
            slip_flags: c.slip.flags | wheel_flags(tc.limited, omega, eta_ground),
            s: [x.s.x, x.s.y],
            u_hat: [law.u_hat.x, law.u_hat.y],
            ..self.report(c)
        }
    }

    /// The fields both output modes report alike.
    fn report(&self, c: &Shared) -> ControlOutput {
        let (slip, err) = (&c.slip, &c.track.err);
        ControlOutput {
            i_hat: [slip.i_report.x, slip.i_report.y],
            s_obs: [slip.s.x, slip.s.y],
            slip_flags: slip.flags,
            x_e: err.x_e,
            y_e: err.y_e,
            theta_e: err.theta_e,
            v_lat_hat: c.st.v_lat,
            ref_delay_s: self.scaler.delay_s(),
            eta_d: [c.track.kin.eta_d.x, c.track.kin.eta_d.y],
            ..ControlOutput::default()
        }
    }
}

fn reference_finite(r: &Reference) -> bool {
    [r.x_r, r.y_r, r.theta_r, r.v_r, r.w_r, r.v_r_dot, r.w_r_dot]
        .iter()
        .all(|v| v.is_finite())
}
