//! Lockstep clock: period k+1 is integrated only after the `Answer` to sample k arrived.
//!
//! The run is deterministic (plant and controller see exactly the inputs of a one-process
//! `wmr-eval` run) and goes as fast as the loop allows. While waiting, the sample is sent
//! again every `retry`: the controller answers a repeat with the same `Answer` (counted as a
//! duplicate), so a lost command costs one retry and changes nothing, and a controller
//! restarted mid-run picks the run up. A protocol-v2 command says what it is, so there is no
//! guessing: only an `Answer` to the awaited sample is applied ([`judge`]).
//!
//! The sample published is what the plant's link delivers this period (`PlantStep::sent`,
//! `[plant.link]`), with the sequence number of the period it was measured in
//! (`PlantStep::sent_k`: k − latency_periods) and its own (possibly jittered) `t_ns`; the
//! awaited answer is the one to that (seq, t_ns). A period whose sample is lost (or not yet
//! due under latency) publishes nothing, waits for nothing and applies the last torque
//! answered, exactly as the one-process run (`wmr_loop::run`) holds it.
//!
//! Several robots in one process ([`run`] on a slice of [`Robot`]s, one session) step
//! concurrently: each waits only on its own answer, so N robots keep N round trips in flight
//! and a campaign's throughput is not one round trip per step. Each robot's run is the one it
//! would have alone: nothing of one robot's loop depends on another's.

use std::sync::atomic::Ordering;
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use wmr_protocol::{CommandKind, SensorSample, TorqueCommand};
use wmr_sim::Simulation;

use crate::link::{Arrival, PlantLink};
use crate::stats::{Latency, LoopStats};
use crate::wire;

/// Why a lockstep run stopped early.
#[derive(Debug, thiserror::Error)]
pub enum LockstepError {
    /// No answer to a sample in time.
    #[error("robot {robot}: no answer to sample {seq} (t = {t_s:.3} s) within {timeout_s} s: is wmr-controller running for this robot?")]
    ControllerSilent {
        /// The robot.
        robot: String,
        /// Sample waiting for an answer.
        seq: u64,
        /// Its simulation time [s].
        t_s: f64,
        /// The timeout [s].
        timeout_s: f64,
    },
    /// The controller refused a sample this plant produced.
    #[error(
        "robot {robot}: the controller refused sample {seq} (t = {t_s:.3} s): see its log and status counters"
    )]
    Refused {
        /// The robot.
        robot: String,
        /// The refused sample.
        seq: u64,
        /// Its simulation time [s].
        t_s: f64,
    },
}

/// Options of a lockstep run.
#[derive(Debug, Clone, Copy)]
pub struct LockstepOptions {
    /// Give up after this long without an answer.
    pub timeout: Duration,
    /// Send the sample again after this long without an answer.
    pub retry: Duration,
    /// Fault injection: treat the first answer to this sample as lost (a test of the
    /// retransmission path).
    pub drop_answer_to: Option<u64>,
}

/// What a received command means to a plant waiting for the answer to sample `(seq, t_ns)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// The answer: apply this torque [N·m] and step.
    Apply([f64; 2]),
    /// The controller refused the awaited sample.
    Refused,
    /// Not for this sample (an answer to an older one, a stop, a refusal of another
    /// sample): keep waiting.
    Ignore,
}

/// Judges one command against the awaited sample.
pub fn judge(cmd: &TorqueCommand, seq: u64, t_ns: u64) -> Verdict {
    let ours = cmd.seq == seq && cmd.t_ns == t_ns;
    match cmd.kind {
        CommandKind::Answer if ours => Verdict::Apply([cmd.tau_l, cmd.tau_r]),
        CommandKind::Refused if ours => Verdict::Refused,
        _ => Verdict::Ignore,
    }
}

/// One robot of a lockstep run: its simulation and its link.
pub struct Robot {
    /// The robot's id (`wmr/<id>/…`).
    pub id: String,
    /// Its simulation.
    pub sim: Simulation,
    /// Its endpoints; its commands arrive tagged with this robot's index in the run.
    pub link: PlantLink,
}

/// The sample a robot waits on.
struct Pending {
    sample: SensorSample,
    /// When it was first sent (the silence timeout counts from here).
    sent: Instant,
    /// When it was last sent (the round trip and the retry count from here).
    last_send: Instant,
}

/// One robot's loop state between its steps.
struct Stepper {
    pending: Option<Pending>,
    last_tau: [f64; 2],
    to_drop: Option<u64>,
    rtt: Latency,
    stats: LoopStats,
    finished: Option<Instant>,
}

impl Stepper {
    /// Steps `robot` until it has a sample to wait on (periods whose sample is lost hold the
    /// last torque and wait for nothing), or to its end.
    fn advance(&mut self, robot: &mut Robot, progress: &mut impl FnMut(&Simulation)) {
        while !robot.sim.is_done() {
            let step = robot.sim.sample();
            let Some(m) = step.sent else {
                robot.sim.apply_command(self.last_tau);
                progress(&robot.sim);
                continue;
            };
            let sample = wire::sensor_sample(step.sent_k, &m);
            let sent = robot
                .link
                .publish_step(&sample, &wire::plant_truth(step.k, &step.truth));
            self.pending = Some(Pending {
                sample,
                sent,
                last_send: sent,
            });
            return;
        }
        self.finished = Some(Instant::now());
    }
}

/// Runs every robot's simulation to its end in lockstep, all at once: each robot steps as
/// soon as the answer to its own sample arrives (`commands`, the channel its link feeds),
/// so N robots keep N round trips in flight. Each robot's run is exactly what it would be
/// alone. `progress` is called after every step of any robot. The statistics are per robot,
/// in `robots`' order.
pub fn run(
    robots: &mut [Robot],
    commands: &Receiver<Arrival>,
    opts: LockstepOptions,
    mut progress: impl FnMut(&Simulation),
) -> Result<Vec<LoopStats>, LockstepError> {
    let start = Instant::now();
    let mut steppers: Vec<Stepper> = robots
        .iter()
        .map(|_| Stepper {
            pending: None,
            last_tau: [0.0; 2],
            to_drop: opts.drop_answer_to,
            rtt: Latency::default(),
            stats: LoopStats {
                clock: "lockstep".into(),
                ..Default::default()
            },
            finished: None,
        })
        .collect();
    for (st, robot) in steppers.iter_mut().zip(robots.iter_mut()) {
        st.advance(robot, &mut progress);
    }
    // Retries and the silence timeout are checked this often, whatever arrives.
    let check_every = (opts.retry / 2).max(Duration::from_micros(500));
    let mut next_check = Instant::now() + check_every;
    while steppers.iter().any(|s| s.pending.is_some()) {
        let wait = next_check.saturating_duration_since(Instant::now());
        match commands.recv_timeout(wait) {
            Ok(a) => {
                let (Some(st), Some(robot)) = (steppers.get_mut(a.robot), robots.get_mut(a.robot))
                else {
                    continue;
                };
                let Some(p) = &st.pending else {
                    st.stats.ignored += 1;
                    continue;
                };
                match judge(&a.cmd, p.sample.seq, p.sample.t_ns) {
                    Verdict::Apply(_) if st.to_drop == Some(p.sample.seq) => {
                        st.to_drop = None;
                        st.stats.dropped_on_purpose += 1;
                    }
                    Verdict::Apply(tau) => {
                        st.rtt.record_ns(
                            a.at.saturating_duration_since(p.last_send).as_nanos() as u64
                        );
                        st.pending = None;
                        st.last_tau = tau;
                        robot.sim.apply_command(tau);
                        progress(&robot.sim);
                        st.advance(robot, &mut progress);
                    }
                    Verdict::Refused => {
                        return Err(LockstepError::Refused {
                            robot: robot.id.clone(),
                            seq: p.sample.seq,
                            t_s: p.sample.t_ns as f64 * 1e-9,
                        })
                    }
                    Verdict::Ignore => st.stats.ignored += 1,
                }
            }
            Err(RecvTimeoutError::Timeout) => {}
            // Every link holds a sender for as long as it lives, and the robots own the links.
            Err(RecvTimeoutError::Disconnected) => unreachable!("the links own the senders"),
        }
        let now = Instant::now();
        if now < next_check {
            continue;
        }
        next_check = now + check_every;
        for (st, robot) in steppers.iter_mut().zip(robots.iter_mut()) {
            let Some(p) = &mut st.pending else { continue };
            if now.saturating_duration_since(p.sent) > opts.timeout {
                return Err(LockstepError::ControllerSilent {
                    robot: robot.id.clone(),
                    seq: p.sample.seq,
                    t_s: p.sample.t_ns as f64 * 1e-9,
                    timeout_s: opts.timeout.as_secs_f64(),
                });
            }
            if now.saturating_duration_since(p.last_send) >= opts.retry {
                p.last_send = robot.link.publish_sample(&p.sample);
                st.stats.retransmits += 1;
            }
        }
    }
    Ok(steppers
        .into_iter()
        .zip(robots.iter())
        .map(|(st, robot)| {
            let mut stats = st.stats;
            let wall = st.finished.unwrap_or_else(Instant::now) - start;
            stats.steps = robot.sim.step_index();
            stats.steps_per_s = stats.steps as f64 / wall.as_secs_f64();
            stats.rtt = st.rtt.percentiles();
            stats.rejected = robot.link.rejected.load(Ordering::Relaxed);
            stats.foreign = robot.link.foreign.load(Ordering::Relaxed);
            stats
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use wmr_protocol::ControllerMode;

    fn cmd(kind: CommandKind, seq: u64, t_ns: u64, tau: f64) -> TorqueCommand {
        TorqueCommand {
            seq,
            t_ns,
            tau_l: tau,
            tau_r: -tau,
            saturated: 0,
            mode: if kind == CommandKind::Answer {
                ControllerMode::Tracking
            } else {
                ControllerMode::SafeStop
            },
            kind,
        }
    }

    #[test]
    fn only_the_answer_to_the_awaited_sample_is_applied() {
        assert_eq!(
            judge(&cmd(CommandKind::Answer, 7, 7_000, 0.5), 7, 7_000),
            Verdict::Apply([0.5, -0.5])
        );
        // An answer to an older sample, or one with another time (a restarted base).
        assert_eq!(
            judge(&cmd(CommandKind::Answer, 6, 6_000, 0.5), 7, 7_000),
            Verdict::Ignore
        );
        assert_eq!(
            judge(&cmd(CommandKind::Answer, 7, 1, 0.5), 7, 7_000),
            Verdict::Ignore
        );
    }

    #[test]
    fn a_watchdog_or_shutdown_stop_stamped_with_the_sample_is_not_an_answer() {
        for kind in [CommandKind::WatchdogStop, CommandKind::ShutdownStop] {
            assert_eq!(judge(&cmd(kind, 7, 7_000, 0.0), 7, 7_000), Verdict::Ignore);
        }
    }

    #[test]
    fn a_refusal_of_the_awaited_sample_is_reported() {
        assert_eq!(
            judge(&cmd(CommandKind::Refused, 7, 7_000, 0.0), 7, 7_000),
            Verdict::Refused
        );
        assert_eq!(
            judge(&cmd(CommandKind::Refused, 8, 8_000, 0.0), 7, 7_000),
            Verdict::Ignore
        );
    }
}
