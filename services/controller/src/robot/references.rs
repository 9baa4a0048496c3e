//! How the robot's loop takes a reference: validated, checked against the robot's clock and
//! the reference stream's sequence window, and stored in time order; a planner re-sending
//! its window is a repeat, a restarted planner a new stream.

use std::time::Instant;

use wmr_protocol::{Accepted, ReferenceSample, ValidationError};

use super::{InputKind, RobotLoop};
use crate::reference::{Behind, TrackRefusal};
use crate::wire;

impl RobotLoop {
    /// Takes a reference: validate (fields, time against the robot's clock, sequence
    /// window), store in time order.
    pub fn on_reference(&mut self, r: &ReferenceSample) {
        let r = *r;
        if let Err(e) = self.limits.check_reference(&r) {
            return self.reject_invalid(InputKind::Reference, &e);
        }
        // Plausible against the robot's clock: further ahead than the lead is refused as from
        // the future, further behind than the same bound as stale (a planner that lags by
        // less, e.g. behind a lockstep simulator faster than real time, is still taken: the
        // track uses the newest reference at or before the robot's time). Before the first
        // sample the clock is unknown: what is then held beyond the lead of the first
        // sample's time is dropped with it.
        let robot_t = self.last_sample.map_or(0, |s| s.t_ns);
        let ahead = r.t_ns.saturating_sub(robot_t);
        if self.last_sample.is_some() && ahead > self.reference_max_lead_ns {
            let e = ValidationError::FromTheFuture {
                field: "t_ns",
                t_ns: r.t_ns,
                ahead_ns: ahead,
                max_ns: self.reference_max_lead_ns,
            };
            return self.reject_invalid(InputKind::Reference, &e);
        }
        let behind = robot_t.saturating_sub(r.t_ns);
        if behind > self.reference_max_lead_ns {
            let e = ValidationError::Stale {
                what: "reference",
                age_ns: behind,
                max_ns: self.reference_max_lead_ns,
            };
            return self.reject_invalid(InputKind::Reference, &e);
        }
        // A planner restarted while the base kept running shows up as a stale reference.
        let stale = self
            .last_sample
            .and_then(|s| self.reference.at(s.t_ns))
            .is_some_and(|h| h.stale);
        // A reference from behind the stream that the track holds bit-identically, or has
        // already passed, is a repeat (a planner re-sending its window after its link to the
        // controller flapped): taken again without change, like a repeated sensor sample, and
        // kept out of the guard's resynchronisation run so a repeat cannot restart the stream.
        // Not when a restart is expected: then a planner starting again is what comes.
        let restart = self.reference_restart_allowed || stale;
        let behind = self
            .reference_seq
            .last()
            .is_some_and(|(last_seq, _)| r.seq <= last_seq);
        if behind && !restart && self.reference.behind(r.seq, &wire::reference(&r)) != Behind::Other
        {
            self.counters.reference_accepted += 1;
            return;
        }
        let accepted = match self.reference_seq.check(r.seq, r.t_ns, restart) {
            Ok(a) => a,
            Err(e) => return self.reject_invalid(InputKind::Reference, &e),
        };
        if accepted != Accepted::Forward {
            // A new reference stream (a restarted planner, or the genuine one after a forged
            // reference): what the old stream held after this reference's time goes.
            self.reference.drop_after(r.t_ns.saturating_sub(1));
            if self.logs.stream.allow(Instant::now()).is_some() {
                tracing::info!(robot = %self.robot, ?accepted, seq = r.seq, "reference stream restarted");
            }
        }
        if let Err(refusal) = self.reference.push(r.seq, wire::reference(&r)) {
            let detail = match refusal {
                TrackRefusal::NotAfterNewest => "not after the newest reference held",
                TrackRefusal::Full => {
                    "more references ahead of the robot's clock than the track holds"
                }
            };
            let e = ValidationError::Inconsistent {
                field: "t_ns",
                detail,
            };
            return self.reject_invalid(InputKind::Reference, &e);
        }
        self.reference_restart_allowed = false;
        self.counters.reference_accepted += 1;
    }
}
