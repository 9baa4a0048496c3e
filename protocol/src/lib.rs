//! Wire protocol of wmr-slip.
//!
//! Everything a plant, a real robot base, a dashboard or the controller needs to talk to each
//! other over Zenoh, and nothing else (no Zenoh dependency here, so a bridge or a test can use
//! it without pulling in a network stack):
//!
//! - [`messages`]: every message as a fixed-layout serde struct, units in the doc comments;
//! - [`keys`]: the key expressions, as functions of a robot id;
//! - [`codec`]: the one place that turns messages into bytes and back (header + bincode 1.3);
//! - [`validate`]: reserved bits, finite numbers, physical ranges, consistent torque commands,
//!   the limits a base checks commands against;
//! - [`stream_guard`]: sequence and time windows that one forged packet cannot defeat;
//! - [`counters`]: accepted / duplicate / rejected message counters, one per reject reason.
//!
//! `protocol/README.md` is the byte-level specification of the same thing.

pub mod codec;
pub mod counters;
pub mod keys;
pub mod messages;
pub mod stream_guard;
pub mod validate;

pub use codec::{decode, encode, encode_into, peek_header, DecodeError, Header, HEADER_LEN};
pub use counters::RejectReason;
pub use messages::*;
pub use stream_guard::{Accepted, StreamGuard, Window};
pub use validate::{Limits, ValidationError};
