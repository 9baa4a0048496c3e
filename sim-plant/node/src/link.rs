//! The plant's side of the protocol: exactly what a real base declares.
//!
//! Publishes `sensors` (and, being a simulator, `truth`); receives `torque` in a subscriber
//! callback that checks the key (the robot's own, not a wildcard put) and the sender (the
//! bound controller's id attached: `binding.rs`), decodes, validates (`Limits::check_command`:
//! finite, within what any actuator of this class could mean, stop kinds at zero torque),
//! stamps the arrival time and queues it to the stepping loop. A command that fails is
//! counted and dropped, never applied.
//!
//! A velocity base (`[plant.base] kind = "velocity"`) subscribes to `wheel_speed` instead of
//! `torque` and checks each `WheelSpeedCommand` with `Limits::check_wheel_speed_command`; the
//! stepping loops see it as an [`Arrival`] like a torque command, its set-points ω_d [rad/s]
//! in the `tau_l` / `tau_r` slots (seq, t_ns, mode and kind unchanged), which
//! `Simulation::apply_command` hands to the base's wheel-speed loop.
//!
//! Several robots may share one process and one session (a lockstep fleet, `lockstep.rs`):
//! each robot's link queues its commands, tagged with the robot's index, into one channel
//! ([`commands`]), so one loop waits on all of them at once.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use wmr_link::{publisher, LinkError, Stream};
use wmr_protocol::{decode, encode_into, keys, Limits, TorqueCommand, WheelSpeedCommand};
use wmr_protocol::{PlantTruth, SensorSample};
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::sample::SampleKind;
use zenoh::{Session, Wait};

use crate::binding::Binding;

/// A torque command as it arrived.
#[derive(Debug, Clone, Copy)]
pub struct Arrival {
    /// Index of the robot whose link received it ([`CommandSink::robot`]).
    pub robot: usize,
    /// The decoded, validated command: a torque base's torques [N·m], or a velocity base's
    /// wheel-speed set-points ω_d [rad/s] in `tau_l` / `tau_r` (module doc).
    pub cmd: TorqueCommand,
    /// When its callback ran.
    pub at: Instant,
}

/// Where a link queues the commands it accepted: the robot's index and the shared channel.
#[derive(Debug, Clone)]
pub struct CommandSink {
    /// The robot's index in its process (0 for a single robot).
    pub robot: usize,
    tx: Sender<Arrival>,
}

impl CommandSink {
    /// The sink of robot `robot` into `tx`.
    pub fn new(robot: usize, tx: Sender<Arrival>) -> Self {
        CommandSink { robot, tx }
    }
}

/// A channel for the commands of one or more links: the sending side is cloned into each
/// robot's [`CommandSink`], the stepping loop receives all of them in arrival order.
pub fn commands() -> (Sender<Arrival>, Receiver<Arrival>) {
    mpsc::channel()
}

/// The plant's Zenoh endpoints for one robot.
pub struct PlantLink {
    session: Session,
    robot: String,
    sensors: Publisher<'static>,
    truth: Option<Publisher<'static>>,
    /// Commands that failed decoding or validation.
    pub rejected: Arc<AtomicU64>,
    /// Commands not from the bound controller, or put on another key (a wildcard).
    pub foreign: Arc<AtomicU64>,
    /// The controller commands are taken from.
    pub binding: Arc<Mutex<Binding>>,
    buf: Vec<u8>,
    _subs: Vec<Subscriber<()>>,
    _tokens: Subscriber<()>,
}

impl PlantLink {
    /// Declares the plant's publishers and the command subscriber for `robot` (`torque`, or
    /// `wheel_speed` when `wheel_speeds`: a velocity base); accepted commands go to `sink`;
    /// `truth` adds the simulator-only truth stream.
    pub async fn declare(
        session: &Session,
        robot: &str,
        truth: bool,
        wheel_speeds: bool,
        sink: CommandSink,
    ) -> Result<PlantLink, LinkError> {
        let zerr = |e: zenoh::Error| LinkError::Open(e.to_string());
        let CommandSink {
            robot: index,
            tx: ttx,
        } = sink;
        let rejected = Arc::new(AtomicU64::new(0));
        let rej = rejected.clone();
        let foreign = Arc::new(AtomicU64::new(0));
        let fgn = foreign.clone();
        let binding = Arc::new(Mutex::new(Binding::default()));
        let bnd = binding.clone();
        let limits = Limits::default();
        let torque_key = if wheel_speeds {
            keys::wheel_speed(robot)
        } else {
            keys::torque(robot)
        };
        let sub_key = torque_key.clone();
        let tokens = session
            .liveliness()
            .declare_subscriber(keys::controllers_alive(robot))
            .history(true)
            .callback(move |s| {
                let Some(id) = keys::controller_id_of(s.key_expr().as_str()) else {
                    return;
                };
                let mut b = bnd.lock().unwrap_or_else(|p| p.into_inner());
                match s.kind() {
                    SampleKind::Put => b.appeared(id),
                    SampleKind::Delete => b.vanished(id),
                }
            })
            .await
            .map_err(zerr)?;
        let bnd = binding.clone();
        let torque_sub = session
            .declare_subscriber(sub_key)
            .callback(move |s| {
                let at = Instant::now();
                let attachment = s.attachment().map(|a| a.to_bytes());
                let ours = s.key_expr().as_str() == torque_key
                    && bnd
                        .lock()
                        .unwrap_or_else(|p| p.into_inner())
                        .admits(attachment.as_deref());
                if !ours {
                    let n = fgn.fetch_add(1, Ordering::Relaxed) + 1;
                    if n <= 10 || n % 1000 == 0 {
                        tracing::warn!(
                            foreign = n,
                            key = s.key_expr().as_str(),
                            "torque command ignored: not from the bound controller on this robot's key"
                        );
                    }
                    return;
                }
                let bytes = s.payload().to_bytes();
                let checked = if wheel_speeds {
                    decode::<WheelSpeedCommand>(&bytes)
                        .map_err(|e| e.to_string())
                        .and_then(|c| {
                            limits
                                .check_wheel_speed_command(&c)
                                .map(|()| TorqueCommand {
                                    seq: c.seq,
                                    t_ns: c.t_ns,
                                    tau_l: c.omega_d_l,
                                    tau_r: c.omega_d_r,
                                    saturated: 0,
                                    mode: c.mode,
                                    kind: c.kind,
                                })
                                .map_err(|e| e.to_string())
                        })
                } else {
                    decode::<TorqueCommand>(&bytes)
                        .map_err(|e| e.to_string())
                        .and_then(|cmd| {
                            limits
                                .check_command(&cmd)
                                .map(|()| cmd)
                                .map_err(|e| e.to_string())
                        })
                };
                match checked {
                    Ok(cmd) => {
                        let _ = ttx.send(Arrival {
                            robot: index,
                            cmd,
                            at,
                        });
                    }
                    Err(e) => {
                        let n = rej.fetch_add(1, Ordering::Relaxed) + 1;
                        // Rate-limited: the first ones, then every 1000th.
                        if n <= 10 || n % 1000 == 0 {
                            tracing::warn!(rejected = n, "torque command rejected: {e}");
                        }
                    }
                }
            })
            .await
            .map_err(zerr)?;
        let truth = if truth {
            Some(publisher(session, Stream::Truth, robot).await?)
        } else {
            None
        };
        Ok(PlantLink {
            session: session.clone(),
            robot: robot.to_string(),
            sensors: publisher(session, Stream::Sensors, robot).await?,
            truth,
            rejected,
            foreign,
            binding,
            buf: Vec::with_capacity(128),
            _subs: vec![torque_sub],
            _tokens: tokens,
        })
    }

    /// Publishes one period's sensor sample, then its truth; returns the instant just before
    /// the sample's put (where the round trip starts).
    pub fn publish_step(&mut self, s: &SensorSample, t: &PlantTruth) -> Instant {
        let sent = self.publish_sample(s);
        if let Some(p) = &self.truth {
            encode_into(t, &mut self.buf);
            let _ = p.put(&self.buf[..]).wait();
        }
        sent
    }

    /// Publishes (or re-publishes) a sensor sample; returns the instant just before the put.
    pub fn publish_sample(&mut self, s: &SensorSample) -> Instant {
        encode_into(s, &mut self.buf);
        let sent = Instant::now();
        let _ = self.sensors.put(&self.buf[..]).wait();
        sent
    }

    /// Waits until the plant is bound to a controller (its liveliness token seen).
    pub async fn wait_for_controller(&self, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if self.bound_controller().is_some() {
                return true;
            }
            if let Ok(replies) = self
                .session
                .liveliness()
                .get(keys::controllers_alive(&self.robot))
                .timeout(Duration::from_millis(500))
                .await
            {
                while let Ok(reply) = replies.recv_async().await {
                    if let Ok(s) = reply.result() {
                        if let Some(id) = keys::controller_id_of(s.key_expr().as_str()) {
                            self.binding
                                .lock()
                                .unwrap_or_else(|p| p.into_inner())
                                .appeared(id);
                        }
                    }
                }
            }
            if self.bound_controller().is_some() {
                return true;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        false
    }

    /// The id of the controller whose commands are applied.
    pub fn bound_controller(&self) -> Option<String> {
        self.binding
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .bound()
            .map(str::to_string)
    }
}
