//! The sample clock: the interval dt each step integrates over, from the samples' `t_ns`.
//!
//! A base samples on a periodic schedule t_k = t₀ + k T, but what reaches the controller is
//! stamped with jitter (the stamp is taken by a thread that is itself scheduled late, or by a
//! clock read after a bus transfer), and some samples never arrive. Integrating over the raw
//! stamp differences turns ±100 µs of stamp jitter at 1 kHz into ±10 % errors in every
//! integrator (the observer's heading prediction above all: measured as 100× the torque
//! chatter). This clock instead tracks the schedule with a second-order phase-locked loop on
//! the stamps:
//!
//! - predicted instant t̃⁻ = t̃ + n T̂ with n = round((t − t̃)/T̂) ≥ 1 (n − 1 samples were lost);
//! - residual ε = t − t̃⁻; if |ε| ≤ `jitter_tolerance`·T̂ the stamp is on schedule:
//!   t̃ ← t̃⁻ + α ε, T̂ ← T̂ + β ε / n (T̂ held within ±`max_drift` of the nominal period), and
//!   the step's interval is dt = t̃_new − t̃_old;
//! - otherwise the sample is irregular (a base that is not periodic, a stall, a restart): the
//!   clock re-synchronises on the stamp, t̃ ← t, and dt is the raw difference.
//!
//! With α = 0.05 the interval's jitter is ≈ α·(stamp jitter) (20× smaller), while the sum of
//! the intervals follows the stamps with no drift; with β = 5·10⁻⁴ a base whose crystal is
//! 0.1 % off is followed within a few thousand samples (the loop is critically damped near
//! β = α²/4). The nominal period T is the controller's `dt` (the service sets it from
//! `service.control_period_s`, the scenario from `plant.dt_s`).

use serde::{Deserialize, Serialize};
use wmr_params::Params;

/// Sample clock: the interval each step integrates over tracks the base's sampling schedule
/// from the stamps; a stamp off schedule by more than jitter_tolerance periods re-synchronises
/// it; the tracked period stays within max_drift of `service.control_period_s`.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Params)]
#[serde(default, deny_unknown_fields)]
pub struct ClockConfig {
    /// Track the sampling schedule (false: dt is the raw stamp difference).
    #[param(default = true)]
    pub enabled: bool,
    /// Largest |residual| of an on-schedule stamp, as a fraction of the period [1] (< 0.5).
    #[param(default = 0.35, unit = "1", range = "(0, 0.5)")]
    pub jitter_tolerance: f64,
    /// Phase gain α of the clock loop [1] (0 < α ≤ 1; 1: follow every stamp).
    #[param(default = 0.05, unit = "1", range = "(0, 1]")]
    pub phase_gain: f64,
    /// Period gain β of the clock loop [1] (0: the period stays nominal).
    #[param(default = 5e-4, unit = "1", range = "[0, 0.25]")]
    pub period_gain: f64,
    /// Largest relative deviation of the tracked period from the nominal one [1].
    #[param(default = 0.02, unit = "1", range = "[0, 0.5)")]
    pub max_drift: f64,
}

/// One step's interval.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Interval {
    /// The interval to integrate over [s] (> 0).
    pub dt: f64,
    /// Samples missing before this one (on-schedule stamps only) [1].
    pub missed: u32,
    /// The stamp was off schedule and the clock re-synchronised on it.
    pub irregular: bool,
}

/// Clock state: the tracked instant t̃ (ns since the first sample) and period T̂.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SampleClock {
    origin_ns: Option<u64>,
    last_stamp_ns: u64,
    t_hat_ns: f64,
    period_ns: f64,
}

impl SampleClock {
    /// A clock that has seen no sample.
    pub fn new() -> Self {
        Self::default()
    }

    /// Forget every sample.
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// The tracked period T̂ [s] (None before the first sample).
    pub fn period_s(&self) -> Option<f64> {
        self.origin_ns.map(|_| self.period_ns * 1e-9)
    }

    /// The tracked sampling instant minus the last sample's stamp [s] (0 before the first
    /// sample, or after a re-synchronisation): a reference looked up at the stamp is this far
    /// from the instant the sample was taken at.
    pub fn offset_s(&self) -> f64 {
        match self.origin_ns {
            Some(origin) if self.last_stamp_ns >= origin => {
                (self.t_hat_ns - (self.last_stamp_ns - origin) as f64) * 1e-9
            }
            _ => 0.0,
        }
    }

    /// The interval of the sample stamped `t_ns`, for a base of nominal period `nominal_s`
    /// [s]. The first sample, and a stamp not after the previous one, get the tracked period.
    pub fn interval(&mut self, cfg: &ClockConfig, t_ns: u64, nominal_s: f64) -> Interval {
        let nominal_ns = nominal_s * 1e9;
        let Some(origin) = self.origin_ns else {
            *self = Self {
                origin_ns: Some(t_ns),
                last_stamp_ns: t_ns,
                t_hat_ns: 0.0,
                period_ns: nominal_ns,
            };
            return Interval {
                dt: nominal_s,
                ..Interval::default()
            };
        };
        if t_ns <= self.last_stamp_ns || t_ns < origin {
            return Interval {
                dt: self.period_ns * 1e-9,
                irregular: true,
                ..Interval::default()
            };
        }
        self.last_stamp_ns = t_ns;
        let t = (t_ns - origin) as f64;
        let m = (t - self.t_hat_ns) / self.period_ns;
        let n = m.round().max(1.0);
        let predicted = self.t_hat_ns + n * self.period_ns;
        let eps = t - predicted;
        if !cfg.enabled || eps.abs() > cfg.jitter_tolerance * self.period_ns {
            let dt_ns = t - self.t_hat_ns;
            self.t_hat_ns = t;
            return Interval {
                dt: dt_ns.max(1.0) * 1e-9,
                missed: 0,
                irregular: cfg.enabled,
            };
        }
        let t_new = predicted + cfg.phase_gain * eps;
        let (lo, hi) = (
            nominal_ns * (1.0 - cfg.max_drift),
            nominal_ns * (1.0 + cfg.max_drift),
        );
        self.period_ns = (self.period_ns + cfg.period_gain * eps / n).clamp(lo, hi);
        let dt_ns = t_new - self.t_hat_ns;
        self.t_hat_ns = t_new;
        Interval {
            dt: dt_ns * 1e-9,
            missed: n as u32 - 1,
            irregular: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: f64 = 1e-3;

    fn run(stamps: &[u64]) -> Vec<Interval> {
        let mut c = SampleClock::new();
        stamps
            .iter()
            .map(|&t| c.interval(&ClockConfig::default(), t, T))
            .collect()
    }

    #[test]
    fn periodic_stamps_give_the_period() {
        let iv = run(&(0..100).map(|k| 5_000 + k * 1_000_000).collect::<Vec<_>>());
        assert!(iv
            .iter()
            .all(|i| (i.dt - T).abs() < 1e-15 && i.missed == 0 && !i.irregular));
    }

    #[test]
    fn lost_samples_are_counted_and_bridged() {
        let stamps = [0u64, 1_000_000, 2_000_000, 5_000_000, 6_000_000];
        let iv = run(&stamps);
        assert_eq!(iv[3].missed, 2);
        assert!((iv[3].dt - 3e-3).abs() < 1e-12);
        assert!((iv[4].dt - T).abs() < 1e-12);
    }

    #[test]
    fn stamp_jitter_is_attenuated_and_time_does_not_drift() {
        // ±100 µs deterministic pseudo-random jitter.
        let mut x = 12345u64;
        let stamps: Vec<u64> = (0..20_000u64)
            .map(|k| {
                x = x
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let j = ((x >> 33) % 200_001) as i64 - 100_000;
                (1_000_000_000 + k as i64 * 1_000_000 + j) as u64
            })
            .collect();
        let iv = run(&stamps);
        let worst = iv[100..]
            .iter()
            .map(|i| (i.dt - T).abs())
            .fold(0.0, f64::max);
        assert!(worst < 2.5e-5, "interval error {worst}");
        let total: f64 = iv[1..].iter().map(|i| i.dt).sum();
        let mut c = SampleClock::new();
        let worst_offset = stamps
            .iter()
            .enumerate()
            .map(|(k, &t)| {
                c.interval(&ClockConfig::default(), t, T);
                let true_t = (1_000_000_000 + k as u64 * 1_000_000) as f64 * 1e-9;
                if k > 200 {
                    (t as f64 * 1e-9 + c.offset_s() - true_t).abs()
                } else {
                    0.0
                }
            })
            .fold(0.0, f64::max);
        assert!(worst_offset < 4e-5, "tracked instant off by {worst_offset}");
        let span = (stamps[stamps.len() - 1] - stamps[0]) as f64 * 1e-9;
        assert!((total - span).abs() < 2e-4, "{total} vs {span}");
    }

    #[test]
    fn a_slow_crystal_is_followed() {
        let stamps: Vec<u64> = (0..20_000u64).map(|k| k * 1_001_000).collect();
        let iv = run(&stamps);
        assert!(iv[10_000..]
            .iter()
            .all(|i| (i.dt - 1.001e-3).abs() < 1e-7 && !i.irregular));
    }

    #[test]
    fn off_schedule_stamps_resynchronise() {
        let iv = run(&[0, 1_000_000, 2_500_000, 3_500_000]);
        assert!(iv[2].irregular && (iv[2].dt - 1.5e-3).abs() < 1e-12);
        assert!(!iv[3].irregular && (iv[3].dt - T).abs() < 1e-12);
    }
}
