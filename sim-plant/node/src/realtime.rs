//! Real-time clock: the plant steps on the wall clock at the scenario rate, as a real base
//! does, and applies the newest torque it has (zero-order hold).
//!
//! Per period k: publish sample k, sleep to the end of the period, apply the torque answering
//! k if it arrived in time, else keep the previous one and count the command late (or, if it
//! never comes, missing). The wake-up lateness against each deadline is the period jitter.

use std::time::{Duration, Instant};

use wmr_sim::Simulation;

use crate::link::PlantLink;
use crate::stats::{Latency, LoopStats};

/// Runs `sim` to its end on the wall clock. `progress` is called after every step.
pub fn run(
    sim: &mut Simulation,
    link: &mut PlantLink,
    mut progress: impl FnMut(&Simulation),
) -> LoopStats {
    let period = Duration::from_secs_f64(sim.scenario().dt_s);
    let total = sim.steps_total() as usize;
    let mut sent_at: Vec<Option<Instant>> = vec![None; total];
    let mut arrived_at: Vec<Option<Instant>> = vec![None; total];
    let mut jitter = Latency::default();
    let mut stats = LoopStats {
        clock: "realtime".into(),
        ..Default::default()
    };
    let mut tau = [0.0; 2];
    let mut newest_applied: Option<u64> = None;
    let start = Instant::now();
    let deadline_of = |k: usize| start + period * (k as u32 + 1);
    while !sim.is_done() {
        let (s, r, t) = sim.sample();
        let k = s.seq as usize;
        sent_at[k] = Some(link.publish_step(&s, &r, &t));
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
        while let Ok(a) = link.torques.try_recv() {
            let j = a.cmd.seq as usize;
            if j >= total || arrived_at[j].is_some() || sent_at[j].is_none() {
                continue;
            }
            arrived_at[j] = Some(a.at);
            // Zero-order hold of the newest command.
            if newest_applied.is_none_or(|n| a.cmd.seq > n) {
                newest_applied = Some(a.cmd.seq);
                tau = [a.cmd.tau_l, a.cmd.tau_r];
            }
        }
        while let Ok((seq, i_hat)) = link.slips.try_recv() {
            sim.record_slip_estimate(seq, i_hat);
        }
        sim.apply(tau);
        progress(sim);
    }
    std::thread::sleep(Duration::from_millis(50));
    while let Ok(a) = link.torques.try_recv() {
        let j = a.cmd.seq as usize;
        if j < total && arrived_at[j].is_none() {
            arrived_at[j] = Some(a.at);
        }
    }
    let mut rtt = Latency::default();
    for k in 0..total {
        match (sent_at[k], arrived_at[k]) {
            (Some(sent), Some(at)) => {
                rtt.record_ns(at.saturating_duration_since(sent).as_nanos() as u64);
                if at > deadline_of(k) {
                    stats.late += 1;
                    if sent > deadline_of(k) {
                        stats.late_sample_sent_late += 1;
                    }
                }
            }
            _ => stats.missing += 1,
        }
    }
    stats.steps = sim.step_index();
    stats.steps_per_s = stats.steps as f64 / start.elapsed().as_secs_f64();
    stats.rtt = rtt.percentiles();
    stats.wake_jitter = Some(jitter.percentiles());
    stats.deadline_miss_ratio = Some((stats.late + stats.missing) as f64 / total.max(1) as f64);
    stats.rejected = link.rejected.load(std::sync::atomic::Ordering::Relaxed);
    stats
}
