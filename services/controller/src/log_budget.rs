//! Rate-limited logging for every path a peer can trigger.
//!
//! A hostile or broken peer can make any log line on its input path fire thousands of times
//! a second (23 MB of log in a 40 s storm before this). [`LogBudget`] lets one line through
//! per interval and counts what it held back, so the next line that goes through says how
//! many were suppressed; the counters in the status count every event regardless.

use std::time::{Duration, Instant};

/// At most one log line per `every`, with the number suppressed in between.
#[derive(Debug, Clone, Copy)]
pub struct LogBudget {
    every: Duration,
    last: Option<Instant>,
    suppressed: u64,
}

impl LogBudget {
    /// A budget of one line per `every`.
    pub const fn new(every: Duration) -> Self {
        LogBudget {
            every,
            last: None,
            suppressed: 0,
        }
    }

    /// Whether a line may be logged at `now`; if so, how many were suppressed since the last
    /// one that was.
    pub fn allow(&mut self, now: Instant) -> Option<u64> {
        let due = self
            .last
            .is_none_or(|t| now.saturating_duration_since(t) >= self.every);
        if due {
            self.last = Some(now);
            Some(std::mem::take(&mut self.suppressed))
        } else {
            self.suppressed += 1;
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_line_per_interval_with_the_count_held_back() {
        let t0 = Instant::now();
        let mut b = LogBudget::new(Duration::from_millis(100));
        assert_eq!(b.allow(t0), Some(0));
        for i in 1..=50 {
            assert_eq!(b.allow(t0 + Duration::from_millis(i)), None);
        }
        assert_eq!(b.allow(t0 + Duration::from_millis(100)), Some(50));
        assert_eq!(b.allow(t0 + Duration::from_millis(150)), None);
    }
}
