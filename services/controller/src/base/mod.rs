//! The seam between the service and a kind of base.
//!
//! A kind of base is how one robot's messages look on Zenoh: the wmr wire protocol
//! ([`wire::WireBase`]) or the ROS 2 profile (`crate::ros2::Ros2Base`). Each implements
//! [`Base`]: it names the keys it listens and speaks on, decodes a payload from one of its
//! inputs into what the loop takes ([`Decoded`]: the service's typed samples and references),
//! and encodes what the loop produced ([`Outgoing`]) into its own messages, in buffers it
//! reuses (no allocation per step). The service (`server.rs`) knows no message format: it
//! subscribes to the inputs, hands each payload to its base under the robot's lock, steps the
//! [`crate::robot::RobotLoop`], and puts the bytes every base of the robot encodes
//! ([`Served`]). Nothing is encoded to be decoded again.

pub mod wire;

use std::time::Instant;

use wmr_protocol::{ReferenceSample, RejectReason, SensorSample};

use crate::robot::{InputKind, Outgoing, RobotLoop};

/// One input of a base: the key its messages arrive on.
#[derive(Debug, Clone)]
pub struct InputKey {
    /// Exact Zenoh key (a payload on any other key, a wildcard put, is counted and dropped).
    pub key: String,
    /// Which of the loop's streams its refusals count against.
    pub kind: InputKind,
    /// Passes the robot's reference rate limit before taking the robot's lock (a flood on
    /// it then never delays a control step).
    pub rate_limited: bool,
}

/// One output of a base: the key it publishes on and the publisher's quality of service.
#[derive(Debug, Clone)]
pub struct OutputKey {
    /// Zenoh key.
    pub key: String,
    /// Priority, express, congestion.
    pub qos: wmr_link::Qos,
}

/// What one input payload made: a reference to take, then a sample to step (either, both,
/// or neither: a ROS 2 `Imu` only updates what the next `JointState` joins).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Decoded {
    /// A reference, taken first.
    pub reference: Option<ReferenceSample>,
    /// A sensor sample: one control step.
    pub sample: Option<SensorSample>,
}

/// Why a payload made nothing: counted against the input's stream and logged rate-limited.
#[derive(Debug, Clone, PartialEq)]
pub struct Rejected {
    /// The counter it goes to.
    pub reason: RejectReason,
    /// What was wrong, for the log.
    pub detail: Detail,
}

/// What was wrong with a rejected payload (formatted only when logged).
#[derive(Debug, Clone, PartialEq)]
pub enum Detail {
    /// A wire message that did not decode.
    Wire(wmr_protocol::DecodeError),
    /// A ROS 2 message that did not decode.
    Cdr(wmr_ros2::cdr::CdrError),
    /// A ROS 2 message that decoded but made no sample.
    Assemble(crate::ros2::assemble::AssembleError),
    /// Anything else.
    Text(&'static str),
}

impl std::fmt::Display for Detail {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Detail::Wire(e) => e.fmt(f),
            Detail::Cdr(e) => e.fmt(f),
            Detail::Assemble(e) => e.fmt(f),
            Detail::Text(t) => f.write_str(t),
        }
    }
}

/// Where an encoded message goes: `(output index, payload, attachment)`.
pub type Put<'a> = dyn FnMut(usize, &[u8], Option<&[u8]>) + 'a;

/// Where every base's messages go: `(base index, output index, payload, attachment)`.
pub type PutAll<'a> = dyn FnMut(usize, usize, &[u8], Option<&[u8]>) + 'a;

/// A kind of base (see the module doc).
pub trait Base: Send {
    /// The inputs, in the order [`Base::decode`] numbers them.
    fn inputs(&self) -> Vec<InputKey>;
    /// The outputs, in the order [`Base::encode`] numbers them.
    fn outputs(&self) -> Vec<OutputKey>;
    /// Liveliness tokens to declare while the robot is served (a ROS 2 graph's entities).
    fn liveliness(&self) -> Result<Vec<String>, String> {
        Ok(Vec::new())
    }
    /// Decodes a payload that arrived on input `input`.
    fn decode(&mut self, input: usize, payload: &[u8]) -> Result<Decoded, Rejected>;
    /// Encodes what one event produced into this base's messages, handing each to `put`.
    fn encode(&mut self, out: &Outgoing, put: &mut Put<'_>);
}

/// One served robot without the network: its loop and its bases.
pub struct Served {
    /// The control loop.
    pub lp: RobotLoop,
    /// The kinds of base it is served as (the wire protocol first).
    pub bases: Vec<Box<dyn Base>>,
}

impl Served {
    /// A payload on input `input` of base `base`, received at `now`: decoded, stepped, and
    /// every base's messages handed to `put(base, output, payload, attachment)`.
    pub fn on_payload(
        &mut self,
        base: usize,
        input: usize,
        kind: InputKind,
        payload: &[u8],
        now: Instant,
        put: &mut PutAll<'_>,
    ) {
        if kind == InputKind::Sensors && self.lp.is_stopped() {
            return;
        }
        let decoded = match self.bases[base].decode(input, payload) {
            Ok(d) => d,
            Err(r) => return self.lp.reject(kind, r.reason, &r.detail),
        };
        if let Some(r) = &decoded.reference {
            self.lp.on_reference(r);
        }
        if let Some(s) = &decoded.sample {
            let out = self.lp.on_sensor(s, now);
            self.publish(&out, put);
        }
    }

    /// Every base's messages of `out`, in base order.
    pub fn publish(&mut self, out: &Outgoing, put: &mut PutAll<'_>) {
        if out == &Outgoing::default() {
            return;
        }
        for (b, base) in self.bases.iter_mut().enumerate() {
            base.encode(out, &mut |o, bytes, att| put(b, o, bytes, att));
        }
    }
}
