//! The base's sample cadence against the configured period: lost samples counted, and a base
//! that samples at another rate than `service.control_period_s` says reported.
//!
//! The controller bridges lost samples and schedules its gains from the period it tracks
//! (`wmr_control::sample_clock`), but that period is only followed within ±2 % of the
//! configured one. A base at 100 Hz behind a service configured for 1 kHz would trip the
//! watchdog between every two samples; this module names the misconfiguration instead of
//! leaving a robot that only ever soft-starts. Warnings are rate-limited.

use std::time::{Duration, Instant};

/// Consecutive off-period gaps before the period is reported as wrong [samples].
const MISMATCH_RUN: u32 = 200;
/// Shortest time between two warnings of one kind [s].
const WARN_EVERY: Duration = Duration::from_secs(10);

/// Cadence bookkeeping of one robot's sensor stream.
#[derive(Debug)]
pub struct Cadence {
    period_ns: f64,
    off_run: u32,
    lost: u64,
    lost_reported: u64,
    last_warn: Option<Instant>,
    last_lost_log: Option<Instant>,
}

impl Cadence {
    /// For a configured period [s].
    pub fn new(period_s: f64) -> Self {
        Self {
            period_ns: period_s * 1e9,
            off_run: 0,
            lost: 0,
            lost_reported: 0,
            last_warn: None,
            last_lost_log: None,
        }
    }

    /// Samples lost so far (gaps of n periods count n − 1) [1].
    pub fn lost(&self) -> u64 {
        self.lost
    }

    /// Fold in the gap [ns] between two accepted samples (both on the same clock, within the
    /// watchdog) at wall-clock `now`.
    pub fn gap(&mut self, robot: &str, gap_ns: u64, now: Instant) {
        let m = gap_ns as f64 / self.period_ns;
        let n = m.round().max(1.0);
        let on_period = (m - 1.0).abs() <= 0.35;
        if on_period {
            self.off_run = 0;
        } else {
            self.off_run = self.off_run.saturating_add(1);
            if (m - n).abs() <= 0.35 && n >= 2.0 {
                self.lost += n as u64 - 1;
            }
        }
        let due = |last: Option<Instant>| last.is_none_or(|t| now.duration_since(t) >= WARN_EVERY);
        if self.off_run >= MISMATCH_RUN && due(self.last_warn) {
            self.last_warn = Some(now);
            tracing::warn!(
                robot,
                gap_s = gap_ns as f64 * 1e-9,
                configured_s = self.period_ns * 1e-9,
                "the base's samples do not arrive every service.control_period_s: set it to the \
                 base's sample period (the controller schedules its gains from it)"
            );
        }
        if self.lost > self.lost_reported && due(self.last_lost_log) {
            self.last_lost_log = Some(now);
            tracing::info!(
                robot,
                lost = self.lost - self.lost_reported,
                total = self.lost,
                "sensor samples lost (bridged by the controller)"
            );
            self.lost_reported = self.lost;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lost_samples_are_counted_and_a_wrong_period_is_seen() {
        let now = Instant::now();
        let mut c = Cadence::new(1e-3);
        for gap in [1_000_000, 3_000_000, 1_000_000, 2_050_000] {
            c.gap("r1", gap, now);
        }
        assert_eq!(c.lost(), 3);
        assert_eq!(c.off_run, 1);
        let mut slow = Cadence::new(1e-3);
        for _ in 0..MISMATCH_RUN {
            slow.gap("r1", 10_000_000, now);
        }
        assert!(slow.off_run >= MISMATCH_RUN && slow.last_warn.is_some());
    }
}
