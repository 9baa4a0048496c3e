//! Why a message was rejected, and the per-robot counters of accepted and rejected messages.
//!
//! Every rejection has exactly one [`RejectReason`] and one counter. A repeated sensor sample
//! (see [`MessageCounters::sensor_duplicate`]) is not a rejection: it is answered again and
//! counted on its own, outside [`MessageCounters::rejected_total`].

use crate::codec::DecodeError;
use crate::messages::MessageCounters;
use crate::validate::ValidationError;

/// One reason to reject an incoming payload; each has its own counter in [`MessageCounters`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RejectReason {
    /// Shorter than the header or the body.
    Truncated,
    /// Trailing bytes, or over the size limit.
    Oversize,
    /// No protocol magic.
    BadMagic,
    /// Another schema version.
    BadVersion,
    /// A kind that does not belong on this key.
    WrongKind,
    /// The body did not decode.
    Malformed,
    /// NaN or infinite field.
    NonFinite,
    /// Field outside its physical range.
    OutOfRange,
    /// A reserved bit set (header flags byte or a bitmask field).
    ReservedBits,
    /// Sequence number or time did not move forward within the stream's window, or the
    /// message is stale (a backlog sample, an old reference).
    StaleSequence,
}

impl RejectReason {
    /// Short name for logs.
    pub fn name(self) -> &'static str {
        match self {
            RejectReason::Truncated => "truncated",
            RejectReason::Oversize => "oversize",
            RejectReason::BadMagic => "bad_magic",
            RejectReason::BadVersion => "bad_version",
            RejectReason::WrongKind => "wrong_kind",
            RejectReason::Malformed => "malformed",
            RejectReason::NonFinite => "non_finite",
            RejectReason::OutOfRange => "out_of_range",
            RejectReason::ReservedBits => "reserved_bits",
            RejectReason::StaleSequence => "stale_sequence",
        }
    }
}

impl From<&DecodeError> for RejectReason {
    fn from(e: &DecodeError) -> Self {
        match e {
            DecodeError::Truncated { .. } => RejectReason::Truncated,
            DecodeError::Oversize { .. } | DecodeError::TrailingBytes { .. } => {
                RejectReason::Oversize
            }
            DecodeError::BadMagic { .. } => RejectReason::BadMagic,
            DecodeError::UnsupportedVersion { .. } => RejectReason::BadVersion,
            DecodeError::UnknownKind { .. } | DecodeError::WrongKind { .. } => {
                RejectReason::WrongKind
            }
            DecodeError::ReservedFlags { .. } => RejectReason::ReservedBits,
            DecodeError::Malformed { .. } => RejectReason::Malformed,
        }
    }
}

impl From<&ValidationError> for RejectReason {
    fn from(e: &ValidationError) -> Self {
        match e {
            ValidationError::NonFinite { .. } => RejectReason::NonFinite,
            ValidationError::OutOfRange { .. } | ValidationError::Inconsistent { .. } => {
                RejectReason::OutOfRange
            }
            ValidationError::ReservedBits { .. } => RejectReason::ReservedBits,
            ValidationError::SequenceOutOfWindow { .. } | ValidationError::Stale { .. } => {
                RejectReason::StaleSequence
            }
            ValidationError::FromTheFuture { .. } => RejectReason::OutOfRange,
        }
    }
}

impl MessageCounters {
    /// Count one rejection.
    pub fn reject(&mut self, reason: RejectReason) {
        let c = match reason {
            RejectReason::Truncated => &mut self.truncated,
            RejectReason::Oversize => &mut self.oversize,
            RejectReason::BadMagic => &mut self.bad_magic,
            RejectReason::BadVersion => &mut self.bad_version,
            RejectReason::WrongKind => &mut self.wrong_kind,
            RejectReason::Malformed => &mut self.malformed,
            RejectReason::NonFinite => &mut self.non_finite,
            RejectReason::OutOfRange => &mut self.out_of_range,
            RejectReason::ReservedBits => &mut self.reserved_bits,
            RejectReason::StaleSequence => &mut self.stale_sequence,
        };
        *c = c.saturating_add(1);
    }

    /// Count one repeated sensor sample (answered again, not a rejection).
    pub fn duplicate(&mut self) {
        self.sensor_duplicate = self.sensor_duplicate.saturating_add(1);
    }

    /// Total of all rejection counters (saturating; duplicates are not rejections).
    pub fn rejected_total(&self) -> u64 {
        [
            self.truncated,
            self.oversize,
            self.bad_magic,
            self.bad_version,
            self.wrong_kind,
            self.malformed,
            self.non_finite,
            self.out_of_range,
            self.reserved_bits,
            self.stale_sequence,
        ]
        .into_iter()
        .fold(0u64, u64::saturating_add)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every reason, once.
    const REASONS: [RejectReason; 10] = [
        RejectReason::Truncated,
        RejectReason::Oversize,
        RejectReason::BadMagic,
        RejectReason::BadVersion,
        RejectReason::WrongKind,
        RejectReason::Malformed,
        RejectReason::NonFinite,
        RejectReason::OutOfRange,
        RejectReason::ReservedBits,
        RejectReason::StaleSequence,
    ];

    #[test]
    fn each_reason_has_its_own_counter_and_duplicates_are_not_rejections() {
        let mut c = MessageCounters::default();
        for (i, r) in REASONS.iter().enumerate() {
            for _ in 0..=i {
                c.reject(*r);
            }
        }
        c.duplicate();
        c.duplicate();
        assert_eq!(c.rejected_total(), (1..=REASONS.len() as u64).sum::<u64>());
        assert_eq!(c.sensor_duplicate, 2);
        assert_eq!((c.truncated, c.reserved_bits, c.stale_sequence), (1, 9, 10));
        let names: std::collections::HashSet<_> = REASONS.iter().map(|r| r.name()).collect();
        assert_eq!(names.len(), REASONS.len());
    }
}
