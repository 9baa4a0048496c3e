//! Sequence and time sanity of one incoming stream, that a single packet cannot defeat.
//!
//! A receiver keeps the last accepted `(seq, t_ns)` of a stream and accepts a message only
//! when it moves forward *by a plausible amount* ([`Window`]): `seq` by at most
//! `max_seq_step`, `t_ns` forward by at most `max_t_step_ns`. Gaps inside the window are lost
//! messages and allowed.
//!
//! Outside the window a message is not trusted, whatever its numbers: `seq = 2^64 − 1` once
//! would otherwise lock out every later genuine message. Two ways back in:
//!
//! - **silence**: once the stream has been silent for the receiver's watchdog, the next
//!   message starts it afresh (a restarted peer, from sequence 0 or anywhere); a repeat of
//!   the last accepted message is still not a restart;
//! - **resynchronisation**: [`RESYNC_RUN`] messages in a row that are outside the window of
//!   the accepted stream but each inside the window of the one before (a peer that restarted
//!   without the receiver noticing silence, or a genuine stream after one forged packet was
//!   accepted in-window) replace the stream. Any accepted in-window message in between breaks
//!   the run, so a forged packet interleaved with a live stream never resynchronises it.
//!
//! An attacker who can send a coherent stream faster than the genuine one can still take it
//! over: that is what access control is for (`docs/deployment.md`); this guard makes sure
//! one packet, or garbage, cannot.

use crate::validate::ValidationError;

/// Messages in a row, each coherent with the one before, that replace a stream whose window
/// they fall outside.
pub const RESYNC_RUN: u32 = 3;

/// How far a message may move a stream forward.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    /// Largest accepted `seq − last_seq` [1].
    pub max_seq_step: u64,
    /// Largest accepted `t_ns − last_t_ns` [ns]; `t_ns` must also move forward unless
    /// `t_unordered`.
    pub max_t_step_ns: u64,
    /// Accept a `t_ns` equal to or behind the last one, within `max_t_step_ns` either way
    /// (references: their time order is the track's check, against the robot clock).
    pub t_unordered: bool,
}

impl Window {
    /// Whether `(seq, t_ns)` moves the stream at `(last_seq, last_t)` forward inside the
    /// window.
    pub fn admits(&self, last: (u64, u64), seq: u64, t_ns: u64) -> bool {
        let (last_seq, last_t) = last;
        let seq_ok = seq > last_seq && seq - last_seq <= self.max_seq_step;
        let t_ok = if self.t_unordered {
            t_ns.abs_diff(last_t) <= self.max_t_step_ns
        } else {
            t_ns > last_t && t_ns - last_t <= self.max_t_step_ns
        };
        seq_ok && t_ok
    }
}

/// How a message was accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Accepted {
    /// The first message, or one forward inside the window.
    Forward,
    /// A new stream after silence.
    Restart,
    /// A new stream after [`RESYNC_RUN`] coherent messages outside the old one's window.
    Resync,
}

/// The acceptance state of one stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StreamGuard {
    window: Window,
    last: Option<(u64, u64)>,
    /// The run of out-of-window messages so far: its newest `(seq, t_ns)` and length.
    candidate: Option<((u64, u64), u32)>,
}

impl StreamGuard {
    /// A guard that has seen nothing yet.
    pub fn new(window: Window) -> Self {
        StreamGuard {
            window,
            last: None,
            candidate: None,
        }
    }

    /// Last accepted `(seq, t_ns)`.
    pub fn last(&self) -> Option<(u64, u64)> {
        self.last
    }

    /// Forgets the stream: the next message is accepted as its first.
    pub fn reset(&mut self) {
        self.last = None;
        self.candidate = None;
    }

    /// Judges message `(seq, t_ns)`; `silent` says the stream has been silent for the
    /// receiver's watchdog (a restart may begin anywhere). Accepting updates the state.
    pub fn check(
        &mut self,
        seq: u64,
        t_ns: u64,
        silent: bool,
    ) -> Result<Accepted, ValidationError> {
        let Some(last) = self.last else {
            self.accept(seq, t_ns);
            return Ok(Accepted::Forward);
        };
        if self.window.admits(last, seq, t_ns) {
            self.accept(seq, t_ns);
            return Ok(Accepted::Forward);
        }
        let repeat = seq == last.0;
        if silent && !repeat {
            self.accept(seq, t_ns);
            return Ok(Accepted::Restart);
        }
        let run = match self.candidate {
            Some((prev, n)) if self.window.admits(prev, seq, t_ns) => n + 1,
            _ => 1,
        };
        if run >= RESYNC_RUN && !repeat {
            self.accept(seq, t_ns);
            return Ok(Accepted::Resync);
        }
        self.candidate = Some(((seq, t_ns), run));
        Err(ValidationError::SequenceOutOfWindow {
            last_seq: last.0,
            last_t_ns: last.1,
            seq,
            t_ns,
        })
    }

    fn accept(&mut self, seq: u64, t_ns: u64) {
        self.last = Some((seq, t_ns));
        self.candidate = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const W: Window = Window {
        max_seq_step: 100,
        max_t_step_ns: 1_000_000_000,
        t_unordered: false,
    };
    const MS: u64 = 1_000_000;

    fn live(g: &mut StreamGuard, from: u64, to: u64) {
        for k in from..to {
            assert_eq!(g.check(k, k * MS, false), Ok(Accepted::Forward), "seq {k}");
        }
    }

    #[test]
    fn a_forward_stream_with_gaps_is_accepted_and_repeats_or_reordering_are_not() {
        let mut g = StreamGuard::new(W);
        live(&mut g, 0, 10);
        assert!(g.check(12, 12 * MS, false).is_ok(), "two lost");
        assert!(g.check(12, 12 * MS, false).is_err(), "a repeat");
        assert!(g.check(11, 11 * MS, false).is_err(), "reordered");
        assert!(
            g.check(12, 12 * MS, true).is_err(),
            "a repeat is never a restart"
        );
        assert_eq!(g.last(), Some((12, 12 * MS)));
    }

    #[test]
    fn one_far_future_packet_is_refused_and_changes_nothing() {
        let mut g = StreamGuard::new(W);
        live(&mut g, 0, 10);
        assert!(g.check(u64::MAX, u64::MAX, false).is_err());
        assert!(g.check(10 + (1 << 63), 10 * MS, false).is_err(), "seq jump");
        assert!(
            g.check(11, 11 * MS + (1 << 62), false).is_err(),
            "time jump"
        );
        live(&mut g, 10, 20);
    }

    #[test]
    fn a_forged_packet_inside_the_window_costs_at_most_a_resync() {
        let mut g = StreamGuard::new(W);
        live(&mut g, 0, 10);
        // Forged: forward and plausible, so accepted; the genuine stream then falls behind it.
        assert_eq!(g.check(50, 50 * MS, false), Ok(Accepted::Forward));
        assert!(g.check(10, 10 * MS, false).is_err());
        assert!(g.check(11, 11 * MS, false).is_err());
        assert_eq!(g.check(12, 12 * MS, false), Ok(Accepted::Resync));
        live(&mut g, 13, 20);
    }

    #[test]
    fn forged_packets_between_genuine_ones_never_resync() {
        let mut g = StreamGuard::new(W);
        live(&mut g, 0, 10);
        for k in 10..100 {
            let f = (1 << 40) + k;
            assert!(g.check(f, f * MS, false).is_err(), "forged {k}");
            assert_eq!(g.check(k, k * MS, false), Ok(Accepted::Forward));
        }
    }

    #[test]
    fn a_restarted_peer_is_taken_after_silence_at_once_and_without_silence_after_a_run() {
        let mut g = StreamGuard::new(W);
        live(&mut g, 1000, 1010);
        assert_eq!(g.check(0, 0, true), Ok(Accepted::Restart));
        live(&mut g, 1, 10);
        let mut g = StreamGuard::new(W);
        live(&mut g, 1000, 1010);
        assert!(g.check(0, 0, false).is_err());
        assert!(g.check(1, MS, false).is_err());
        assert_eq!(g.check(2, 2 * MS, false), Ok(Accepted::Resync));
    }

    #[test]
    fn references_may_be_unordered_in_time_within_the_window() {
        let w = Window {
            t_unordered: true,
            ..W
        };
        let mut g = StreamGuard::new(w);
        assert!(g.check(1, 5 * MS, false).is_ok());
        assert!(g.check(2, 3 * MS, false).is_ok());
        assert!(g.check(3, u64::MAX, false).is_err());
    }
}
