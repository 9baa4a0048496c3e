//! The ROS 2 profile on Zenoh: subscribers on the robot's ROS 2 topics, publishers of the
//! command array, the slip estimate and the corrected odometry, in either key format
//! (`rmw_zenoh` with its attachment, or `zenoh-bridge-ros2dds`).
//!
//! The ROS 2 inputs are turned into the service's own messages and stepped through the same
//! path as a native base's (`server::Robot`: the same validation, sequence guard, rate limits,
//! watchdog and answers), so a ROS 2 robot is served exactly like any other. A `JointState`
//! is a control step: first the reference at its stamp (integrated from `cmd_vel`), then the
//! sample; the command array goes out on the thread that received it. A payload that does not
//! decode is counted and logged (rate-limited), never applied.

use std::sync::atomic::{AtomicI64, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use wmr_model::measured;
use wmr_protocol::{
    decode, encode_into, ControllerStatus, SensorSample, SlipEstimate, TorqueCommand,
    WheelSpeedCommand,
};
use wmr_ros2::keys::{
    bridge_topic_key, rmw_zenoh_key, rmw_zenoh_topic_key, EntityKind, LivelinessEntity,
    LivelinessTopic, RmwAttachment, QOS_ALL_DEFAULT,
};
use wmr_ros2::msgs::{
    DiagnosticArray, Float64MultiArray, Imu, JointState, Odometry, RosMessage, TwistStamped,
};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::{Session, Wait};

use super::assemble::{self, SampleAssembler, SlipOdometry, TwistReference};
use super::settings::{CommandInterface, KeyFormat, Ros2Settings};
use crate::log_budget::LogBudget;
use crate::robot::Outgoing;
use crate::server::Robot;

/// The Zenoh key of a ROS 2 topic of type `M` in the configured format.
pub fn topic_key<M: RosMessage>(s: &Ros2Settings, topic: &str) -> Result<String, String> {
    let name = s.resolve(topic);
    match s.key_format {
        KeyFormat::RmwZenoh => rmw_zenoh_key::<M>(s.domain_id, &name),
        KeyFormat::RmwZenohHumble => rmw_zenoh_topic_key(
            s.domain_id,
            &name,
            M::TYPE_NAME,
            wmr_ros2::keys::TYPE_HASH_NOT_SUPPORTED,
        ),
        KeyFormat::Bridge => bridge_topic_key(&s.bridge_namespace, &name),
    }
    .map_err(|e| format!("ros2 topic {name}: {e}"))
}

/// One ROS 2 publisher: its key format's attachment (rmw_zenoh) and sequence number.
struct RosPublisher {
    publisher: Publisher<'static>,
    rmw: bool,
    gid: [u8; 16],
    seq: AtomicI64,
}

impl RosPublisher {
    async fn declare<M: RosMessage>(
        session: &Session,
        s: &Ros2Settings,
        topic: &str,
        entity: u8,
        realtime: bool,
    ) -> Result<Self, String> {
        let key = topic_key::<M>(s, topic)?;
        let (priority, congestion) = if realtime {
            (Priority::RealTime, CongestionControl::Drop)
        } else {
            (Priority::Data, CongestionControl::Drop)
        };
        let publisher = session
            .declare_publisher(key)
            .priority(priority)
            .express(realtime)
            .congestion_control(congestion)
            .await
            .map_err(|e| e.to_string())?;
        // A publisher GID unique per session and publisher: the session id with the
        // publisher's number in its last byte.
        let mut gid = session.zid().to_le_bytes();
        gid[15] ^= entity;
        Ok(RosPublisher {
            publisher,
            rmw: s.key_format.is_rmw_zenoh(),
            gid,
            seq: AtomicI64::new(0),
        })
    }

    fn put(&self, payload: Vec<u8>) {
        let put = self.publisher.put(payload);
        let res = if self.rmw {
            let stamp = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos() as i64);
            let a = RmwAttachment {
                sequence_number: self.seq.fetch_add(1, Ordering::Relaxed) + 1,
                source_timestamp: stamp,
                source_gid: self.gid,
            };
            put.attachment(a.encode().to_vec()).wait()
        } else {
            put.wait()
        };
        if let Err(e) = res {
            tracing::warn!(key = %self.publisher.key_expr(), "ros2 put failed: {e}");
        }
    }
}

/// What the outputs need to know of the sample being stepped.
#[derive(Debug, Clone, Copy)]
struct Stepped {
    t_ns: u64,
    omega: [f64; 2],
    pose: (f64, f64, f64),
}

/// The ROS 2 outputs of one robot.
pub struct RosOutputs {
    robot: String,
    interface: CommandInterface,
    command: RosPublisher,
    diagnostics: RosPublisher,
    slip: RosPublisher,
    odom: RosPublisher,
    state: Mutex<(Option<Stepped>, SlipOdometry)>,
    odom_frame: String,
    base_frame: String,
}

impl RosOutputs {
    /// Declares the publishers of the profile `s` for a robot with wheel radius `r` [m] and
    /// half track `b` [m] (the slip-corrected odometry).
    pub async fn declare(
        session: &Session,
        s: &Ros2Settings,
        r: f64,
        b: f64,
    ) -> Result<Arc<Self>, String> {
        Ok(Arc::new(RosOutputs {
            robot: s.robot.clone(),
            interface: s.command_interface,
            diagnostics: RosPublisher::declare::<DiagnosticArray>(
                session,
                s,
                &s.diagnostics_topic,
                4,
                false,
            )
            .await?,
            command: RosPublisher::declare::<Float64MultiArray>(
                session,
                s,
                &s.command_topic,
                1,
                true,
            )
            .await?,
            slip: RosPublisher::declare::<Float64MultiArray>(session, s, &s.slip_topic, 2, false)
                .await?,
            odom: RosPublisher::declare::<Odometry>(session, s, &s.corrected_odom_topic, 3, false)
                .await?,
            state: Mutex::new((None, SlipOdometry::new(r, b))),
            odom_frame: s.odom_frame.clone(),
            base_frame: s.base_frame.clone(),
        }))
    }

    fn note(&self, s: &SensorSample) {
        let mut st = self.state.lock().unwrap_or_else(|p| p.into_inner());
        st.0 = Some(Stepped {
            t_ns: s.t_ns,
            omega: [s.omega_l, s.omega_r],
            pose: (s.x, s.y, s.theta),
        });
    }

    /// Publishes what the robot's loop produced: the command array (every command, stops
    /// included: a stop is zeros), the status as diagnostics, the slip estimate and the
    /// odometry corrected with it.
    pub fn publish(&self, out: &Outgoing<'_>) {
        // The loop's command: a torque command, or in velocity mode a wheel-speed command
        // (the configuration makes the interface the controller's mode).
        let array = out.torque.and_then(|b| match self.interface {
            CommandInterface::Effort => decode::<TorqueCommand>(b)
                .ok()
                .map(|c| assemble::command(&c)),
            CommandInterface::Velocity => decode::<WheelSpeedCommand>(b)
                .ok()
                .map(|c| assemble::wheel_speeds(&c)),
        });
        if let Some(a) = array {
            self.command.put(a.to_cdr());
        }
        if let Some(st) = out.status.and_then(|b| decode::<ControllerStatus>(b).ok()) {
            self.diagnostics
                .put(assemble::diagnostics(&self.robot, &st).to_cdr());
        }
        let Some(est) = out.slip.and_then(|b| decode::<SlipEstimate>(b).ok()) else {
            return;
        };
        self.slip.put(assemble::slip(&est).to_cdr());
        let mut st = self.state.lock().unwrap_or_else(|p| p.into_inner());
        let Some(stepped) = st.0.filter(|s| s.t_ns == est.t_ns) else {
            return;
        };
        let odo = st.1.step(
            stepped.t_ns,
            stepped.omega,
            [est.i_hat_l, est.i_hat_r],
            stepped.pose,
        );
        drop(st);
        self.odom.put(
            assemble::odometry(stepped.t_ns, odo, &self.odom_frame, &self.base_frame).to_cdr(),
        );
    }
}

/// Inputs of one robot: the assembler and the reference integrator.
struct Inputs {
    assembler: SampleAssembler,
    reference: TwistReference,
}

/// Decode failures and refused inputs on the ROS 2 topics.
struct Rejections {
    count: AtomicU64,
    log: Mutex<LogBudget>,
}

impl Rejections {
    fn reject(&self, robot: &str, topic: &str, why: &dyn std::fmt::Display) {
        let n = self.count.fetch_add(1, Ordering::Relaxed) + 1;
        let allowed = self
            .log
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .allow(Instant::now());
        if let Some(suppressed) = allowed {
            tracing::warn!(
                robot,
                topic,
                rejected = n,
                suppressed,
                "ros2 input rejected: {why}"
            );
        }
    }
}

/// The name of the node the controller appears as in the ROS graph.
pub const NODE_NAME: &str = "wmr_controller";

/// rmw_zenoh's graph: the liveliness tokens of the controller's node and of each of its
/// publishers and subscriptions (`@ros2_lv/...`), so that `ros2 node list`, `ros2 topic
/// list` and `ros2 topic info` on the robot see them; none for the bridge format (the bridge
/// makes its own DDS entities).
pub async fn declare_graph(
    session: &Session,
    s: &Ros2Settings,
) -> Result<Vec<LivelinessToken>, String> {
    if !s.key_format.is_rmw_zenoh() {
        return Ok(vec![]);
    }
    let zid = session.zid().to_string();
    let namespace = if s.namespace.trim_matches('/').is_empty() {
        "/".to_string()
    } else {
        format!("/{}", s.namespace.trim_matches('/'))
    };
    let entity =
        |id: u64, kind: EntityKind, topic: Option<(&str, &str)>| -> Result<String, String> {
            let topic = match topic {
                None => None,
                Some((name, ty)) => Some(LivelinessTopic {
                    name: s.resolve(name),
                    ros_type: ty.to_string(),
                    type_hash: s
                        .key_format
                        .type_hash(ty)
                        .ok_or_else(|| format!("no type hash for {ty}"))?,
                    qos: QOS_ALL_DEFAULT.to_string(),
                }),
            };
            LivelinessEntity {
                domain_id: s.domain_id,
                zid: zid.clone(),
                node_id: 0,
                entity_id: id,
                kind,
                enclave: "/".into(),
                namespace: namespace.clone(),
                node_name: NODE_NAME.into(),
                topic,
            }
            .key()
            .map_err(|e| e.to_string())
        };
    let multi = Float64MultiArray::TYPE_NAME;
    let keys = [
        entity(0, EntityKind::Node, None)?,
        entity(1, EntityKind::Publisher, Some((&s.command_topic, multi)))?,
        entity(2, EntityKind::Publisher, Some((&s.slip_topic, multi)))?,
        entity(
            3,
            EntityKind::Publisher,
            Some((&s.corrected_odom_topic, Odometry::TYPE_NAME)),
        )?,
        entity(
            4,
            EntityKind::Subscription,
            Some((&s.joint_states_topic, JointState::TYPE_NAME)),
        )?,
        entity(
            5,
            EntityKind::Subscription,
            Some((&s.imu_topic, Imu::TYPE_NAME)),
        )?,
        entity(
            6,
            EntityKind::Subscription,
            Some((&s.odom_topic, Odometry::TYPE_NAME)),
        )?,
        entity(
            7,
            EntityKind::Subscription,
            Some((&s.cmd_vel_topic, TwistStamped::TYPE_NAME)),
        )?,
    ];
    let mut tokens = Vec::with_capacity(keys.len());
    for k in keys {
        tokens.push(
            session
                .liveliness()
                .declare_token(k)
                .await
                .map_err(|e| e.to_string())?,
        );
    }
    Ok(tokens)
}

/// Declares the subscribers of the profile `s` for `robot`, whose outputs are `outputs`.
pub async fn declare_inputs(
    session: &Session,
    s: &Ros2Settings,
    robot: Arc<Robot>,
    outputs: Arc<RosOutputs>,
) -> Result<Vec<Subscriber<()>>, String> {
    let skew_ns = (s.max_input_skew_s * 1e9) as u64;
    let inputs = Arc::new(Mutex::new(Inputs {
        assembler: SampleAssembler::new(&s.left_joint, &s.right_joint, skew_ns),
        reference: TwistReference::new((s.cmd_vel_timeout_s * 1e9) as u64),
    }));
    let rejections = Arc::new(Rejections {
        count: AtomicU64::new(0),
        log: Mutex::new(LogBudget::new(Duration::from_secs(1))),
    });
    let mut subs = Vec::new();

    // One subscriber per topic: exact key only (a wildcard put is not this topic), decoded
    // as its type, handed to `take`.
    async fn subscribe<M: RosMessage + Send + 'static>(
        session: &Session,
        s: &Ros2Settings,
        topic: &str,
        rejections: Arc<Rejections>,
        robot_id: String,
        take: impl Fn(M) -> Result<(), String> + Send + Sync + 'static,
    ) -> Result<Subscriber<()>, String> {
        let key = topic_key::<M>(s, topic)?;
        let name = s.resolve(topic);
        let own = key.clone();
        session
            .declare_subscriber(key)
            .callback(move |sample| {
                if sample.key_expr().as_str() != own {
                    return rejections.reject(&robot_id, &name, &"put on another key");
                }
                match M::from_cdr(&sample.payload().to_bytes()) {
                    Ok(m) => {
                        if let Err(e) = take(m) {
                            rejections.reject(&robot_id, &name, &e);
                        }
                    }
                    Err(e) => rejections.reject(&robot_id, &name, &e),
                }
            })
            .await
            .map_err(|e| e.to_string())
    }

    let id = robot.id().to_string();
    let i = inputs.clone();
    subs.push(
        subscribe::<Imu>(
            session,
            s,
            &s.imu_topic,
            rejections.clone(),
            id.clone(),
            move |m| lock(&i).assembler.on_imu(&m).map_err(|e| e.to_string()),
        )
        .await?,
    );
    let i = inputs.clone();
    subs.push(
        subscribe::<Odometry>(
            session,
            s,
            &s.odom_topic,
            rejections.clone(),
            id.clone(),
            move |m| {
                lock(&i)
                    .assembler
                    .on_odometry(&m)
                    .map_err(|e| e.to_string())
            },
        )
        .await?,
    );
    let i = inputs.clone();
    subs.push(
        subscribe::<TwistStamped>(
            session,
            s,
            &s.cmd_vel_topic,
            rejections.clone(),
            id.clone(),
            move |m| {
                let (v, w) = (m.twist.linear.x, m.twist.angular.z);
                if !(v.is_finite() && w.is_finite()) {
                    return Err(format!("cmd_vel not finite: v {v}, w {w}"));
                }
                let t = u64::try_from(m.header.stamp.as_nanos()).unwrap_or(0);
                lock(&i).reference.on_twist(v, w, t);
                Ok(())
            },
        )
        .await?,
    );
    let i = inputs;
    subs.push(
        subscribe::<JointState>(
            session,
            s,
            &s.joint_states_topic,
            rejections,
            id,
            move |m| {
                let (sample, reference) = {
                    let mut i = lock(&i);
                    let sample = i.assembler.on_joint_state(&m).map_err(|e| e.to_string())?;
                    let pose = (sample.valid & measured::POSITION != 0).then_some((
                        sample.x,
                        sample.y,
                        sample.theta,
                    ));
                    (sample, i.reference.at(sample.t_ns, pose))
                };
                let mut buf = Vec::with_capacity(128);
                if let Some(r) = reference {
                    encode_into(&r, &mut buf);
                    robot.on_reference_payload(&buf);
                }
                outputs.note(&sample);
                encode_into(&sample, &mut buf);
                robot.on_sensor_payload(&buf);
                Ok(())
            },
        )
        .await?,
    );
    Ok(subs)
}

fn lock(i: &Mutex<Inputs>) -> std::sync::MutexGuard<'_, Inputs> {
    i.lock().unwrap_or_else(|p| p.into_inner())
}
