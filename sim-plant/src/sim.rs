//! The simulated base, period by period: measure, take a torque, integrate.
//!
//! [`Simulation`] is the plant as a system with one input (the torque [τ_l, τ_r] held over a
//! period) and two outputs per period (the [`Measurement`] a base would send and the
//! [`Truth`] only a simulator knows). It records what it did in a [`Trace`]; it knows nothing
//! about references, controllers or tracking errors (the closed-loop crate evaluates runs).
//!
//! It runs one of two models: the scheduled-slip wheel-space model ([`crate::plant`]) or, with
//! a floor, the traction model ([`crate::traction`]). Either way the sensors see the encoder
//! wheel speeds ω, the IMU yaw rate, the axle midpoint's pose and its forward ground speed,
//! and [`Simulation::state`] is [x, y, θ, η_l, η_r] (η_k = v_k/r, ground-referred, nominal r).
//!
//! Per period k, [`Simulation::sample`] builds the base's fresh measurement (sensors; the
//! torque report of [`crate::actuator`]; the timestamp, jittered by [`crate::link`]) and hands
//! it to the link, which decides what reaches the controller this period:
//! [`PlantStep::sent`] (the measurement of period k − latency_periods, `None` when lost or
//! not yet due). Without link faults `sent` is `Some(measurement)`. Whatever arrives, the
//! plant integrates the period with the torque it is given in [`Simulation::apply`] (a
//! caller with nothing to answer holds the last one). The wheels' true radii
//! ([`crate::wheels`]) enter both models; the true slip stays relative to them.

use crate::actuator::TorqueReport;
use crate::base::{BaseKind, SpeedLoop};
use crate::link::Link;
use crate::plant::{Plant, State};
use crate::sensors::{Sensors, TrueSignals};
use crate::slip_timeline::SlipTimeline;
use crate::spec::{PlantSpec, SpecError};
use crate::trace::{Trace, TraceRow};
use crate::traction::{Traction, TractionState, MIN_SUBSTEPS};
use wmr_model::Measurement;

/// What only the simulator knows at the start of a period.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Truth {
    /// Sample time [ns].
    pub t_ns: u64,
    /// True axle-midpoint pose x [m], y [m], θ [rad].
    pub pose: [f64; 3],
    /// True ground speed v [m/s] and yaw rate w [rad/s].
    pub v: f64,
    /// True yaw rate [rad/s].
    pub w: f64,
    /// True slip ratios [i_l, i_r] [1], relative to the wheels' true radii r·radius_scale
    /// (a pure radius error is zero slip): the schedule's, or in the traction model
    /// `wmr_model::slip_ratio` (both signs, in [−1, 1]; (r ω − v)/max(|r ω|, |v|) forwards).
    pub slip: [f64; 2],
    /// Disturbance torque τ_d [N·m].
    pub tau_d: [f64; 2],
    /// Torque applied over the previous period [N·m].
    pub tau_prev: [f64; 2],
    /// Lateral (side-slip) velocity of the axle midpoint, robot frame, + left [m/s].
    pub v_lat: f64,
    /// Friction coefficient under [left, right] wheel [1] (0: not modelled).
    pub mu: [f64; 2],
}

/// One period's outputs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantStep {
    /// Period index k (the fresh measurement's sequence number).
    pub k: u64,
    /// What the base measures this period (fresh; its `t_ns` carries the link's stamp error).
    pub measurement: Measurement,
    /// What reaches the controller this period: `None` when the sample is lost (or, under
    /// latency N, in the first N periods); the measurement of period k − N under latency;
    /// `Some(measurement)` with no link faults.
    pub sent: Option<Measurement>,
    /// Period index (the sensor sample's sequence number) of the measurement in `sent`:
    /// k − latency_periods (saturating at 0; k without latency).
    pub sent_k: u64,
    /// What is true.
    pub truth: Truth,
}

/// The plant model and its state.
#[derive(Clone, Debug)]
enum Model {
    /// Scheduled slip: wheel-space model, state [x, y, θ, η_l, η_r].
    Scheduled { plant: Plant, state: State },
    /// Slip from the floor: traction model.
    Traction {
        model: Box<Traction>,
        state: TractionState,
    },
}

/// What a period is driven with.
#[derive(Clone, Copy, Debug)]
enum Drive {
    /// A torque held over the period [N·m].
    Torque([f64; 2]),
    /// Wheel-speed set-points [rad/s] for the base's loop.
    Speed([f64; 2]),
}

/// The true signals of one instant, in either model.
struct Now {
    state: State,
    omega: [f64; 2],
    slip: [f64; 2],
    v: f64,
    w: f64,
    v_lat: f64,
    mu: [f64; 2],
}

/// A running simulation.
#[derive(Clone, Debug)]
pub struct Simulation {
    spec: PlantSpec,
    /// The spec's slip schedule, indexed by time.
    slip: SlipTimeline,
    model: Model,
    payload_on: bool,
    sensors: Sensors,
    torque_report: TorqueReport,
    link: Link,
    k: u64,
    total: u64,
    dt_ns: u64,
    last_tau: [f64; 2],
    pending: Option<PlantStep>,
    trace: Trace,
    diverged: bool,
    saturated_steps: u64,
    /// The base's wheel-speed loop (a velocity base, `[plant.base] kind = "velocity"`).
    speed_loop: Option<SpeedLoop>,
}

impl Simulation {
    /// Start a plant at t = 0.
    pub fn new(spec: &PlantSpec) -> Result<Self, SpecError> {
        spec.validate()?;
        let set = spec.sensors.resolve().map_err(SpecError::Invalid)?;
        let i = spec.initial;
        let total = spec.steps();
        let model = match &spec.floor {
            None => {
                let eta = spec.robot.wheel_speeds(i.v, i.w);
                Model::Scheduled {
                    plant: Plant::new(spec.robot),
                    state: [i.x, i.y, i.theta, eta.x, eta.y],
                }
            }
            Some(floor) => {
                let model = Traction::new(spec.robot, spec.tyre_params(), floor.clone())
                    .with_radius_scale(spec.wheels.radius_scale);
                let state = model.rolling(i.x, i.y, i.theta, i.v, i.w);
                Model::Traction {
                    model: Box::new(model),
                    state,
                }
            }
        };
        let base = spec.base_spec();
        let speed_loop = (base.kind == BaseKind::Velocity).then(|| {
            let mut l = SpeedLoop::new(&base, &spec.robot);
            // Rolling at the start: the loop holds the torque that keeps the robot rolling,
            // C̄(w) η (the Coriolis term of the wheel-space model).
            let eta = spec.robot.wheel_speeds(i.v, i.w);
            let hold = spec.robot.c_bar(i.w) * eta;
            l.preload([hold.x, hold.y]);
            l
        });
        Ok(Self {
            speed_loop,
            spec: spec.clone(),
            slip: SlipTimeline::new(&spec.slip),
            model,
            payload_on: false,
            sensors: Sensors::new(set, spec.dt_s, spec.seed),
            torque_report: TorqueReport::new(spec.actuator, spec.seed),
            link: Link::new(spec.link, spec.seed),
            k: 0,
            total,
            dt_ns: spec.dt_ns(),
            last_tau: [0.0; 2],
            pending: None,
            trace: Trace::with_capacity(total as usize),
            diverged: false,
            saturated_steps: 0,
        })
    }

    /// The plant's description.
    pub fn spec(&self) -> &PlantSpec {
        &self.spec
    }
    /// True when every period ran or the plant diverged.
    pub fn is_done(&self) -> bool {
        self.diverged || self.k >= self.total
    }
    /// The plant state ran away (non-finite, or a wheel speed |η| (scheduled) or |ω|
    /// (traction) > 1e4 rad/s).
    pub fn diverged(&self) -> bool {
        self.diverged
    }
    /// Periods of the full run.
    pub fn steps_total(&self) -> u64 {
        self.total
    }
    /// Index of the current period.
    pub fn step_index(&self) -> u64 {
        self.k
    }
    /// Current time [s].
    pub fn time(&self) -> f64 {
        self.k as f64 * self.spec.dt_s
    }
    /// Current plant state [x, y, θ, η_l, η_r] (η_k = v_k/r in the traction model).
    pub fn state(&self) -> State {
        self.now().state
    }
    /// The traction model's full state [x, y, θ, u, v_y, w, ω_l, ω_r] (None: scheduled slip).
    pub fn traction_state(&self) -> Option<TractionState> {
        match &self.model {
            Model::Traction { state, .. } => Some(*state),
            Model::Scheduled { .. } => None,
        }
    }
    /// The traction model (None: scheduled slip).
    pub fn traction(&self) -> Option<&Traction> {
        match &self.model {
            Model::Traction { model, .. } => Some(model),
            Model::Scheduled { .. } => None,
        }
    }
    /// The robot's parameters now (with the payload once it is on).
    pub fn robot(&self) -> wmr_model::RobotParams {
        match &self.model {
            Model::Traction { model, .. } => model.p,
            Model::Scheduled { plant, .. } => plant.p,
        }
    }
    /// Periods in which the applied torque was at the actuator limit.
    pub fn saturated_steps(&self) -> u64 {
        self.saturated_steps
    }
    /// What the plant did, period by period.
    pub fn trace(&self) -> &Trace {
        &self.trace
    }

    /// The true signals now.
    fn now(&self) -> Now {
        match &self.model {
            Model::Scheduled { plant, state: s } => {
                let slip = self.slip.at(self.time());
                let (v, w) = plant.p.body_speeds(&nalgebra::Vector2::new(s[3], s[4]));
                Now {
                    state: *s,
                    omega: self.spec.wheels.encoder([s[3], s[4]], slip),
                    slip,
                    v,
                    w,
                    v_lat: 0.0,
                    mu: [0.0; 2],
                }
            }
            Model::Traction { model, state: s } => {
                let vk = model.ground_speeds(s);
                let r = model.p.r;
                Now {
                    state: [s[0], s[1], s[2], vk[0] / r, vk[1] / r],
                    omega: [s[6], s[7]],
                    slip: model.true_slip(s),
                    v: s[3],
                    w: s[5],
                    v_lat: s[4],
                    mu: model.mu_under(s),
                }
            }
        }
    }

    /// Outputs of the current period (module doc). Calling it again before `apply` returns
    /// the same values (the link and the noise advance once per period).
    pub fn sample(&mut self) -> PlantStep {
        if let Some(p) = self.pending {
            return p;
        }
        let t = self.time();
        let t_ns = self.k * self.dt_ns;
        let n = self.now();
        let s = n.state;
        let tr = TrueSignals {
            omega: n.omega,
            yaw_rate: n.w,
            pos: [s[0], s[1]],
            theta: s[2],
            v: n.v,
        };
        let mut measurement = self.sensors.measure(self.k, t_ns, &tr);
        self.torque_report.fill(self.last_tau, &mut measurement);
        measurement.t_ns = self.link.stamp(t_ns);
        let step = PlantStep {
            k: self.k,
            measurement,
            sent: self.link.deliver(measurement),
            sent_k: self
                .k
                .saturating_sub(u64::from(self.spec.link.latency_periods)),
            truth: Truth {
                t_ns,
                pose: [s[0], s[1], s[2]],
                v: n.v,
                w: n.w,
                slip: n.slip,
                tau_d: self.spec.disturbance.at(t),
                tau_prev: self.last_tau,
                v_lat: n.v_lat,
                mu: n.mu,
            },
        };
        self.pending = Some(step);
        step
    }

    /// True if the base takes wheel-speed commands (`[plant.base] kind = "velocity"`).
    pub fn takes_wheel_speeds(&self) -> bool {
        self.speed_loop.is_some()
    }

    /// Apply the base's command over one period: a torque τ [N·m] (torque base, as
    /// [`Simulation::apply`]) or encoder wheel-speed set-points ω_d [rad/s] (velocity base:
    /// its PI loop turns them into torque at every loop sub-step, `crate::base`). Returns the
    /// torque applied (a velocity base: the period's mean).
    pub fn apply_command(&mut self, command: [f64; 2]) -> [f64; 2] {
        if self.speed_loop.is_some() {
            self.advance(Drive::Speed(command))
        } else {
            self.apply(command)
        }
    }

    /// Apply torque τ [N·m] over one period (non-finite values count as 0, actuator limits
    /// applied), record the period and advance. Returns the torque actually applied; no-op
    /// (zero) once done.
    pub fn apply(&mut self, tau: [f64; 2]) -> [f64; 2] {
        self.advance(Drive::Torque(tau))
    }

    fn advance(&mut self, drive: Drive) -> [f64; 2] {
        if self.is_done() {
            return [0.0; 2];
        }
        let step = self.sample();
        self.pending = None;
        let mut nonfinite = false;
        let mut finite = |mut v: [f64; 2]| {
            for x in v.iter_mut() {
                if !x.is_finite() {
                    nonfinite = true;
                    *x = 0.0;
                }
            }
            v
        };
        let drive = match drive {
            Drive::Torque(t) => Drive::Torque(finite(t)),
            Drive::Speed(w) => Drive::Speed(finite(w)),
        };
        let lim = self.spec.actuator.torque_limit;
        let clip = |mut t: [f64; 2]| {
            if let Some(lim) = lim {
                for v in t.iter_mut() {
                    *v = v.clamp(-lim, lim);
                }
            }
            t
        };
        let at_limit = |t: &[f64; 2]| lim.is_some_and(|lim| t.iter().any(|v| v.abs() >= lim));
        let n = self.now();
        let t = self.time();
        if let Some(p) = self.spec.payload {
            if !self.payload_on && p.is_on(t) {
                self.payload_on = true;
                let loaded = p.loaded(&self.spec.robot);
                match &mut self.model {
                    Model::Scheduled { plant, .. } => *plant = Plant::new(loaded),
                    Model::Traction { model, .. } => model.set_robot(loaded),
                }
            }
        }
        let dist = self.spec.disturbance;
        let wheels = self.spec.wheels;
        let dt = self.spec.dt_s;
        let loop_steps = self.spec.base_spec().substeps(dt);
        let mut speed_loop = self.speed_loop;
        let mut saturated = false;
        let mut tau_sum = [0.0; 2];
        let mut torque_of = |omega: [f64; 2], h: f64| -> [f64; 2] {
            let raw = match (drive, speed_loop.as_mut()) {
                (Drive::Speed(w), Some(l)) => l.torque(w, omega, h),
                (Drive::Speed(_), None) => [0.0; 2],
                (Drive::Torque(t), _) => t,
            };
            saturated |= at_limit(&raw);
            let tau = clip(raw);
            tau_sum[0] += tau[0] * h;
            tau_sum[1] += tau[1] * h;
            tau
        };
        let speed = matches!(drive, Drive::Speed(_));
        let ok = match &mut self.model {
            Model::Scheduled { plant, state } => {
                let mut steps = self.spec.plant_substeps.max(1);
                if speed {
                    steps = steps.max(loop_steps);
                }
                let h = dt / steps as f64;
                let slip = n.slip;
                let mut st = *state;
                let mut tau = [0.0; 2];
                for j in 0..steps {
                    if speed || j == 0 {
                        tau = torque_of(wheels.encoder([st[3], st[4]], slip), h);
                    }
                    // The η dynamics see the wheel torques over the radius scale (crate::wheels).
                    let tau_eta = wheels.on_eta(tau);
                    st = plant.rk4(&st, t + j as f64 * h, h, tau_eta, |tt| {
                        wheels.on_eta(dist.at(tt))
                    });
                }
                *state = st;
                st.iter().all(|v| v.is_finite()) && st[3].abs() <= 1e4 && st[4].abs() <= 1e4
            }
            Model::Traction { model, state } => {
                let mut steps = self.spec.plant_substeps.max(MIN_SUBSTEPS);
                if speed {
                    steps = steps.max(loop_steps);
                }
                let h = dt / steps as f64;
                let mut st = *state;
                let mut tau = [0.0; 2];
                for j in 0..steps {
                    if speed || j == 0 {
                        tau = torque_of([st[6], st[7]], h);
                    }
                    let net = |tt: f64| {
                        let d = dist.at(tt);
                        [tau[0] - d[0], tau[1] - d[1]]
                    };
                    let tj = t + j as f64 * h;
                    let rate = dist.rate(tj);
                    st = model.ros2(&st, h, net(tj), net(tj + h), [-rate[0], -rate[1]]);
                }
                *state = st;
                st.iter().all(|v| v.is_finite()) && st[6].abs() <= 1e4 && st[7].abs() <= 1e4
            }
        };
        self.speed_loop = speed_loop;
        if saturated {
            self.saturated_steps += 1;
        }
        // The torque of the period: a torque base's own; a velocity base's mean (its loop ran
        // at every sub-step).
        let tau = match drive {
            Drive::Torque(t) => clip(t),
            Drive::Speed(_) => [tau_sum[0] / dt, tau_sum[1] / dt],
        };
        self.trace.push(TraceRow {
            k: self.k,
            t_ns: step.truth.t_ns,
            state: n.state,
            omega: n.omega,
            slip: n.slip,
            tau,
            v_lat: n.v_lat,
            mu: n.mu,
        });
        self.last_tau = tau;
        self.k += 1;
        if nonfinite || !ok {
            self.diverged = true;
        }
        tau
    }
}
