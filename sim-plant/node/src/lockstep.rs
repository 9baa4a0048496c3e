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

use std::sync::mpsc::RecvTimeoutError;
use std::time::{Duration, Instant};

use wmr_protocol::{CommandKind, TorqueCommand};
use wmr_sim::Simulation;

use crate::link::PlantLink;
use crate::stats::{Latency, LoopStats};
use crate::wire;

/// Why a lockstep run stopped early.
#[derive(Debug, thiserror::Error)]
pub enum LockstepError {
    /// No answer to a sample in time.
    #[error("no answer to sample {seq} (t = {t_s:.3} s) within {timeout_s} s: is wmr-controller running for this robot?")]
    ControllerSilent {
        /// Sample waiting for an answer.
        seq: u64,
        /// Its simulation time [s].
        t_s: f64,
        /// The timeout [s].
        timeout_s: f64,
    },
    /// The controller refused a sample this plant produced.
    #[error(
        "the controller refused sample {seq} (t = {t_s:.3} s): see its log and status counters"
    )]
    Refused {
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

/// Runs `sim` to its end in lockstep. `progress` is called after every step.
pub fn run(
    sim: &mut Simulation,
    link: &mut PlantLink,
    opts: LockstepOptions,
    mut progress: impl FnMut(&Simulation),
) -> Result<LoopStats, LockstepError> {
    let mut rtt = Latency::default();
    let mut stats = LoopStats {
        clock: "lockstep".into(),
        ..Default::default()
    };
    let mut to_drop = opts.drop_answer_to;
    let mut last_tau = [0.0; 2];
    let start = Instant::now();
    while !sim.is_done() {
        let step = sim.sample();
        let Some(m) = step.sent else {
            sim.apply(last_tau);
            progress(sim);
            continue;
        };
        let s = wire::sensor_sample(step.sent_k, &m);
        let sent = link.publish_step(&s, &wire::plant_truth(step.k, &step.truth));
        let mut last_send = sent;
        let tau = loop {
            match link.torques.recv_timeout(opts.retry) {
                Ok(a) => match judge(&a.cmd, s.seq, s.t_ns) {
                    Verdict::Apply(_) if to_drop == Some(s.seq) => {
                        to_drop = None;
                        stats.dropped_on_purpose += 1;
                    }
                    Verdict::Apply(tau) => {
                        rtt.record_ns(a.at.saturating_duration_since(last_send).as_nanos() as u64);
                        break tau;
                    }
                    Verdict::Refused => {
                        return Err(LockstepError::Refused {
                            seq: s.seq,
                            t_s: s.t_ns as f64 * 1e-9,
                        })
                    }
                    Verdict::Ignore => stats.ignored += 1,
                },
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => unreachable!("the link owns the sender"),
            }
            if sent.elapsed() > opts.timeout {
                return Err(LockstepError::ControllerSilent {
                    seq: s.seq,
                    t_s: s.t_ns as f64 * 1e-9,
                    timeout_s: opts.timeout.as_secs_f64(),
                });
            }
            if last_send.elapsed() >= opts.retry {
                last_send = link.publish_sample(&s);
                stats.retransmits += 1;
            }
        };
        last_tau = tau;
        sim.apply(tau);
        progress(sim);
    }
    stats.steps = sim.step_index();
    stats.steps_per_s = stats.steps as f64 / start.elapsed().as_secs_f64();
    stats.rtt = rtt.percentiles();
    stats.rejected = link.rejected.load(std::sync::atomic::Ordering::Relaxed);
    stats.foreign = link.foreign.load(std::sync::atomic::Ordering::Relaxed);
    Ok(stats)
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
