//! The control loop of one robot, without any network: bytes in, bytes out.
//!
//! [`RobotLoop`] owns everything one robot needs (controller, sequence guards, reference
//! track, mode, counters, output buffers). The Zenoh layer (`server.rs`) feeds it payloads and
//! publishes what it returns. Keeping this free of I/O makes every safety rule (reject and
//! count bad input, watchdog, stale reference, numerical faults) testable without a network,
//! and keeps the hot path to decode → validate → step → encode with no allocation after the
//! first sample (the output buffers are reused).
//!
//! One file (~450 lines) on purpose: the handlers share one state machine (mode, sequence
//! guards, buffers) whose rules read best side by side; its tests are in `robot_tests.rs`.

use std::time::{Duration, Instant};

use wmr_control::{ControlOutput, Controller};
use wmr_protocol::{
    decode, encode_into, slip_flags, Accepted, CommandKind, ControllerMode, ControllerStatus,
    DecodeError, Limits, MessageCounters, ModeReason, ReferenceSample, RejectReason, SensorSample,
    SlipEstimate, StreamGuard, TorqueCommand, ValidationError, WheelSpeedCommand, Window,
};

use crate::cadence::Cadence;
use crate::config::ServiceConfig;
use crate::log_budget::LogBudget;
use crate::reference::{Behind, ReferenceTrack, TrackRefusal};
use crate::sample_age::{Age, SampleAge};
use crate::wire;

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

/// Encoded messages to publish after one event; slices borrow the loop's buffers.
#[derive(Debug, Default)]
pub struct Outgoing<'a> {
    /// The command: a `TorqueCommand` (for the `torque` key), or in output mode `velocity` a
    /// `WheelSpeedCommand` (for the `wheel_speed` key; [`RobotLoop::velocity_output`]).
    pub torque: Option<&'a [u8]>,
    /// Slip estimate.
    pub slip: Option<&'a [u8]>,
    /// Controller status.
    pub status: Option<&'a [u8]>,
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
    /// Rejections per [`Stream`], for rate-limited logging.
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
    torque_buf: Vec<u8>,
    /// The `Answer` to the last accepted sample (sent again, byte for byte, for a repeat).
    answer_buf: Vec<u8>,
    slip_buf: Vec<u8>,
    status_buf: Vec<u8>,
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

/// The input a rejection came from, for logs.
#[derive(Debug, Clone, Copy)]
enum Stream {
    Sensors = 0,
    Reference = 1,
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
            torque_buf: Vec::with_capacity(64),
            answer_buf: Vec::with_capacity(64),
            slip_buf: Vec::with_capacity(64),
            status_buf: Vec::with_capacity(256),
            velocity: config.controller.mode == wmr_control::OutputMode::Velocity,
        })
    }

    /// True in output mode `velocity`: [`Outgoing::torque`] holds `WheelSpeedCommand`s, to be
    /// published on `wmr/<robot>/wheel_speed`.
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

    /// Watchdog trips since start.
    pub fn watchdog_trips(&self) -> u64 {
        self.watchdog_trips
    }

    fn reject(&mut self, stream: Stream, reason: RejectReason, detail: &dyn std::fmt::Display) {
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

    fn reject_decode(&mut self, stream: Stream, e: &DecodeError) {
        self.reject(stream, RejectReason::from(e), e);
    }

    fn reject_invalid(&mut self, stream: Stream, e: &ValidationError) {
        self.reject(stream, RejectReason::from(e), e);
    }

    /// Counts a payload that arrived on a key other than the robot's own (a put on a
    /// wildcard such as `wmr/*/reference`, which Zenoh delivers to every matching
    /// subscriber): rejected as `wrong_kind`, never decoded.
    pub fn on_misrouted(&mut self, stream_is_sensors: bool, key: &str) {
        let stream = if stream_is_sensors {
            Stream::Sensors
        } else {
            Stream::Reference
        };
        let detail = format!("put on {key:?}, not on this robot's own key");
        self.reject(stream, RejectReason::WrongKind, &detail);
    }

    /// Handles a reference payload: decode, validate (fields, time against the robot's
    /// clock, sequence window), store in time order.
    pub fn on_reference(&mut self, payload: &[u8]) {
        let r: ReferenceSample = match decode(payload) {
            Ok(r) => r,
            Err(e) => return self.reject_decode(Stream::Reference, &e),
        };
        if let Err(e) = self.limits.check_reference(&r) {
            return self.reject_invalid(Stream::Reference, &e);
        }
        // Plausible against the robot's clock: further ahead than the lead is refused as from
        // the future, further behind than the same bound as stale (a planner that lags by
        // less, e.g. behind a lockstep simulator faster than real time, is still taken: the
        // track uses the newest reference at or before the robot's time). Before the first
        // sample the clock is unknown: what is then held beyond the lead of the first
        // sample's time is dropped with it.
        let robot_t = self.last_sample.map_or(0, |s| s.t_ns);
        let ahead = r.t_ns.saturating_sub(robot_t);
        if self.last_sample.is_some() && ahead > self.reference_max_lead_ns {
            let e = ValidationError::FromTheFuture {
                field: "t_ns",
                t_ns: r.t_ns,
                ahead_ns: ahead,
                max_ns: self.reference_max_lead_ns,
            };
            return self.reject_invalid(Stream::Reference, &e);
        }
        let behind = robot_t.saturating_sub(r.t_ns);
        if behind > self.reference_max_lead_ns {
            let e = ValidationError::Stale {
                what: "reference",
                age_ns: behind,
                max_ns: self.reference_max_lead_ns,
            };
            return self.reject_invalid(Stream::Reference, &e);
        }
        // A planner restarted while the base kept running shows up as a stale reference.
        let stale = self
            .last_sample
            .and_then(|s| self.reference.at(s.t_ns))
            .is_some_and(|h| h.stale);
        // A reference from behind the stream that the track holds bit-identically, or has
        // already passed, is a repeat (a planner re-sending its window after its link to the
        // controller flapped): taken again without change, like a repeated sensor sample, and
        // kept out of the guard's resynchronisation run so a repeat cannot restart the stream.
        // Not when a restart is expected: then a planner starting again is what comes.
        let restart = self.reference_restart_allowed || stale;
        let behind = self
            .reference_seq
            .last()
            .is_some_and(|(last_seq, _)| r.seq <= last_seq);
        if behind && !restart && self.reference.behind(r.seq, &wire::reference(&r)) != Behind::Other
        {
            self.counters.reference_accepted += 1;
            return;
        }
        let accepted = match self.reference_seq.check(r.seq, r.t_ns, restart) {
            Ok(a) => a,
            Err(e) => return self.reject_invalid(Stream::Reference, &e),
        };
        if accepted != Accepted::Forward {
            // A new reference stream (a restarted planner, or the genuine one after a forged
            // reference): what the old stream held after this reference's time goes.
            self.reference.drop_after(r.t_ns.saturating_sub(1));
            if self.logs.stream.allow(Instant::now()).is_some() {
                tracing::info!(robot = %self.robot, ?accepted, seq = r.seq, "reference stream restarted");
            }
        }
        if let Err(refusal) = self.reference.push(r.seq, wire::reference(&r)) {
            let detail = match refusal {
                TrackRefusal::NotAfterNewest => "not after the newest reference held",
                TrackRefusal::Full => {
                    "more references ahead of the robot's clock than the track holds"
                }
            };
            let e = ValidationError::Inconsistent {
                field: "t_ns",
                detail,
            };
            return self.reject_invalid(Stream::Reference, &e);
        }
        self.reference_restart_allowed = false;
        self.counters.reference_accepted += 1;
    }

    /// Handles a sensor payload received at wall time `now`: one control step. Returns the
    /// messages to publish: the `Answer` (and slip estimate, and status when due) of an
    /// accepted sample, the same `Answer` again for a repeat of the last sample, a `Refused`
    /// command for a sample that decoded but was refused, nothing for an undecodable payload
    /// or after shutdown.
    pub fn on_sensor(&mut self, payload: &[u8], now: Instant) -> Outgoing<'_> {
        if self.stopped {
            return Outgoing::default();
        }
        let sample: SensorSample = match decode(payload) {
            Ok(s) => s,
            Err(e) => {
                self.reject_decode(Stream::Sensors, &e);
                return Outgoing::default();
            }
        };
        if let Err(e) = self.limits.check_sensor(&sample) {
            self.reject_invalid(Stream::Sensors, &e);
            return self.refused(&sample);
        }
        // A repeat of the last sample is a base that did not get its answer (a lost
        // command, or a lockstep retransmission): answer again, idempotently.
        let repeat = self
            .last_sample
            .is_some_and(|l| l.seq == sample.seq && l.t_ns == sample.t_ns);
        if repeat && !self.answer_buf.is_empty() {
            self.counters.sensor_duplicate += 1;
            self.last_sample_at = Some(now);
            return Outgoing {
                torque: Some(&self.answer_buf),
                slip: None,
                status: None,
            };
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
            return Outgoing::default();
        }
        let accepted =
            match self
                .sensor_seq
                .check(sample.seq, sample.t_ns, self.sensor_restart_allowed)
            {
                Ok(a) => a,
                Err(e) => {
                    self.reject_invalid(Stream::Sensors, &e);
                    return self.refused(&sample);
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

        // A gap on the plant clock longer than the watchdog and than the longest interval the
        // controller integrates over (`controller.dt_max`), or time running backwards, means
        // the base restarted or stalled: start the dynamic state afresh (learned weights stay).
        // Shorter gaps are lost samples, which the controller bridges (a burst of 4 plus stamp
        // jitter is more than the 5-period watchdog: resetting there cost 1–2 mm on MuJoCo).
        if let Some(last) = self.last_sample {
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
        if self.last_sample.is_none() {
            // The robot's clock is known from now on: references beyond the lead are forged
            // or on another clock.
            self.reference
                .drop_after(sample.t_ns.saturating_add(self.reference_max_lead_ns));
        }
        self.last_sample = Some(sample);
        self.last_sample_at = Some(now);

        self.reference.advance(sample.t_ns);
        // Reported as TractionLimited once the reference lags its path by more than this [s].
        const TRACTION_LIMITED_DELAY_S: f64 = 1e-3;
        let (mode, reason, out) = match self.reference.at(sample.t_ns) {
            None => (
                ControllerMode::Waiting,
                ModeReason::NoReference,
                ControlOutput::default(),
            ),
            Some(held) => {
                let out = self
                    .controller
                    .step(&wire::measurement(&sample), &held.reference);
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
        };
        let mode_changed = mode != self.mode || reason != self.reason;
        if mode_changed {
            if let Some(suppressed) = self.logs.mode.allow(now) {
                tracing::info!(robot = %self.robot, ?mode, ?reason, seq = sample.seq, suppressed, "mode change");
            }
        }
        self.mode = mode;
        self.reason = reason;
        self.last_output = out;

        let tracking = mode == ControllerMode::Tracking;
        if self.velocity {
            // Stops and every mode but Tracking: zero wheel speed.
            let w = if tracking { out.omega_d } else { [0.0, 0.0] };
            encode_into(
                &WheelSpeedCommand {
                    seq: sample.seq,
                    t_ns: sample.t_ns,
                    omega_d_l: w[0],
                    omega_d_r: w[1],
                    limited: if tracking { out.wheel_limited } else { 0 },
                    mode,
                    kind: CommandKind::Answer,
                },
                &mut self.answer_buf,
            );
        } else {
            let tau = if tracking { out.tau } else { [0.0, 0.0] };
            encode_into(
                &TorqueCommand {
                    seq: sample.seq,
                    t_ns: sample.t_ns,
                    tau_l: tau[0],
                    tau_r: tau[1],
                    saturated: if tracking { out.saturated } else { 0 },
                    mode,
                    kind: CommandKind::Answer,
                },
                &mut self.answer_buf,
            );
        }
        encode_into(
            &SlipEstimate {
                seq: sample.seq,
                t_ns: sample.t_ns,
                i_hat_l: out.i_hat[0],
                i_hat_r: out.i_hat[1],
                s1: out.s_obs[0],
                s2: out.s_obs[1],
                v_lat_hat: out.v_lat_hat,
                flags: if mode == ControllerMode::Waiting {
                    out.slip_flags | slip_flags::HELD_LEFT | slip_flags::HELD_RIGHT
                } else {
                    out.slip_flags
                },
            },
            &mut self.slip_buf,
        );
        self.since_status += 1;
        let status_due = mode_changed || self.since_status >= self.status_every;
        self.compute_ns = now.elapsed().as_nanos() as u64;
        if status_due {
            self.encode_status();
        }
        Outgoing {
            torque: Some(&self.answer_buf),
            slip: Some(&self.slip_buf),
            status: status_due.then_some(&self.status_buf[..]),
        }
    }

    /// The `Refused` command for a sample that decoded but was not stepped.
    fn refused(&mut self, sample: &SensorSample) -> Outgoing<'_> {
        self.encode_stop(CommandKind::Refused, sample.seq, sample.t_ns);
        Outgoing {
            torque: Some(&self.torque_buf),
            slip: None,
            status: None,
        }
    }

    /// Watchdog check at wall time `now`. Enters safe-stop (and returns a `WatchdogStop` zero
    /// torque and a status to publish) when sensor samples have stopped for longer than the
    /// watchdog time. While in safe-stop, returns a status every `status_every` control
    /// periods' worth of calls so observers keep seeing why.
    pub fn on_tick(&mut self, now: Instant) -> Outgoing<'_> {
        if self.stopped {
            return Outgoing::default();
        }
        let Some(last_at) = self.last_sample_at else {
            return Outgoing::default();
        };
        let silent = now.saturating_duration_since(last_at) > self.watchdog;
        if silent && self.mode != ControllerMode::SafeStop {
            self.mode = ControllerMode::SafeStop;
            self.reason = ModeReason::SensorTimeout;
            self.watchdog_trips += 1;
            // A restarted base or planner may begin again from sequence 0 (but a
            // retransmission of the last sample is still a duplicate).
            self.sensor_restart_allowed = true;
            self.reference_restart_allowed = true;
            let last = self.last_sample.unwrap_or_default();
            tracing::warn!(robot = %self.robot, last_seq = last.seq, "sensor watchdog: safe-stop, zero torque");
            self.encode_stop(CommandKind::WatchdogStop, last.seq, last.t_ns);
            self.since_status = 0;
            self.encode_status();
            return Outgoing {
                torque: Some(&self.torque_buf),
                slip: None,
                status: Some(&self.status_buf),
            };
        }
        if self.mode == ControllerMode::SafeStop {
            self.since_status += 1;
            if self.since_status >= self.status_every {
                self.encode_status();
                return Outgoing {
                    torque: None,
                    slip: None,
                    status: Some(&self.status_buf),
                };
            }
        }
        Outgoing::default()
    }

    /// When [`RobotLoop::on_tick`] must next run for the watchdog to trip on time: the last
    /// sample's arrival plus the watchdog time, while not already in safe-stop.
    pub fn watchdog_deadline(&self) -> Option<Instant> {
        if self.stopped || self.mode == ControllerMode::SafeStop {
            return None;
        }
        self.last_sample_at.map(|t| t + self.watchdog)
    }

    /// The watchdog thread woke `late` after it was due: this process was frozen or starved.
    /// Counted and logged. What the stall means for the control state is the plant clock's
    /// to say: the samples queued meanwhile are dropped as a backlog, and the next accepted
    /// one shows a gap on the plant clock, which resets the dynamic state (soft start from
    /// zero torque) if it is longer than max(watchdog, `controller.dt_max`). A starved
    /// controller under a lockstep simulator, whose clock waited for it, resets nothing.
    pub fn on_stall(&mut self, late: Duration) {
        self.stalls += 1;
        self.sample_age.on_stall();
        if let Some(suppressed) = self.logs.stall.allow(Instant::now()) {
            tracing::warn!(robot = %self.robot, late_ms = late.as_secs_f64() * 1e3, stalls = self.stalls, suppressed, "controller stalled (frozen or starved)");
        }
    }

    /// Stalls noticed since start.
    pub fn stalls(&self) -> u64 {
        self.stalls
    }

    /// Stops the loop for good: the final `ShutdownStop` zero torque and status. No sample is
    /// stepped after it.
    pub fn on_shutdown(&mut self) -> Outgoing<'_> {
        self.stopped = true;
        self.mode = ControllerMode::SafeStop;
        self.reason = ModeReason::Shutdown;
        let last = self.last_sample.unwrap_or_default();
        self.encode_stop(CommandKind::ShutdownStop, last.seq, last.t_ns);
        self.encode_status();
        Outgoing {
            torque: Some(&self.torque_buf),
            slip: None,
            status: Some(&self.status_buf),
        }
    }

    /// The status message as a value.
    pub fn status(&self) -> ControllerStatus {
        let last = self.last_sample.unwrap_or_default();
        let o = &self.last_output;
        ControllerStatus {
            seq: last.seq,
            t_ns: last.t_ns,
            mode: self.mode,
            reason: self.reason,
            x_e: o.x_e,
            y_e: o.y_e,
            theta_e: o.theta_e,
            s_l: o.s[0],
            s_r: o.s[1],
            u_hat_l: o.u_hat[0],
            u_hat_r: o.u_hat[1],
            ref_delay_s: o.ref_delay_s,
            compute_ns: self.compute_ns,
            watchdog_trips: self.watchdog_trips,
            counters: self.counters,
        }
    }

    /// A zero-torque (zero wheel speed, output mode `velocity`) command of a non-answer
    /// `kind` for sample (`seq`, `t_ns`).
    fn encode_stop(&mut self, kind: CommandKind, seq: u64, t_ns: u64) {
        if self.velocity {
            encode_into(
                &WheelSpeedCommand {
                    seq,
                    t_ns,
                    omega_d_l: 0.0,
                    omega_d_r: 0.0,
                    limited: 0,
                    mode: self.mode,
                    kind,
                },
                &mut self.torque_buf,
            );
            return;
        }
        encode_into(
            &TorqueCommand {
                seq,
                t_ns,
                tau_l: 0.0,
                tau_r: 0.0,
                saturated: 0,
                mode: self.mode,
                kind,
            },
            &mut self.torque_buf,
        );
    }

    fn encode_status(&mut self) {
        self.since_status = 0;
        let status = self.status();
        encode_into(&status, &mut self.status_buf);
    }
}

#[cfg(test)]
#[path = "robot_tests.rs"]
mod tests;
