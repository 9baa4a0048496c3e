//! Real-time clock: the plant steps on the wall clock at its period, as a real base does,
//! and holds the newest valid answer (zero-order hold) — within limits a base must keep:
//!
//! - only an `Answer` to one of the last `max_answer_age` samples sent is applied (never an
//!   answer to an old sample, e.g. a backlog from a frozen controller);
//! - a `WatchdogStop` or `ShutdownStop` sets zero torque at once;
//! - with no applied answer for `command_timeout`, the torque goes to zero (a dead or frozen
//!   controller stops the robot instead of leaving the last torque on).
//!
//! Per period k: publish what the plant's link delivers (`PlantStep::sent`, `[plant.link]`:
//! the sample of period k − latency_periods, under its own seq `PlantStep::sent_k`; nothing
//! when it is lost or not yet due), sleep to the end of the period, take what arrived, apply.
//! The wake-up lateness against each deadline is the period jitter. Answer statistics count
//! the samples actually published: a sample is late when its answer arrives after the end of
//! the period it was published in, missing when no answer arrives.

use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

use wmr_protocol::{CommandKind, TorqueCommand};
use wmr_sim::Simulation;

use crate::link::{Arrival, PlantLink};
use crate::stats::{Latency, LoopStats};
use crate::wire;

/// Limits of the real-time hold.
#[derive(Debug, Clone, Copy)]
pub struct RealtimeOptions {
    /// Zero torque after this long without an applied answer.
    pub command_timeout: Duration,
    /// Apply only answers to the last this many samples sent (1 = only the newest).
    pub max_answer_age: u64,
}

/// The torque a real-time base holds, and the rules for changing it.
#[derive(Debug, Clone, Copy)]
pub struct Hold {
    opts: RealtimeOptions,
    tau: [f64; 2],
    newest_applied: Option<u64>,
    applied_at: Option<Instant>,
    /// Answers applied.
    pub applied: u64,
    /// Answers refused as too old.
    pub too_old: u64,
    /// The oldest applied answer [samples behind the newest sent].
    pub max_applied_age: u64,
    /// The longest a non-zero torque was held after its answer arrived [s].
    pub max_hold_s: f64,
}

impl Hold {
    /// Zero torque, nothing applied yet.
    pub fn new(opts: RealtimeOptions) -> Self {
        Hold {
            opts,
            tau: [0.0; 2],
            newest_applied: None,
            applied_at: None,
            applied: 0,
            too_old: 0,
            max_applied_age: 0,
            max_hold_s: 0.0,
        }
    }

    /// Takes a command that arrived at `at` while sample `newest_sent` is the newest sent;
    /// returns whether it changed the torque.
    pub fn take(&mut self, cmd: &TorqueCommand, newest_sent: u64, at: Instant) -> bool {
        match cmd.kind {
            CommandKind::WatchdogStop | CommandKind::ShutdownStop => {
                self.tau = [0.0; 2];
                true
            }
            CommandKind::Answer => {
                let fresh = cmd.seq <= newest_sent
                    && newest_sent - cmd.seq < self.opts.max_answer_age.max(1)
                    && self.newest_applied.is_none_or(|n| cmd.seq > n);
                if fresh {
                    self.newest_applied = Some(cmd.seq);
                    self.applied_at = Some(at);
                    self.tau = [cmd.tau_l, cmd.tau_r];
                    self.applied += 1;
                    self.max_applied_age = self.max_applied_age.max(newest_sent - cmd.seq);
                } else {
                    self.too_old += 1;
                }
                fresh
            }
            CommandKind::Refused => false,
        }
    }

    /// The torque to apply over the period starting at `now` [N·m]; zero once the newest
    /// applied answer is older than the command timeout.
    pub fn torque(&mut self, now: Instant) -> [f64; 2] {
        let expired = self
            .applied_at
            .is_none_or(|t| now.saturating_duration_since(t) > self.opts.command_timeout);
        if expired {
            self.tau = [0.0; 2];
        } else if self.tau != [0.0; 2] {
            let held = self
                .applied_at
                .map_or(0.0, |t| now.saturating_duration_since(t).as_secs_f64());
            self.max_hold_s = self.max_hold_s.max(held);
        }
        self.tau
    }
}

/// Runs `sim` to its end on the wall clock; `commands` is the channel `link` feeds.
pub fn run(
    sim: &mut Simulation,
    link: &mut PlantLink,
    commands: &Receiver<Arrival>,
    opts: RealtimeOptions,
    mut progress: impl FnMut(&Simulation),
) -> LoopStats {
    let period = Duration::from_secs_f64(sim.spec().dt_s);
    let total = sim.steps_total() as usize;
    // Per sample seq: when it was published and in which period.
    let mut sent_at: Vec<Option<(Instant, usize)>> = vec![None; total];
    let mut newest_sent: Option<u64> = None;
    let mut arrived_at: Vec<Option<Instant>> = vec![None; total];
    let mut jitter = Latency::default();
    let mut stats = LoopStats {
        clock: "realtime".into(),
        ..Default::default()
    };
    let mut hold = Hold::new(opts);
    let start = Instant::now();
    let deadline_of = |k: usize| start + period * (k as u32 + 1);
    while !sim.is_done() {
        let step = sim.sample();
        let k = step.k as usize;
        if let Some(m) = &step.sent {
            let s = wire::sensor_sample(step.sent_k, m);
            let at = link.publish_step(&s, &wire::plant_truth(step.k, &step.truth));
            sent_at[step.sent_k as usize] = Some((at, k));
            newest_sent = Some(step.sent_k);
        }
        let deadline = deadline_of(k);
        let now = Instant::now();
        if deadline > now {
            std::thread::sleep(deadline - now);
        }
        let late_by = Instant::now().saturating_duration_since(deadline);
        jitter.record_ns(late_by.as_nanos() as u64);
        if late_by >= period {
            stats.overruns += 1;
        }
        while let Ok(a) = commands.try_recv() {
            let j = a.cmd.seq as usize;
            if a.cmd.kind == CommandKind::Answer && j < total && arrived_at[j].is_none() {
                arrived_at[j] = Some(a.at);
            }
            match newest_sent {
                Some(n) => {
                    hold.take(&a.cmd, n, a.at);
                }
                // Nothing sent yet: no answer can be ours, a stop still stops.
                None if a.cmd.kind != CommandKind::Answer => {
                    hold.take(&a.cmd, 0, a.at);
                }
                None => {}
            }
        }
        let tau = hold.torque(Instant::now());
        if tau == [0.0; 2] {
            stats.stopped_periods += 1;
        }
        sim.apply_command(tau);
        progress(sim);
    }
    std::thread::sleep(Duration::from_millis(50));
    while let Ok(a) = commands.try_recv() {
        let j = a.cmd.seq as usize;
        if a.cmd.kind == CommandKind::Answer && j < total && arrived_at[j].is_none() {
            arrived_at[j] = Some(a.at);
        }
    }
    let mut rtt = Latency::default();
    let mut published = 0u64;
    for j in 0..total {
        let Some((sent, period)) = sent_at[j] else {
            continue;
        };
        published += 1;
        match arrived_at[j] {
            Some(at) => {
                rtt.record_ns(at.saturating_duration_since(sent).as_nanos() as u64);
                if at > deadline_of(period) {
                    stats.late += 1;
                    if sent > deadline_of(period) {
                        stats.late_sample_sent_late += 1;
                    }
                }
            }
            None => stats.missing += 1,
        }
    }
    stats.steps = sim.step_index();
    stats.steps_per_s = stats.steps as f64 / start.elapsed().as_secs_f64();
    stats.rtt = rtt.percentiles();
    stats.wake_jitter = Some(jitter.percentiles());
    stats.deadline_miss_ratio = Some((stats.late + stats.missing) as f64 / published.max(1) as f64);
    stats.rejected = link.rejected.load(std::sync::atomic::Ordering::Relaxed);
    stats.foreign = link.foreign.load(std::sync::atomic::Ordering::Relaxed);
    stats.applied = hold.applied;
    stats.too_old = hold.too_old;
    stats.max_applied_age = hold.max_applied_age;
    stats.max_hold_s = hold.max_hold_s;
    stats
}

#[cfg(test)]
mod tests {
    use super::*;
    use wmr_protocol::ControllerMode;

    fn answer(seq: u64, tau: f64) -> TorqueCommand {
        TorqueCommand {
            seq,
            t_ns: seq * 1_000_000,
            tau_l: tau,
            tau_r: tau,
            saturated: 0,
            mode: ControllerMode::Tracking,
            kind: CommandKind::Answer,
        }
    }

    fn opts() -> RealtimeOptions {
        RealtimeOptions {
            command_timeout: Duration::from_millis(20),
            max_answer_age: 2,
        }
    }

    #[test]
    fn holds_the_newest_answer_and_never_an_old_one() {
        let t0 = Instant::now();
        let mut h = Hold::new(opts());
        assert!(h.take(&answer(10, 1.0), 10, t0));
        assert_eq!(h.torque(t0), [1.0, 1.0]);
        assert!(
            !h.take(&answer(9, 2.0), 10, t0),
            "older than the one applied"
        );
        assert!(!h.take(&answer(5, 2.0), 12, t0), "a backlog answer");
        assert!(h.take(&answer(11, 3.0), 12, t0));
        assert_eq!(h.torque(t0), [3.0, 3.0]);
    }

    #[test]
    fn a_stop_zeroes_at_once_and_silence_zeroes_after_the_timeout() {
        let t0 = Instant::now();
        let mut h = Hold::new(opts());
        h.take(&answer(1, 1.0), 1, t0);
        assert_eq!(h.torque(t0 + Duration::from_millis(19)), [1.0, 1.0]);
        assert_eq!(h.torque(t0 + Duration::from_millis(21)), [0.0, 0.0]);
        let mut h = Hold::new(opts());
        h.take(&answer(1, 1.0), 1, t0);
        let stop = TorqueCommand {
            kind: CommandKind::WatchdogStop,
            tau_l: 0.0,
            tau_r: 0.0,
            mode: ControllerMode::SafeStop,
            ..answer(1, 0.0)
        };
        assert!(h.take(&stop, 2, t0));
        assert_eq!(h.torque(t0), [0.0, 0.0]);
    }
}
