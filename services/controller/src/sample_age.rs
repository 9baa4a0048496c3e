//! How old a sensor sample is when it arrives, without synchronised clocks: backlog
//! detection.
//!
//! A controller that was frozen (SIGSTOP, a stall of the machine) finds the samples of the
//! whole freeze queued when it resumes; stepping them would send the base a burst of answers
//! to samples up to a second old. The sample's own stamp is on the base's clock, so its age
//! is judged against the *fastest* arrival seen: `offset = arrival − t_ns` over accepted
//! samples, its minimum (allowed to creep up by [`CREEP`] to follow clock drift) being the
//! transport delay of a sample that waited for nothing. A sample whose offset exceeds it by
//! more than `max_age` waited that long somewhere (in a socket buffer while the controller was
//! frozen) and is dropped. Only a sample that continues the stream (stamped after the last
//! accepted one, by less than [`CONTINUES_NS`]) is judged: a base that restarted its clock
//! is a new stream, not a backlog.
//!
//! The rule needs the base's clock to run at wall-clock rate (a real base, a real-time
//! simulator): it is applied only while the plant clock's rate measured over accepted samples
//! is within [`RATE_TOLERANCE`] of 1. A lockstep simulator's clock runs at whatever rate the
//! loop reaches and has at most one sample in flight, so it has no backlog to drop. If
//! samples have been dropped for longer than `2 · max_age` of wall time, *arriving at the
//! base's own pace* (their stamps advancing no faster than twice the wall clock), the
//! estimate re-anchors on the current sample: a base whose clock stood still and runs on. A
//! backlog drains much faster than that (a second of samples in milliseconds), and a stall of
//! this process while draining it restarts the count ([`SampleAge::on_stall`]).

use std::time::{Duration, Instant};

/// How fast the minimum offset may rise to follow a drifting clock [s/s].
pub const CREEP: f64 = 1e-3;
/// The plant clock counts as real-time when its rate is within this of 1 (a real base's
/// clock is within 1e-4, plus the arrival jitter over the span; a lockstep simulator's rate
/// wanders far more than this, and when it happens to average 1, the retransmission rule
/// keeps it from being judged twice).
pub const RATE_TOLERANCE: f64 = 0.05;
/// The rate is measured over accepted samples at least this far apart [s, wall] (10 ms of
/// arrival jitter is then 1 % of it).
const RATE_SPAN_S: f64 = 1.0;
/// A sample continues the stream when stamped this little after the last accepted one [ns].
pub const CONTINUES_NS: u64 = 1_000_000_000;

/// What [`SampleAge::judge`] decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Age {
    /// Fresh enough (or not judged: no rate yet, or not a real-time clock).
    Fresh,
    /// The sample dropped last, sent again: a base waiting for its answer (take it; the drop
    /// before was not a backlog).
    Retransmitted,
    /// Waited this long beyond the fastest arrival [s]: drop it.
    Stale(f64),
}

/// Backlog detector of one sensor stream.
#[derive(Debug, Clone)]
pub struct SampleAge {
    max_age_s: f64,
    epoch: Instant,
    /// Minimum `arrival − t_ns` [s] and when it was set.
    anchor: Option<(f64, Instant)>,
    /// (t_ns, arrival) of the sample the rate is measured from.
    rate_base: Option<(u64, Instant)>,
    rate: Option<f64>,
    /// When the current run of drops began, and the first dropped stamp.
    dropping_since: Option<(Instant, u64)>,
    last_t_ns: Option<u64>,
    /// The stamp of the last sample dropped.
    last_dropped: Option<u64>,
}

impl SampleAge {
    /// A detector dropping samples older than `max_age_s`; 0 disables it.
    pub fn new(max_age_s: f64) -> Self {
        SampleAge {
            max_age_s,
            epoch: Instant::now(),
            anchor: None,
            rate_base: None,
            rate: None,
            dropping_since: None,
            last_t_ns: None,
            last_dropped: None,
        }
    }

    /// The plant clock's rate against the wall clock, once measured [1].
    pub fn rate(&self) -> Option<f64> {
        self.rate
    }

    /// Judges a sample stamped `t_ns` that arrived at `now`; does not learn from it (call
    /// [`SampleAge::accepted`] for a sample that was stepped).
    pub fn judge(&mut self, t_ns: u64, now: Instant) -> Age {
        let (Some((anchor, at)), Some(rate)) = (self.anchor, self.rate) else {
            return Age::Fresh;
        };
        if self.max_age_s <= 0.0 || (rate - 1.0).abs() > RATE_TOLERANCE {
            return Age::Fresh;
        }
        let continues = self
            .last_t_ns
            .is_some_and(|last| t_ns > last && t_ns - last <= CONTINUES_NS);
        if !continues {
            return Age::Fresh;
        }
        if self.last_dropped == Some(t_ns) {
            // The same sample again: a base that waits for its answer and retransmits (a
            // lockstep simulator), not a queue. A backlog holds each sample once.
            self.forget();
            return Age::Retransmitted;
        }
        let offset = self.offset(t_ns, now);
        let floor = anchor + CREEP * now.saturating_duration_since(at).as_secs_f64();
        let age = offset - floor;
        if age <= self.max_age_s {
            self.dropping_since = None;
            return Age::Fresh;
        }
        let (since, t0) = *self.dropping_since.get_or_insert((now, t_ns));
        let wall = now.saturating_duration_since(since);
        let at_base_pace = (t_ns.saturating_sub(t0) as f64) * 1e-9 <= 2.0 * wall.as_secs_f64();
        if wall > Duration::from_secs_f64(2.0 * self.max_age_s) && at_base_pace {
            // Dropping for this long: the base's clock stepped, not a backlog.
            self.forget();
            return Age::Fresh;
        }
        self.last_dropped = Some(t_ns);
        Age::Stale(age)
    }

    /// Starts the estimate afresh (re-anchors on the next sample).
    fn forget(&mut self) {
        self.anchor = None;
        self.rate = None;
        self.rate_base = None;
        self.dropping_since = None;
        self.last_dropped = None;
    }

    /// This process was frozen or starved: a run of drops starts counting afresh (the time
    /// it stood still says nothing about the base's clock).
    pub fn on_stall(&mut self) {
        self.dropping_since = None;
    }

    /// Learns from a sample stamped `t_ns`, arrived at `now`, that was accepted.
    pub fn accepted(&mut self, t_ns: u64, now: Instant) {
        self.dropping_since = None;
        self.last_t_ns = Some(t_ns);
        let offset = self.offset(t_ns, now);
        let floor = self
            .anchor
            .map(|(a, at)| a + CREEP * now.saturating_duration_since(at).as_secs_f64());
        if floor.is_none_or(|f| offset < f) {
            self.anchor = Some((offset, now));
        }
        match self.rate_base {
            Some((t0, w0)) if t_ns > t0 => {
                let wall = now.saturating_duration_since(w0).as_secs_f64();
                if wall >= RATE_SPAN_S {
                    self.rate = Some((t_ns - t0) as f64 * 1e-9 / wall);
                    self.rate_base = Some((t_ns, now));
                }
            }
            // First sample, or the clock went back (a restarted base): measure afresh.
            _ => {
                self.rate_base = Some((t_ns, now));
                self.rate = None;
                self.anchor = Some((offset, now));
            }
        }
    }

    fn offset(&self, t_ns: u64, now: Instant) -> f64 {
        now.saturating_duration_since(self.epoch).as_secs_f64() - t_ns as f64 * 1e-9
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    /// A real-time base at 1 kHz for `n` samples from sample `k0`, arriving 100 µs after
    /// their stamps (plus `late` [ms]).
    fn feed(a: &mut SampleAge, t0: Instant, k0: u64, n: u64) {
        for k in k0..k0 + n {
            let now = t0 + Duration::from_micros(k * 1000 + 100);
            assert_eq!(a.judge(k * MS, now), Age::Fresh, "sample {k}");
            a.accepted(k * MS, now);
        }
    }

    #[test]
    fn a_backlog_after_a_freeze_is_dropped_and_fresh_samples_are_not() {
        let t0 = Instant::now();
        let mut a = SampleAge::new(0.02);
        feed(&mut a, t0, 0, 1500);
        assert!((a.rate().unwrap() - 1.0).abs() < 1e-3);
        // Frozen from sample 1500 to 2500: the queued samples all arrive at 2.5 s.
        let resume = t0 + Duration::from_micros(2_500_100);
        let mut dropped = 0;
        for k in 1500..2500 {
            match a.judge(k * MS, resume + Duration::from_micros(k - 1500)) {
                Age::Stale(age) => {
                    assert!(age > 0.02);
                    dropped += 1;
                }
                Age::Fresh | Age::Retransmitted => a.accepted(k * MS, resume),
            }
        }
        assert!(
            dropped >= 975,
            "{dropped} of the 1000 queued samples dropped"
        );
        feed(&mut a, t0, 2500, 100);
    }

    #[test]
    fn a_second_stall_while_draining_the_backlog_lets_none_of_it_through() {
        let t0 = Instant::now();
        let mut a = SampleAge::new(0.02);
        feed(&mut a, t0, 0, 1500);
        let resume = t0 + Duration::from_micros(2_500_100);
        let mut answered = 0;
        for k in 1500..2500u64 {
            // Half-way through the drain, stalled for 60 ms.
            let stall = if k >= 2000 { 60_000 } else { 0 };
            if k == 2000 {
                a.on_stall();
            }
            let now = resume + Duration::from_micros((k - 1500) * 2 + stall);
            if a.judge(k * MS, now) == Age::Fresh {
                answered += 1;
                a.accepted(k * MS, now);
            }
        }
        assert!(answered <= 30, "{answered} backlog samples answered");
    }

    #[test]
    fn a_lockstep_clock_is_never_judged() {
        let t0 = Instant::now();
        let mut a = SampleAge::new(0.02);
        // 5 plant seconds per wall second, then a 300 ms stall of the plant.
        for k in 0..2000u64 {
            let stall = if k >= 1000 { 300_000 } else { 0 };
            let now = t0 + Duration::from_micros(k * 200 + stall);
            assert_eq!(a.judge(k * MS, now), Age::Fresh, "sample {k}");
            a.accepted(k * MS, now);
        }
    }

    #[test]
    fn a_base_clock_that_stood_still_is_re_anchored() {
        let t0 = Instant::now();
        let mut a = SampleAge::new(0.01);
        feed(&mut a, t0, 0, 1500);
        // The base's clock stood still for a second (its own stall) and runs on from where it
        // was: its samples look a second old; dropped for 2·max_age, then taken.
        let mut fresh_at = None;
        for j in 0..100u64 {
            let now = t0 + Duration::from_micros(2_500_100 + j * 1000);
            if a.judge((1500 + j) * MS, now) == Age::Fresh {
                fresh_at = Some(j);
                break;
            }
        }
        let j = fresh_at.expect("re-anchored");
        assert!((20..=22).contains(&j), "re-anchored after {j} ms");
    }

    #[test]
    fn a_base_that_restarted_its_clock_is_not_a_backlog() {
        let t0 = Instant::now();
        let mut a = SampleAge::new(0.02);
        feed(&mut a, t0, 1000, 1500);
        // Two seconds later a new base starts from 0.
        let now = t0 + Duration::from_secs(5);
        assert_eq!(a.judge(0, now), Age::Fresh);
        a.accepted(0, now);
        assert_eq!(a.judge(MS, now + Duration::from_millis(1)), Age::Fresh);
    }

    #[test]
    fn a_retransmitted_sample_is_a_waiting_base_not_a_backlog() {
        let t0 = Instant::now();
        let mut a = SampleAge::new(0.02);
        feed(&mut a, t0, 0, 1500);
        let late = t0 + Duration::from_millis(1600);
        assert!(matches!(a.judge(1500 * MS, late), Age::Stale(_)));
        let again = late + Duration::from_millis(20);
        assert_eq!(
            a.judge(1500 * MS, again),
            Age::Retransmitted,
            "the retransmission"
        );
    }

    #[test]
    fn zero_disables() {
        let t0 = Instant::now();
        let mut a = SampleAge::new(0.0);
        feed(&mut a, t0, 0, 1500);
        assert_eq!(a.judge(0, t0 + Duration::from_secs(5)), Age::Fresh);
    }
}
