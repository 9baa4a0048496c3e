//! Lockstep clock: step k+1 is integrated only after the torque answering sample k arrived.
//!
//! The run is deterministic (the plant and the controller see exactly the inputs of a
//! one-process `wmr-eval` run) and goes as fast as the loop allows. While waiting, the sample
//! is sent again every `retry` so that a controller restarted mid-run picks the run up; a
//! controller silent for `timeout` ends the run with an error instead of a hang.

use std::sync::mpsc::RecvTimeoutError;
use std::time::{Duration, Instant};

use wmr_protocol::ControllerMode;
use wmr_sim::Simulation;

use crate::link::PlantLink;
use crate::stats::{Latency, LoopStats};

/// Why a lockstep run stopped early.
#[derive(Debug, thiserror::Error)]
pub enum LockstepError {
    /// No torque answered a sample in time.
    #[error("no torque command for sample {seq} (t = {t_s:.3} s) within {timeout_s} s: is wmr-controller running for this robot?")]
    ControllerSilent {
        /// Sample waiting for an answer.
        seq: u64,
        /// Its simulation time [s].
        t_s: f64,
        /// The timeout [s].
        timeout_s: f64,
    },
}

/// Options of a lockstep run.
#[derive(Debug, Clone, Copy)]
pub struct LockstepOptions {
    /// Give up after this long without an answer.
    pub timeout: Duration,
    /// Send the sample again after this long without an answer.
    pub retry: Duration,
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
    let start = Instant::now();
    while !sim.is_done() {
        let (s, r, t) = sim.sample();
        // Stamped just before the sensor sample's put (not after the truth's).
        let sent = link.publish_step(&s, &r, &t);
        let mut last_send = sent;
        let mut resent = false;
        let tau = loop {
            match link.torques.recv_timeout(opts.retry) {
                // A safe-stop zero stamped with this sample can be the controller's watchdog
                // (the real answer was lost and the controller then went quiet), not its
                // answer: only take it once the sample was sent again, when the controller
                // repeats its cached answer to this very sample.
                Ok(a) if a.cmd.mode == ControllerMode::SafeStop && !resent => {}
                Ok(a) if a.cmd.seq == s.seq && a.cmd.t_ns == s.t_ns => {
                    rtt.record_ns(a.at.saturating_duration_since(last_send).as_nanos() as u64);
                    break [a.cmd.tau_l, a.cmd.tau_r];
                }
                // An answer to an older sample (a duplicate, or a safe-stop zero): not ours.
                Ok(_) => {}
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
                last_send = link.republish(&s, &r);
                resent = true;
                stats.retransmits += 1;
            }
        };
        while let Ok((seq, i_hat)) = link.slips.try_recv() {
            sim.record_slip_estimate(seq, i_hat);
        }
        sim.apply(tau);
        progress(sim);
    }
    // Late slip estimates of the last steps.
    let drain_until = Instant::now() + Duration::from_millis(50);
    while Instant::now() < drain_until {
        match link.slips.recv_timeout(Duration::from_millis(10)) {
            Ok((seq, i_hat)) => sim.record_slip_estimate(seq, i_hat),
            Err(_) => break,
        }
    }
    stats.steps = sim.step_index();
    stats.steps_per_s = stats.steps as f64 / start.elapsed().as_secs_f64();
    stats.rtt = rtt.percentiles();
    stats.rejected = link.rejected.load(std::sync::atomic::Ordering::Relaxed);
    Ok(stats)
}
