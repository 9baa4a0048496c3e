//! The references the controller tracks, indexed by the robot's clock.
//!
//! A planner publishes references ahead of the robot's clock (`wmr-planner` keeps a horizon
//! of them on a fixed grid) or at a lower rate than the control loop, or stops. The track
//! keeps the references not yet passed, in time order, in a bounded buffer; at a sensor sample
//! of time t it uses the newest reference with t_ns ≤ t: unchanged when its time is t (the
//! planner's grid matches the base's samples), else predicted forward along its arc
//! (constant v_r, w_r). Past the staleness time the reference speeds are ramped linearly to
//! zero over the ramp time and the pose follows the same arc, so the robot comes to a smooth
//! stop on the path instead of chasing an extrapolation forever. A sample earlier than every
//! reference has none (the path has not started). Times are on the robot (plant) clock.

use std::collections::VecDeque;
use wmr_model::Reference;

/// Most references held at once: 4 s ahead at 1 kHz (`wmr-planner` keeps 1 s ahead, plus the
/// 20 ms between the statuses it reads the clock from). A planner that runs further ahead has
/// its newest references refused until the robot's clock catches up.
pub const CAPACITY: usize = 4096;

/// Why a reference was not stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrackRefusal {
    /// Its time is not after the newest stored reference's.
    NotAfterNewest,
    /// The buffer holds [`CAPACITY`] references ahead of the robot's clock.
    Full,
}

/// How a reference from behind the stream (its `seq` at or before the newest taken) relates
/// to the track.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Behind {
    /// The track holds this very reference (same `seq`, bit-identical): a planner re-sending
    /// its window, e.g. after its link flapped.
    Held,
    /// Older than the reference in use (lower `seq`, earlier time) and on the held stream's
    /// time grid: the track has passed it and could never use it, whatever it says.
    Passed,
    /// Neither: it contradicts what the track holds (a different planner, or a forgery).
    Other,
}

/// Accepted references, oldest first.
#[derive(Debug, Clone)]
pub struct ReferenceTrack {
    /// `(seq, reference)`, in time (and sequence) order.
    refs: VecDeque<(u64, Reference)>,
    /// Age after which the reference counts as stale [ns].
    stale_ns: u64,
    /// Duration of the speed ramp-down after it went stale [ns].
    ramp_ns: u64,
}

/// The reference to use at one sensor sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldReference {
    /// Reference, predicted to the sample time.
    pub reference: Reference,
    /// Whether the reference used is older than the staleness time.
    pub stale: bool,
}

impl ReferenceTrack {
    /// A track with no reference yet (the buffer is allocated here, once).
    pub fn new(stale_s: f64, ramp_s: f64) -> Self {
        ReferenceTrack {
            refs: VecDeque::with_capacity(CAPACITY),
            stale_ns: (stale_s * 1e9) as u64,
            ramp_ns: (ramp_s * 1e9).max(1.0) as u64,
        }
    }

    /// Stores a newly accepted reference of sequence number `seq` (its time must follow the
    /// newest one's).
    pub fn push(&mut self, seq: u64, r: Reference) -> Result<(), TrackRefusal> {
        if self.refs.back().is_some_and(|b| r.t_ns <= b.1.t_ns) {
            return Err(TrackRefusal::NotAfterNewest);
        }
        if self.refs.len() >= CAPACITY {
            return Err(TrackRefusal::Full);
        }
        self.refs.push_back((seq, r));
        Ok(())
    }

    /// How reference `(seq, r)`, from behind the stream, relates to what the track holds
    /// (a binary search: the track is in sequence order).
    pub fn behind(&self, seq: u64, r: &Reference) -> Behind {
        let Some(&(front_seq, front)) = self.refs.front() else {
            return Behind::Other;
        };
        if seq < front_seq && r.t_ns < front.t_ns {
            // Passed, and on the held stream's own grid (the period from the track's two
            // ends): a re-sent reference, not an arbitrary old one (that is refused as stale).
            let &(back_seq, back) = self.refs.back().expect("non-empty");
            let on_grid = back_seq > front_seq
                && (back.t_ns - front.t_ns) % (back_seq - front_seq) == 0
                && (front_seq - seq)
                    .checked_mul((back.t_ns - front.t_ns) / (back_seq - front_seq))
                    .is_some_and(|dt| dt == front.t_ns - r.t_ns);
            return if on_grid {
                Behind::Passed
            } else {
                Behind::Other
            };
        }
        match self.refs.binary_search_by_key(&seq, |h| h.0) {
            Ok(i) if self.refs[i].1 == *r => Behind::Held,
            _ => Behind::Other,
        }
    }

    /// Forgets every reference (a restarted planner starts a new track).
    pub fn clear(&mut self) {
        self.refs.clear();
    }

    /// Drops every reference later than `t_ns` (the robot's clock went back: those are on
    /// the old clock).
    pub fn drop_after(&mut self, t_ns: u64) {
        while self.refs.back().is_some_and(|r| r.1.t_ns > t_ns) {
            self.refs.pop_back();
        }
    }

    /// Whether any reference is held.
    pub fn has_reference(&self) -> bool {
        !self.refs.is_empty()
    }

    /// Time of the newest reference held [ns].
    pub fn newest_t_ns(&self) -> Option<u64> {
        self.refs.back().map(|r| r.1.t_ns)
    }

    /// Drops every reference that a sample at `t_ns` or later can no longer use (all but the
    /// newest one with time ≤ `t_ns`). Samples move forward, so this is called per sample.
    pub fn advance(&mut self, t_ns: u64) {
        while self.refs.len() >= 2 && self.refs[1].1.t_ns <= t_ns {
            self.refs.pop_front();
        }
    }

    /// The reference to track at sensor time `t_ns` (call [`ReferenceTrack::advance`] first).
    pub fn at(&self, t_ns: u64) -> Option<HeldReference> {
        let r = self.refs.front()?.1;
        if t_ns < r.t_ns {
            return None;
        }
        if t_ns == r.t_ns {
            return Some(HeldReference {
                reference: r,
                stale: false,
            });
        }
        let age = t_ns - r.t_ns;
        let stale = age > self.stale_ns;
        // Effective time along the arc: 1 per second up to the staleness time, then the
        // integral of the linear ramp k(u) = 1 − u/ramp.
        let fresh_s = age.min(self.stale_ns) as f64 * 1e-9;
        let u = (age.saturating_sub(self.stale_ns)).min(self.ramp_ns) as f64 * 1e-9;
        let ramp_s = self.ramp_ns as f64 * 1e-9;
        let tau = fresh_s + u - u * u / (2.0 * ramp_s);
        let k = 1.0 - u / ramp_s;
        let (dx, dy, dtheta) = arc(r.v_r, r.w_r, r.theta_r, tau);
        let ramping = stale && k > 0.0;
        Some(HeldReference {
            reference: Reference {
                t_ns,
                x_r: r.x_r + dx,
                y_r: r.y_r + dy,
                theta_r: r.theta_r + dtheta,
                v_r: r.v_r * k,
                w_r: r.w_r * k,
                v_r_dot: if ramping { -r.v_r / ramp_s } else { 0.0 },
                w_r_dot: if ramping { -r.w_r / ramp_s } else { 0.0 },
            },
            stale,
        })
    }
}

/// Displacement along a unicycle arc of speed `v`, turn rate `w` from heading `theta` for
/// time `tau`: exact for constant speeds.
fn arc(v: f64, w: f64, theta: f64, tau: f64) -> (f64, f64, f64) {
    let dtheta = w * tau;
    if dtheta.abs() < 1e-9 {
        let d = v * tau;
        (d * theta.cos(), d * theta.sin(), dtheta)
    } else {
        let radius = v / w;
        (
            radius * ((theta + dtheta).sin() - theta.sin()),
            -radius * ((theta + dtheta).cos() - theta.cos()),
            dtheta,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle_ref() -> Reference {
        Reference {
            t_ns: 1_000_000_000,
            x_r: 1.0,
            y_r: 0.0,
            theta_r: std::f64::consts::FRAC_PI_2,
            v_r: 1.0,
            w_r: 1.0,
            ..Default::default()
        }
    }

    #[test]
    fn a_fresh_reference_is_used_unchanged() {
        let mut h = ReferenceTrack::new(0.1, 0.5);
        assert!(h.at(0).is_none());
        h.push(1000, circle_ref()).unwrap();
        let r = h.at(1_000_000_000).unwrap();
        assert_eq!(r.reference, circle_ref());
        assert!(!r.stale);
    }

    #[test]
    fn references_ahead_are_used_at_their_own_time() {
        let mut h = ReferenceTrack::new(0.1, 0.5);
        for k in 0..10u64 {
            let r = Reference {
                t_ns: k * 1_000_000,
                x_r: k as f64,
                ..Reference::default()
            };
            h.push(k, r).unwrap();
        }
        assert_eq!(
            h.push(10, Reference::default()),
            Err(TrackRefusal::NotAfterNewest)
        );
        for k in [0u64, 3, 4, 9] {
            h.advance(k * 1_000_000);
            let r = h.at(k * 1_000_000).unwrap();
            assert_eq!(r.reference.x_r, k as f64, "exact reference of sample {k}");
        }
        // Between grid points: the earlier one, predicted (at rest here: unchanged).
        h.advance(9_500_000);
        assert_eq!(h.at(9_500_000).unwrap().reference.x_r, 9.0);
        assert_eq!(h.newest_t_ns(), Some(9_000_000));
    }

    #[test]
    fn a_re_sent_window_is_recognised_and_a_contradiction_is_not() {
        let mut h = ReferenceTrack::new(0.1, 0.5);
        let at = |k: u64| Reference {
            t_ns: k * 1_000_000,
            x_r: k as f64,
            ..Reference::default()
        };
        for k in 10..20 {
            h.push(k, at(k)).unwrap();
        }
        h.advance(at(12).t_ns);
        assert_eq!(
            h.behind(11, &at(11)),
            Behind::Passed,
            "older than the one in use"
        );
        let off_grid = Reference { t_ns: 5, ..at(11) };
        assert_eq!(
            h.behind(11, &off_grid),
            Behind::Other,
            "passed, off the grid"
        );
        assert_eq!(h.behind(12, &at(12)), Behind::Held, "the one in use");
        assert_eq!(h.behind(19, &at(19)), Behind::Held);
        let forged = Reference { x_r: 7.0, ..at(15) };
        assert_eq!(
            h.behind(15, &forged),
            Behind::Other,
            "same seq, other content"
        );
        assert_eq!(h.behind(25, &at(25)), Behind::Other, "not held");
        assert_eq!(
            ReferenceTrack::new(0.1, 0.5).behind(1, &at(1)),
            Behind::Other
        );
    }

    #[test]
    fn a_sample_before_the_first_reference_has_none() {
        let mut h = ReferenceTrack::new(0.1, 0.5);
        h.push(1000, circle_ref()).unwrap();
        h.advance(5);
        assert!(h.at(5).is_none());
        assert!(h.has_reference());
    }

    #[test]
    fn the_buffer_is_bounded() {
        let mut h = ReferenceTrack::new(0.1, 0.5);
        for k in 0..CAPACITY as u64 {
            h.push(
                k,
                Reference {
                    t_ns: k + 1,
                    ..Reference::default()
                },
            )
            .unwrap();
        }
        let over = Reference {
            t_ns: u64::MAX,
            ..Reference::default()
        };
        assert_eq!(h.push(CAPACITY as u64, over), Err(TrackRefusal::Full));
    }

    #[test]
    fn within_the_staleness_time_the_reference_follows_its_arc() {
        let mut h = ReferenceTrack::new(0.1, 0.5);
        h.push(1000, circle_ref()).unwrap();
        // 50 ms later on the unit circle: (cos 0.05, sin 0.05).
        let r = h.at(1_050_000_000).unwrap();
        assert!(!r.stale);
        assert!((r.reference.x_r - 0.05f64.cos()).abs() < 1e-12);
        assert!((r.reference.y_r - 0.05f64.sin()).abs() < 1e-12);
        assert_eq!(r.reference.v_r, 1.0);
    }

    #[test]
    fn a_stale_reference_ramps_to_a_stop_and_stays_there() {
        let mut h = ReferenceTrack::new(0.1, 0.5);
        h.push(1000, circle_ref()).unwrap();
        let mid = h.at(1_000_000_000 + 350_000_000).unwrap();
        assert!(mid.stale);
        assert!((mid.reference.v_r - 0.5).abs() < 1e-9);
        assert!(mid.reference.v_r_dot < 0.0);
        let end = h.at(1_000_000_000 + 600_000_000).unwrap();
        let later = h.at(1_000_000_000 + 9_000_000_000).unwrap();
        assert_eq!(end.reference.v_r, 0.0);
        assert_eq!(later.reference.w_r, 0.0);
        assert_eq!(later.reference.v_r_dot, 0.0);
        // Effective arc time: 0.1 + 0.5 − 0.25/1.0 · 0.5 = 0.35 s.
        assert!((later.reference.x_r - 0.35f64.cos()).abs() < 1e-9);
        assert!((later.reference.y_r - end.reference.y_r).abs() < 1e-12);
    }
}
