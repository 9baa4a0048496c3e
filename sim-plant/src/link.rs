//! What the wire between a base and its controller does to the sensor samples
//! (`[plant.link]`): loss in bursts, timestamp jitter, a fixed latency in periods.
//!
//! The plant still integrates every period with whatever torque it was last given; only what
//! reaches the controller changes ([`crate::PlantStep::sent`]):
//!
//! - **Loss**: at each period not inside a burst a burst starts with probability `loss_prob`;
//!   it loses a uniformly drawn 1..=`burst_max` consecutive deliveries (this period included).
//!   A new burst may start the period right after one ends, so observed runs of losses are
//!   bursts chained with probability `loss_prob`. The lost fraction is
//!   E[L]/((1 − p)/p + E[L]), E[L] = (burst_max + 1)/2. The loss process runs on the delivery
//!   periods: under latency N the delivery of period k (the sample of period k − N) is what is
//!   lost.
//! - **Jitter**: the sample's timestamp `t_ns` is stamped with an error drawn uniformly in
//!   ±`jitter_s`; the true sampling instants stay k·dt (the trace and [`crate::Truth`] keep
//!   them). A stamp is clamped to ≥ 0 and to ≥ the previous period's stamp + 1 ns, so stamps
//!   are strictly increasing. With `jitter_s` < dt/2 that clamp can only act on the first
//!   sample (a negative stamp error at t = 0); with `jitter_s` up to dt it also acts when two
//!   neighbouring errors cross, and then biases those stamps late.
//! - **Latency**: at period k the controller receives the measurement of period k − N
//!   (`latency_periods`); nothing is received in the first N periods.
//!
//! Randomness: two ChaCha8 streams of the scenario `seed`, one for loss (stream 1) and one for
//! jitter (stream 2), both independent of the sensor noise (stream 0), so adding loss or
//! jitter does not change the noise sequence, and adding jitter does not change which
//! samples are lost. A fault that is off draws nothing. Per period the link allocates nothing
//! (the delay line is allocated once, `latency_periods` + 1 measurements).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use wmr_model::Measurement;

/// The largest `latency_periods` accepted (10 s at 1 kHz).
pub const MAX_LATENCY_PERIODS: u32 = 10_000;

/// The largest `burst_max` accepted [periods].
pub const MAX_BURST: u32 = 1_000_000;

/// ChaCha stream of the loss process.
const LOSS_STREAM: u64 = 1;
/// ChaCha stream of the timestamp jitter.
const JITTER_STREAM: u64 = 2;

/// The `[plant.link]` table. Every default means "no fault".
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct LinkSpec {
    /// Probability per period that a loss burst starts [1], in [0, 1) (default 0).
    pub loss_prob: f64,
    /// A burst loses a uniformly drawn 1..=burst_max consecutive samples [periods]
    /// (default 1: single losses).
    pub burst_max: u32,
    /// Timestamp error bound: `t_ns` is stamped with a uniform error in ±jitter_s [s], in
    /// [0, dt_s) (default 0).
    pub jitter_s: f64,
    /// The controller receives the measurement of period k − N at period k [periods]
    /// (default 0).
    pub latency_periods: u32,
}

impl Default for LinkSpec {
    fn default() -> Self {
        Self {
            loss_prob: 0.0,
            burst_max: 1,
            jitter_s: 0.0,
            latency_periods: 0,
        }
    }
}

impl LinkSpec {
    /// Check every value against the sample period dt [s].
    pub fn validate(&self, dt_s: f64) -> Result<(), String> {
        if !(self.loss_prob.is_finite() && (0.0..1.0).contains(&self.loss_prob)) {
            return Err(format!(
                "link.loss_prob must be in [0, 1), got {}",
                self.loss_prob
            ));
        }
        if !(1..=MAX_BURST).contains(&self.burst_max) {
            return Err(format!(
                "link.burst_max must be in 1..={MAX_BURST} periods, got {}",
                self.burst_max
            ));
        }
        if !(self.jitter_s.is_finite() && self.jitter_s >= 0.0 && self.jitter_s < dt_s) {
            return Err(format!(
                "link.jitter_s must be in [0, dt_s = {dt_s}) s, got {}",
                self.jitter_s
            ));
        }
        if self.latency_periods > MAX_LATENCY_PERIODS {
            return Err(format!(
                "link.latency_periods must be ≤ {MAX_LATENCY_PERIODS}, got {}",
                self.latency_periods
            ));
        }
        Ok(())
    }

    /// True when the link does nothing to the samples.
    pub fn is_ideal(&self) -> bool {
        self.loss_prob == 0.0 && self.jitter_s == 0.0 && self.latency_periods == 0
    }
}

/// The link of a running simulation.
#[derive(Clone, Debug)]
pub struct Link {
    spec: LinkSpec,
    loss_rng: ChaCha8Rng,
    jitter_rng: ChaCha8Rng,
    /// Deliveries still to lose in the current burst (this period's not counted).
    burst_left: u32,
    /// The previous stamp [ns].
    last_stamp: Option<u64>,
    /// Measurements not yet delivered, oldest first (at most latency_periods + 1).
    delay: VecDeque<Measurement>,
}

impl Link {
    /// The link of a validated spec; its RNG streams derive from `seed`.
    pub fn new(spec: LinkSpec, seed: u64) -> Self {
        let stream = |s: u64| {
            let mut r = ChaCha8Rng::seed_from_u64(seed);
            r.set_stream(s);
            r
        };
        Self {
            spec,
            loss_rng: stream(LOSS_STREAM),
            jitter_rng: stream(JITTER_STREAM),
            burst_left: 0,
            last_stamp: None,
            delay: VecDeque::with_capacity(spec.latency_periods as usize + 1),
        }
    }

    /// The stamp [ns] of a sample taken at the true instant `t_ns` [ns] (module doc: uniform
    /// error in ±jitter_s, clamped to ≥ 0 and strictly increasing). Call once per period.
    pub fn stamp(&mut self, t_ns: u64) -> u64 {
        if self.spec.jitter_s == 0.0 {
            return t_ns;
        }
        let e: f64 = self
            .jitter_rng
            .random_range(-self.spec.jitter_s..=self.spec.jitter_s);
        let raw = (t_ns as f64 + e * 1e9).round().max(0.0) as u64;
        let stamp = match self.last_stamp {
            Some(last) => raw.max(last + 1),
            None => raw,
        };
        self.last_stamp = Some(stamp);
        stamp
    }

    /// Whether this period's delivery is lost (advances the loss process by one period).
    fn lost(&mut self) -> bool {
        if self.burst_left > 0 {
            self.burst_left -= 1;
            return true;
        }
        if self.spec.loss_prob > 0.0 && self.loss_rng.random::<f64>() < self.spec.loss_prob {
            self.burst_left = self.loss_rng.random_range(1..=self.spec.burst_max) - 1;
            return true;
        }
        false
    }

    /// Takes this period's fresh measurement and returns what reaches the controller this
    /// period: the measurement of latency_periods ago, unless lost. Call once per period.
    pub fn deliver(&mut self, fresh: Measurement) -> Option<Measurement> {
        let due = if self.spec.latency_periods == 0 {
            Some(fresh)
        } else {
            self.delay.push_back(fresh);
            if self.delay.len() > self.spec.latency_periods as usize {
                self.delay.pop_front()
            } else {
                None
            }
        };
        let lost = self.lost();
        due.filter(|_| !lost)
    }
}
