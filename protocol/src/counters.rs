//! Why a message was rejected, and the per-robot counters of accepted and rejected messages.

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
    /// Sequence number did not move forward.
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
            DecodeError::Malformed { .. } => RejectReason::Malformed,
        }
    }
}

impl From<&ValidationError> for RejectReason {
    fn from(e: &ValidationError) -> Self {
        match e {
            ValidationError::NonFinite { .. } => RejectReason::NonFinite,
            ValidationError::OutOfRange { .. } => RejectReason::OutOfRange,
            ValidationError::SequenceNotForward { .. } => RejectReason::StaleSequence,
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
            RejectReason::StaleSequence => &mut self.stale_sequence,
        };
        *c = c.saturating_add(1);
    }

    /// Total of all rejection counters.
    pub fn rejected_total(&self) -> u64 {
        self.truncated
            + self.oversize
            + self.bad_magic
            + self.bad_version
            + self.wrong_kind
            + self.malformed
            + self.non_finite
            + self.out_of_range
            + self.stale_sequence
    }
}
