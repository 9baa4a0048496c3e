//! The wmr wire protocol as a kind of base (`protocol/README.md`): a `SensorSample` on
//! `wmr/<robot>/sensors` is a control step, a `ReferenceSample` on `wmr/<robot>/reference` a
//! reference; the command goes out on `torque` (or `wheel_speed` in output mode `velocity`),
//! the slip estimate on `slip`, the status on `status`, each with this controller's id as its
//! attachment (a base binds to one controller and ignores any other publisher).

use wmr_link::{qos, Stream};
use wmr_protocol::{decode, encode_into, keys, ReferenceSample, RejectReason, SensorSample};

use super::{Base, Decoded, Detail, InputKey, OutputKey, Put, Rejected};
use crate::robot::{Command, InputKind, Outgoing};

/// Input numbers.
const SENSORS: usize = 0;
/// Output numbers.
const COMMAND: usize = 0;
const SLIP: usize = 1;
const STATUS: usize = 2;

/// One robot's wire protocol, with its encode buffers.
pub struct WireBase {
    robot: String,
    /// This controller's id (its Zenoh session id), attached to every put.
    me: String,
    velocity: bool,
    command: Vec<u8>,
    slip: Vec<u8>,
    status: Vec<u8>,
}

impl WireBase {
    /// The wire protocol of `robot`, served by the controller `me`, commanding wheel speeds
    /// when `velocity`.
    pub fn new(robot: &str, me: &str, velocity: bool) -> Self {
        WireBase {
            robot: robot.to_string(),
            me: me.to_string(),
            velocity,
            command: Vec::with_capacity(64),
            slip: Vec::with_capacity(64),
            status: Vec::with_capacity(256),
        }
    }
}

fn rejected(e: wmr_protocol::DecodeError) -> Rejected {
    Rejected {
        reason: RejectReason::from(&e),
        detail: Detail::Wire(e),
    }
}

impl Base for WireBase {
    fn inputs(&self) -> Vec<InputKey> {
        vec![
            InputKey {
                key: keys::sensors(&self.robot),
                kind: InputKind::Sensors,
                rate_limited: false,
            },
            InputKey {
                key: keys::reference(&self.robot),
                kind: InputKind::Reference,
                rate_limited: true,
            },
        ]
    }

    fn outputs(&self) -> Vec<OutputKey> {
        let command = if self.velocity {
            Stream::WheelSpeed
        } else {
            Stream::Torque
        };
        [command, Stream::Slip, Stream::Status]
            .into_iter()
            .map(|s| OutputKey {
                key: s.key(&self.robot),
                qos: qos(s),
            })
            .collect()
    }

    fn decode(&mut self, input: usize, payload: &[u8]) -> Result<Decoded, Rejected> {
        if input == SENSORS {
            let s: SensorSample = decode(payload).map_err(rejected)?;
            return Ok(Decoded {
                sample: Some(s),
                ..Decoded::default()
            });
        }
        let r: ReferenceSample = decode(payload).map_err(rejected)?;
        Ok(Decoded {
            reference: Some(r),
            ..Decoded::default()
        })
    }

    fn encode(&mut self, out: &Outgoing, put: &mut Put<'_>) {
        let me = Some(self.me.as_bytes());
        match &out.command {
            Some(Command::Torque(c)) => encode_into(c, &mut self.command),
            Some(Command::WheelSpeed(c)) => encode_into(c, &mut self.command),
            None => self.command.clear(),
        }
        if out.command.is_some() {
            put(COMMAND, &self.command, me);
        }
        if let Some(e) = &out.slip {
            encode_into(e, &mut self.slip);
            put(SLIP, &self.slip, me);
        }
        if let Some(st) = &out.status {
            encode_into(st, &mut self.status);
            put(STATUS, &self.status, me);
        }
    }
}

/// One robot served over the wire protocol without a network: payloads in, each output's
/// payload out. What the loop's tests and fuzz targets drive (the bytes a base would see);
/// it dereferences to the [`RobotLoop`] for its counters and mode.
pub struct WireLoop {
    served: super::Served,
}

/// The payloads one event put on the wire, by output.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Encoded {
    /// On `torque` (or `wheel_speed`).
    pub torque: Option<Vec<u8>>,
    /// On `slip`.
    pub slip: Option<Vec<u8>>,
    /// On `status`.
    pub status: Option<Vec<u8>>,
}

impl WireLoop {
    /// The loop of `robot` with the service configuration, on the wire protocol alone.
    pub fn new(
        robot: &str,
        config: &crate::config::ServiceConfig,
    ) -> Result<Self, wmr_control::ConfigError> {
        let velocity = config.controller.mode == wmr_control::OutputMode::Velocity;
        Ok(WireLoop {
            served: super::Served {
                lp: crate::robot::RobotLoop::new(robot, config)?,
                bases: vec![Box::new(WireBase::new(robot, "me", velocity))],
            },
        })
    }

    fn collect(
        &mut self,
        f: impl FnOnce(&mut super::Served, &mut dyn FnMut(usize, usize, &[u8], Option<&[u8]>)),
    ) -> Encoded {
        let mut e = Encoded::default();
        f(&mut self.served, &mut |_, o, bytes, _| {
            let slot = match o {
                COMMAND => &mut e.torque,
                SLIP => &mut e.slip,
                _ => &mut e.status,
            };
            *slot = Some(bytes.to_vec());
        });
        e
    }

    /// A payload on `sensors` at wall time `now`.
    pub fn on_sensor(&mut self, payload: &[u8], now: std::time::Instant) -> Encoded {
        self.collect(|s, put| s.on_payload(0, SENSORS, InputKind::Sensors, payload, now, put))
    }

    /// A payload on `reference` (the transport's rate limit is not applied here).
    pub fn on_reference(&mut self, payload: &[u8]) {
        let now = std::time::Instant::now();
        self.collect(|s, put| s.on_payload(0, 1, InputKind::Reference, payload, now, put));
    }

    /// The watchdog check at `now`.
    pub fn on_tick(&mut self, now: std::time::Instant) -> Encoded {
        self.collect(|s, put| {
            let out = s.lp.on_tick(now);
            s.publish(&out, put)
        })
    }

    /// The final stop.
    pub fn on_shutdown(&mut self) -> Encoded {
        self.collect(|s, put| {
            let out = s.lp.on_shutdown();
            s.publish(&out, put)
        })
    }
}

impl std::ops::Deref for WireLoop {
    type Target = crate::robot::RobotLoop;
    fn deref(&self) -> &Self::Target {
        &self.served.lp
    }
}

impl std::ops::DerefMut for WireLoop {
    fn deref_mut(&mut self) -> &mut Self::Target {
        &mut self.served.lp
    }
}
