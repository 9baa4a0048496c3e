//! Statistics of the plant's loop: torque round-trip times (HDR histogram), late and missing
//! commands, retransmissions, and in real-time mode the wake-up jitter of the period.

use hdrhistogram::Histogram;
use serde::Serialize;

/// Percentiles of one histogram [µs].
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq)]
pub struct Percentiles {
    /// Samples.
    pub n: u64,
    /// Median [µs].
    pub p50_us: f64,
    /// 90th percentile [µs].
    pub p90_us: f64,
    /// 99th percentile [µs].
    pub p99_us: f64,
    /// 99.9th percentile [µs].
    pub p999_us: f64,
    /// Maximum [µs].
    pub max_us: f64,
}

/// A latency histogram in nanoseconds, 1 ns to 10 s, 3 significant digits.
#[derive(Debug, Clone)]
pub struct Latency(Histogram<u64>);

impl Default for Latency {
    fn default() -> Self {
        Latency(Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("static bounds are valid"))
    }
}

impl Latency {
    /// Records one duration [ns] (clamped into the histogram's range).
    pub fn record_ns(&mut self, ns: u64) {
        self.0.saturating_record(ns.max(1));
    }

    /// Percentiles in microseconds.
    pub fn percentiles(&self) -> Percentiles {
        let h = &self.0;
        let us = |q: f64| h.value_at_quantile(q) as f64 / 1000.0;
        Percentiles {
            n: h.len(),
            p50_us: us(0.5),
            p90_us: us(0.9),
            p99_us: us(0.99),
            p999_us: us(0.999),
            max_us: h.max() as f64 / 1000.0,
        }
    }
}

/// Loop statistics printed beside the evaluation summary.
#[derive(Debug, Clone, Default, Serialize)]
pub struct LoopStats {
    /// `lockstep` or `realtime`.
    pub clock: String,
    /// Steps run.
    pub steps: u64,
    /// Steps per second of wall time.
    pub steps_per_s: f64,
    /// Sensor sample out → torque in [µs].
    pub rtt: Percentiles,
    /// Real-time only: commands that arrived after their period ended (older torque held).
    pub late: u64,
    /// Commands that never arrived.
    pub missing: u64,
    /// Lockstep only: sensor samples sent again while waiting for a (restarted) controller.
    pub retransmits: u64,
    /// Torque payloads that did not decode or validate.
    pub rejected: u64,
    /// Torque commands not from the bound controller, or put on another key (a wildcard).
    pub foreign: u64,
    /// Real time: answers applied [1].
    pub applied: u64,
    /// Real time: answers not applied because their sample was older than the newest
    /// `max_answer_age` samples sent, or not newer than the one applied (a backlog) [1].
    pub too_old: u64,
    /// Real time: the oldest applied answer, in samples behind the newest sent [1].
    pub max_applied_age: u64,
    /// Real time: the longest a non-zero torque was held after its answer arrived [s]
    /// (at most the command timeout plus a period).
    pub max_hold_s: f64,
    /// Real-time only: lateness of each period's wake-up against its deadline [µs].
    pub wake_jitter: Option<Percentiles>,
    /// Real-time only: periods whose wake-up was a whole period or more late.
    pub overruns: u64,
    /// Real-time only: fraction of steps whose torque missed its period (late + missing).
    pub deadline_miss_ratio: Option<f64>,
    /// Real-time only: of the late commands, those whose sample was itself published after its
    /// period had ended (the plant was behind after an overrun; no loop could have made it).
    pub late_sample_sent_late: u64,
    /// Lockstep: commands received while waiting that were not the awaited answer (answers
    /// to older samples, watchdog or shutdown stops) [1].
    pub ignored: u64,
    /// Lockstep: answers discarded on purpose (`--drop-answer-to`, a lost-command test) [1].
    pub dropped_on_purpose: u64,
    /// Real time: periods run at zero torque because no valid answer arrived within the
    /// command timeout, or a stop command said so [1].
    pub stopped_periods: u64,
}
