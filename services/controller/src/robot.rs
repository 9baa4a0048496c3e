//! The control loop of one robot, without any network and without any kind of base: typed
//! messages in, typed messages out.
//!
//! [`RobotLoop`] owns everything one robot needs (controller, sequence guards, reference
//! track, mode, counters). A kind of base (`crate::base`: the wmr wire protocol, the ROS 2
//! profile) decodes its payloads into [`SensorSample`]s and [`ReferenceSample`]s and encodes
//! the [`Outgoing`] messages into its own; the Zenoh layer (`server.rs`) moves the bytes.
//! Keeping this free of I/O makes every safety rule (reject and count bad input, watchdog,
//! stale reference, numerical faults) testable without a network, and keeps the hot path to
//! validate → step with no allocation.
//!
//! One file on purpose: the handlers share one state machine (mode, sequence guards) whose
//! rules read best side by side; its tests are in `robot_tests.rs`.

use std::time::{Duration, Instant};

use wmr_control::{ControlOutput, Controller};
use wmr_protocol::{
    Accepted, CommandKind, ControllerMode, ControllerStatus, Limits, MessageCounters, ModeReason,
    RejectReason, SensorSample, SlipEstimate, StreamGuard, TorqueCommand, ValidationError,
    WheelSpeedCommand, Window,
};

use crate::cadence::Cadence;
use crate::config::ServiceConfig;
use crate::log_budget::LogBudget;
use crate::reference::ReferenceTrack;
use crate::sample_age::{Age, SampleAge};
use crate::wire;

mod outputs;
mod references;
mod watchdog;

/// A restarted base's references on its old clock are dropped beyond this lead [ns] (the
/// track holds at most 4096 references: 4 s at 1 kHz).
const REFERENCE_MAX_LEAD_NS: u64 = 4_000_000_000;

/// Sensor samples move forward by at most this many sequence numbers and this much plant
/// time; beyond, they are a new stream (after silence or a coherent run) or forged
/// (`stream_guard.rs`). A real gap longer than either trips the watchdog first.
const SENSOR_WINDOW: Window = Window {
    max_seq_step: 1000,
    max_t_step_ns: 1_000_000_000,
    t_unordered: false,
};

/// References: a planner publishes one per period and a horizon at once, each later than the
/// last (a re-sent window comes with earlier times and is refused here rather than by the
/// track); their times are also checked against the robot's clock.
const REFERENCE_WINDOW: Window = Window {
    max_seq_step: 1 << 16,
    max_t_step_ns: 60_000_000_000,
    t_unordered: false,
};

/// One log line per this on each path a peer can trigger.
const LOG_EVERY: Duration = Duration::from_secs(1);

/// A command to the base: wheel torques, or in output mode `velocity` wheel speeds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// Output mode `torque`.
    Torque(TorqueCommand),
    /// Output mode `velocity`.
    WheelSpeed(WheelSpeedCommand),
}

impl Command {
    /// What kind of command (an answer or a stop).
    pub fn kind(&self) -> CommandKind {
        match self {
            Command::Torque(c) => c.kind,
            Command::WheelSpeed(c) => c.kind,
        }
    }
}

/// The messages one event produced, to publish in order (command first: it is what the base
/// waits for). Each kind of base encodes them into its own messages.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Outgoing {
    /// The command.
    pub command: Option<Command>,
    /// Slip estimate.
    pub slip: Option<SlipEstimate>,
    /// Controller status.
    pub status: Option<ControllerStatus>,
    /// The sample the command answers (what a base's odometry output integrates).
    pub stepped: Option<SensorSample>,
}

/// The input a message came from (for counters and logs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputKind {
    /// Sensor samples.
    Sensors = 0,
    /// References.
    Reference = 1,
}

/// State of the control loop of one robot.
pub struct RobotLoop {
    robot: String,
    controller: Controller,
    limits: Limits,
    watchdog: Duration,
    /// A plant-clock gap longer than this resets the controller [ns]: max(watchdog,
    /// `controller.dt_max`).
    jump_plant_ns: u64,
    status_every: u32,
    sensor_seq: StreamGuard,
    reference_seq: StreamGuard,
    sample_age: SampleAge,
    /// A sample was dropped as a backlog and not yet counted: counted when the next sample is
    /// another one, forgotten when it is the same one sent again (a base that waits).
    stale_pending: bool,
    reference_max_lead_ns: u64,
    /// Times the watchdog thread found the process frozen or starved.
    stalls: u64,
    logs: Logs,
    reference: ReferenceTrack,
    mode: ControllerMode,
    reason: ModeReason,
    counters: MessageCounters,
    /// Rejections per [`InputKind`], for rate-limited logging.
    rejected_by_stream: [u64; 2],
    watchdog_trips: u64,
    /// The sensor watchdog fired since the last accepted sensor sample / reference: a
    /// sequence number below the last one is then a restarted peer, not a stale message.
    sensor_restart_allowed: bool,
    reference_restart_allowed: bool,
    /// Shut down: no sample is stepped any more.
    stopped: bool,
    last_sample: Option<SensorSample>,
    last_sample_at: Option<Instant>,
    /// The sensor stream's cadence against `service.control_period_s`.
    cadence: Cadence,
    last_output: ControlOutput,
    compute_ns: u64,
    since_status: u32,
    /// The `Answer` to the last accepted sample (sent again, the same, for a repeat).
    last_answer: Option<Command>,
    /// Output mode `velocity`: commands are `WheelSpeedCommand`s (stops at zero speed).
    velocity: bool,
}

/// Log budgets of the lines a peer can trigger.
#[derive(Debug)]
struct Logs {
    clock_jump: LogBudget,
    mode: LogBudget,
    fault: LogBudget,
    stream: LogBudget,
    stale: LogBudget,
    stall: LogBudget,
}

impl Logs {
    fn new() -> Self {
        Logs {
            clock_jump: LogBudget::new(LOG_EVERY),
            // Mode changes matter: up to ten lines a second.
            mode: LogBudget::new(LOG_EVERY / 10),
            fault: LogBudget::new(LOG_EVERY),
            stream: LogBudget::new(LOG_EVERY),
            stale: LogBudget::new(LOG_EVERY),
            stall: LogBudget::new(LOG_EVERY),
        }
    }
}

impl RobotLoop {
    /// A loop for `robot` with the service configuration; the controller starts cold.
    pub fn new(robot: &str, config: &ServiceConfig) -> Result<Self, wmr_control::ConfigError> {
        let s = &config.service;
        let watchdog_s = config.watchdog_s();
        Ok(RobotLoop {
            robot: robot.to_string(),
            controller: Controller::new(&config.controller)?,
            limits: config.limits,
            watchdog: Duration::from_secs_f64(watchdog_s),
            jump_plant_ns: (watchdog_s.max(config.controller.dt_max) * 1e9) as u64,
            status_every: s.status_every,
            sensor_seq: StreamGuard::new(SENSOR_WINDOW),
            reference_seq: StreamGuard::new(REFERENCE_WINDOW),
            sample_age: SampleAge::new(s.max_sample_age_s),
            stale_pending: false,
            reference_max_lead_ns: (s.reference_max_lead_s * 1e9) as u64,
            stalls: 0,
            logs: Logs::new(),
            reference: ReferenceTrack::new(s.reference_stale_s, s.reference_ramp_s),
            mode: ControllerMode::Waiting,
            reason: ModeReason::NoSensorData,
            counters: MessageCounters::default(),
            rejected_by_stream: [0; 2],
            watchdog_trips: 0,
            sensor_restart_allowed: false,
            reference_restart_allowed: false,
            stopped: false,
            last_sample: None,
            last_sample_at: None,
            cadence: Cadence::new(config.service.control_period_s),
            last_output: ControlOutput::default(),
            compute_ns: 0,
            since_status: 0,
            last_answer: None,
            velocity: config.controller.mode == wmr_control::OutputMode::Velocity,
        })
    }

    /// True in output mode `velocity`: commands are [`Command::WheelSpeed`], published on
    /// `wmr/<robot>/wheel_speed`.
    pub fn velocity_output(&self) -> bool {
        self.velocity
    }

    /// Robot id.
    pub fn robot(&self) -> &str {
        &self.robot
    }

    /// The controller (for checkpoints).
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// The controller, mutable (for restoring a checkpoint before the first sample).
    pub fn controller_mut(&mut self) -> &mut Controller {
        &mut self.controller
    }

    /// Message counters.
    pub fn counters(&self) -> &MessageCounters {
        &self.counters
    }

    /// Current mode and its reason.
    pub fn mode(&self) -> (ControllerMode, ModeReason) {
        (self.mode, self.reason)
    }

    /// Whether any reference is held.
    pub fn has_reference(&self) -> bool {
        self.reference.has_reference()
    }

    /// Stopped for good ([`RobotLoop::on_shutdown`]): no sample is stepped, or counted.
    pub fn is_stopped(&self) -> bool {
        self.stopped
    }

    /// Watchdog trips since start.
    pub fn watchdog_trips(&self) -> u64 {
        self.watchdog_trips
    }

    /// Counts a message refused before it reached the loop (it did not decode, or a kind of
    /// base could not make a sample of it), and logs it rate-limited.
    pub fn reject(
        &mut self,
        stream: InputKind,
        reason: RejectReason,
        detail: &dyn std::fmt::Display,
    ) {
        self.counters.reject(reason);
        let n = &mut self.rejected_by_stream[stream as usize];
        *n += 1;
        // Log the first rejections of each stream and then every 1000th, so a storm of
        // garbage is visible in the log without flooding it (and one stream's storm does not
        // hide the other's); every one is counted in the status.
        if *n <= 10 || *n % 1000 == 0 {
            tracing::warn!(
                robot = %self.robot,
                ?stream,
                reason = reason.name(),
                rejected_on_stream = *n,
                "rejected message: {detail}"
            );
        }
    }

    fn reject_invalid(&mut self, stream: InputKind, e: &ValidationError) {
        self.reject(stream, RejectReason::from(e), e);
    }

    /// Counts a payload that arrived on a key other than the input's own (a put on a
    /// wildcard such as `wmr/*/reference`, which Zenoh delivers to every matching
    /// subscriber): rejected as `wrong_kind`, never decoded.
    pub fn on_misrouted(&mut self, stream: InputKind, key: &str) {
        let detail = format!("put on {key:?}, not on this robot's own key");
        self.reject(stream, RejectReason::WrongKind, &detail);
    }

    /// Takes a sensor sample received at wall time `now`: one control step. Returns the
    /// messages to publish: the `Answer` (and slip estimate, and status when due) of an
    /// accepted sample, the same `Answer` again for a repeat of the last sample, a `Refused`
    /// command for a sample that was refused, nothing for a backlog sample or after shutdown.
    pub fn on_sensor(&mut self, sample: &SensorSample, now: Instant) -> Outgoing {
        if self.stopped {
            return Outgoing::default();
        }
        let sample = *sample;
        if let Some(instead) = self.not_stepped(&sample, now) {
            return instead;
        }
        self.follow_clock(&sample, now);
        self.last_sample = Some(sample);
        self.last_sample_at = Some(now);
        self.reference.advance(sample.t_ns);
        let (mode, reason, out) = self.step(&sample, now);
        let mode_changed = mode != self.mode || reason != self.reason;
        if mode_changed {
            if let Some(suppressed) = self.logs.mode.allow(now) {
                tracing::info!(robot = %self.robot, ?mode, ?reason, seq = sample.seq, suppressed, "mode change");
            }
        }
        self.mode = mode;
        self.reason = reason;
        self.last_output = out;
        let command = self.answer(&sample, &out);
        self.last_answer = Some(command);
        self.since_status += 1;
        let status_due = mode_changed || self.since_status >= self.status_every;
        self.compute_ns = now.elapsed().as_nanos() as u64;
        Outgoing {
            command: Some(command),
            slip: Some(self.slip_estimate(&sample, &out)),
            status: status_due.then(|| self.take_status()),
            stepped: Some(sample),
        }
    }

    /// Whether `sample` is stepped: `None` if it is (and it is counted accepted), else what to
    /// answer instead (a refusal, the answer again for a repeat, nothing for a backlog sample).
    fn not_stepped(&mut self, sample: &SensorSample, now: Instant) -> Option<Outgoing> {
        if let Err(e) = self.limits.check_sensor(sample) {
            self.reject_invalid(InputKind::Sensors, &e);
            return Some(self.refused(sample));
        }
        // A repeat of the last sample is a base that did not get its answer (a lost
        // command, or a lockstep retransmission): answer again, idempotently.
        let repeat = self
            .last_sample
            .is_some_and(|l| l.seq == sample.seq && l.t_ns == sample.t_ns);
        if let (true, Some(answer)) = (repeat, self.last_answer) {
            self.counters.sensor_duplicate += 1;
            self.last_sample_at = Some(now);
            return Some(Outgoing {
                command: Some(answer),
                ..Outgoing::default()
            });
        }
        // A sample that waited in a queue (a backlog after this process was frozen) is
        // dropped unanswered: the base has moved on, and stepping a second of old samples
        // would send it a burst of stale commands.
        let age = self.sample_age.judge(sample.t_ns, now);
        let stale_before = std::mem::take(&mut self.stale_pending);
        if stale_before && age != Age::Retransmitted {
            self.counters.reject(RejectReason::StaleSequence);
        }
        if let Age::Stale(age_s) = age {
            self.stale_pending = true;
            if let Some(suppressed) = self.logs.stale.allow(now) {
                tracing::warn!(robot = %self.robot, seq = sample.seq, age_ms = age_s * 1e3, suppressed, "stale sensor sample dropped (queued while the controller was not running)");
            }
            return Some(Outgoing::default());
        }
        let accepted =
            match self
                .sensor_seq
                .check(sample.seq, sample.t_ns, self.sensor_restart_allowed)
            {
                Ok(a) => a,
                Err(e) => {
                    self.reject_invalid(InputKind::Sensors, &e);
                    return Some(self.refused(sample));
                }
            };
        if accepted == Accepted::Resync {
            if let Some(suppressed) = self.logs.stream.allow(now) {
                tracing::warn!(robot = %self.robot, seq = sample.seq, suppressed, "sensor stream resynchronised on a new coherent stream");
            }
        }
        self.sensor_restart_allowed = false;
        self.counters.sensor_accepted += 1;
        self.sample_age.accepted(sample.t_ns, now);
        None
    }

    /// Follows the robot's clock from one accepted sample to the next.
    fn follow_clock(&mut self, sample: &SensorSample, now: Instant) {
        // A gap on the plant clock longer than the watchdog and than the longest interval the
        // controller integrates over (`controller.dt_max`), or time running backwards, means
        // the base restarted or stalled: start the dynamic state afresh (learned weights stay).
        // Shorter gaps are lost samples, which the controller bridges (a burst of 4 plus stamp
        // jitter is more than the 5-period watchdog: resetting there cost 1–2 mm on MuJoCo).
        let Some(last) = self.last_sample else {
            // The robot's clock is known from now on: references beyond the lead are forged
            // or on another clock.
            self.reference
                .drop_after(sample.t_ns.saturating_add(self.reference_max_lead_ns));
            return;
        };
        let jumped =
            sample.t_ns <= last.t_ns || sample.t_ns - last.t_ns > self.jump_plant_ns.max(1);
        if jumped {
            if let Some(suppressed) = self.logs.clock_jump.allow(now) {
                tracing::info!(robot = %self.robot, suppressed, "sensor clock jumped; controller state reset");
            }
            self.controller.reset();
        } else {
            self.cadence.gap(&self.robot, sample.t_ns - last.t_ns, now);
        }
        if sample.t_ns <= last.t_ns {
            // A restarted base: references far ahead of its new clock are on the old one
            // and mean nothing now (those of a planner that restarted first are kept), and
            // the planner, which follows this clock, restarts its sequence.
            self.reference
                .drop_after(sample.t_ns.saturating_add(REFERENCE_MAX_LEAD_NS));
            self.reference_restart_allowed = true;
        }
    }

    /// The control step on the reference held at the sample's time, and the mode it leaves.
    fn step(
        &mut self,
        sample: &SensorSample,
        now: Instant,
    ) -> (ControllerMode, ModeReason, ControlOutput) {
        // Reported as TractionLimited once the reference lags its path by more than this [s].
        const TRACTION_LIMITED_DELAY_S: f64 = 1e-3;
        let Some(held) = self.reference.at(sample.t_ns) else {
            return (
                ControllerMode::Waiting,
                ModeReason::NoReference,
                ControlOutput::default(),
            );
        };
        let out = self
            .controller
            .step(&wire::measurement(sample), &held.reference);
        if out.numerical_fault {
            if let Some(suppressed) = self.logs.fault.allow(now) {
                tracing::error!(robot = %self.robot, seq = sample.seq, suppressed, "numerical fault: controller reset, zero torque");
            }
            (ControllerMode::SafeStop, ModeReason::NumericalFault, out)
        } else if held.stale {
            (ControllerMode::Tracking, ModeReason::ReferenceStale, out)
        } else if out.ref_delay_s > TRACTION_LIMITED_DELAY_S {
            (ControllerMode::Tracking, ModeReason::TractionLimited, out)
        } else {
            (ControllerMode::Tracking, ModeReason::None, out)
        }
    }
}

#[cfg(test)]
#[path = "robot_tests.rs"]
mod tests;
