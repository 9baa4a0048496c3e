//! Token buckets: what a peer may cost the service per second.
//!
//! A reference flood (20 kHz measured) or a config-query flood (a third of a core measured)
//! from one peer must not slow the control loops. Each robot's reference subscriber and
//! config queryable take a token before doing any work; without one the message is dropped
//! before it touches the robot's loop (counted, logged rate-limited). The query bucket fills
//! with wall time; the reference bucket with the robot's accepted sensor samples
//! ([`TokenBucket::add`]), so its rate follows the robot's clock, not the wall's (a planner
//! follows that clock: a lockstep simulator at 10 k steps/s gets 10 k references/s).

use std::time::Instant;

/// A bucket of `burst` tokens refilled at `rate` per second.
#[derive(Debug, Clone, Copy)]
pub struct TokenBucket {
    rate: f64,
    burst: f64,
    tokens: f64,
    at: Option<Instant>,
}

impl TokenBucket {
    /// A full bucket.
    pub fn new(rate: f64, burst: u32) -> Self {
        TokenBucket {
            rate,
            burst: f64::from(burst),
            tokens: f64::from(burst),
            at: None,
        }
    }

    /// A bucket of `burst` tokens refilled only by [`TokenBucket::add`].
    pub fn manual(burst: u32) -> Self {
        TokenBucket::new(0.0, burst)
    }

    /// Adds `n` tokens (up to the burst).
    pub fn add(&mut self, n: f64) {
        self.tokens = (self.tokens + n).min(self.burst);
    }

    /// Takes a token at `now`, if there is one.
    pub fn take(&mut self, now: Instant) -> bool {
        if let Some(at) = self.at {
            let dt = now.saturating_duration_since(at).as_secs_f64();
            self.tokens = (self.tokens + dt * self.rate).min(self.burst);
        }
        self.at = Some(now);
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            true
        } else {
            false
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn a_burst_then_the_rate() {
        let t0 = Instant::now();
        let mut b = TokenBucket::new(1000.0, 10);
        assert_eq!((0..20).filter(|_| b.take(t0)).count(), 10);
        // 20 kHz for 1 s: 1000 pass.
        let passed = (1..=20_000)
            .filter(|i| b.take(t0 + Duration::from_micros(50 * i)))
            .count();
        assert!((999..=1001).contains(&passed), "{passed}");
    }

    #[test]
    fn a_manual_bucket_fills_only_when_told() {
        let t0 = Instant::now();
        let mut b = TokenBucket::manual(4);
        assert_eq!((0..10).filter(|_| b.take(t0)).count(), 4);
        assert!(!b.take(t0 + Duration::from_secs(10)), "no refill with time");
        b.add(2.5);
        assert_eq!((0..10).filter(|_| b.take(t0)).count(), 2);
        b.add(100.0);
        assert_eq!(
            (0..10).filter(|_| b.take(t0)).count(),
            4,
            "capped at the burst"
        );
    }
}
