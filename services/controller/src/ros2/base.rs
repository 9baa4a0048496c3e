//! The ROS 2 profile as a kind of base: `sensor_msgs/JointState` (a control step),
//! `sensor_msgs/Imu`, `nav_msgs/Odometry` and `geometry_msgs/TwistStamped` (`cmd_vel`) in;
//! the command array, the slip estimate, the slip-corrected odometry and the diagnostics out,
//! in either key format (`rmw_zenoh` with its attachment, or `zenoh-bridge-ros2dds`).
//!
//! A `JointState` joined with the newest `Imu` and `Odometry` is the sample, and the
//! reference at its stamp (integrated from `cmd_vel`) comes with it; both go through the same
//! loop as a native base's (the same validation, sequence guard, watchdog and answers), so a
//! ROS 2 robot is served exactly like any other.

use std::time::{SystemTime, UNIX_EPOCH};

use wmr_link::Qos;
use wmr_model::measured;
use wmr_protocol::RejectReason;
use wmr_ros2::keys::RmwAttachment;
use wmr_ros2::msgs::{
    DiagnosticArray, Float64MultiArray, Imu, JointState, Odometry, RosMessage, TwistStamped,
};
use zenoh::qos::{CongestionControl, Priority};

use super::assemble::{self, SampleAssembler, SlipOdometry, TwistReference};
use super::node::{graph_keys, topic_key};
use super::settings::Ros2Settings;
use crate::base::{Base, Decoded, Detail, InputKey, OutputKey, Put, Rejected};
use crate::robot::{Command, InputKind, Outgoing};

/// Input numbers (the order of [`Ros2Base::inputs`]).
const IMU: usize = 0;
const ODOM: usize = 1;
const CMD_VEL: usize = 2;
const JOINT_STATES: usize = 3;
/// Output numbers (the order of [`Ros2Base::outputs`]).
const COMMAND: usize = 0;
const SLIP: usize = 1;
const ODOM_OUT: usize = 2;
const DIAGNOSTICS: usize = 3;

/// One robot's ROS 2 profile: the input joiner, the reference integrator, the slip odometry,
/// each publisher's rmw_zenoh sequence number, and one message of each type it reads or
/// writes, whose storage every payload reuses (no allocation per step).
pub struct Ros2Base {
    settings: Ros2Settings,
    /// The controller's Zenoh session id: the graph's node and the publishers' GIDs.
    zid: String,
    gid: [u8; 16],
    assembler: SampleAssembler,
    reference: TwistReference,
    odometry: SlipOdometry,
    /// rmw_zenoh's per-publisher sequence numbers, by output number.
    seq: [i64; 4],
    inputs: Vec<InputKey>,
    outputs: Vec<OutputKey>,
    msgs: Messages,
}

/// The messages payloads are read into and written from.
#[derive(Default)]
struct Messages {
    joint_state: JointState,
    imu: Imu,
    odom_in: Odometry,
    twist: TwistStamped,
    array: Float64MultiArray,
    odom_out: Odometry,
    diagnostics: DiagnosticArray,
    cdr: Vec<u8>,
}

impl Ros2Base {
    /// The profile `s` for a robot with wheel radius `r` [m] and half track `b` [m] (the
    /// slip-corrected odometry), served by the session `zid` (whose 16 bytes make the
    /// publishers' GIDs).
    pub fn new(
        s: &Ros2Settings,
        r: f64,
        b: f64,
        zid: String,
        zid_bytes: [u8; 16],
    ) -> Result<Self, String> {
        Ok(Ros2Base {
            assembler: SampleAssembler::new(
                &s.left_joint,
                &s.right_joint,
                (s.max_input_skew_s * 1e9) as u64,
            ),
            reference: TwistReference::new((s.cmd_vel_timeout_s * 1e9) as u64),
            odometry: SlipOdometry::new(r, b),
            settings: s.clone(),
            zid,
            gid: zid_bytes,
            seq: [0; 4],
            inputs: input_keys(s)?,
            outputs: output_keys(s)?,
            msgs: Messages {
                // Larger than any message written here (the diagnostics are ~1 KiB at most),
                // so that a longer number's text never grows it mid-run.
                cdr: Vec::with_capacity(4096),
                ..Messages::default()
            },
        })
    }
}

/// rmw_zenoh's attachment of the next message on output `o` (none for the bridge), counting
/// its sequence number.
fn attachment(
    rmw: bool,
    seq: &mut i64,
    gid: [u8; 16],
    o: usize,
) -> Option<[u8; wmr_ros2::keys::RMW_ATTACHMENT_LEN]> {
    if !rmw {
        return None;
    }
    *seq += 1;
    // A publisher GID unique per session and publisher: the session id with the publisher's
    // number (1–4, the graph's entity ids) in its last byte.
    let mut gid = gid;
    gid[15] ^= o as u8 + 1;
    let stamp = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i64);
    Some(
        RmwAttachment {
            sequence_number: *seq,
            source_timestamp: stamp,
            source_gid: gid,
        }
        .encode(),
    )
}

/// Encodes `m` into `cdr` and puts it on output `o`.
fn emit<M: RosMessage>(
    base: &mut (bool, &mut [i64; 4], [u8; 16]),
    cdr: &mut Vec<u8>,
    o: usize,
    m: &M,
    put: &mut Put<'_>,
) {
    let att = attachment(base.0, &mut base.1[o], base.2, o);
    m.to_cdr_into(cdr);
    put(o, cdr, att.as_ref().map(|a| &a[..]));
}

/// Decodes `payload` into `msg`'s storage.
fn into<M: RosMessage>(msg: &mut M, payload: &[u8]) -> Result<(), Rejected> {
    msg.decode_into(payload).map_err(|e| Rejected {
        reason: RejectReason::Malformed,
        detail: Detail::Cdr(e),
    })
}

fn assembled(e: assemble::AssembleError) -> Rejected {
    Rejected {
        reason: RejectReason::Malformed,
        detail: Detail::Assemble(e),
    }
}

const STREAM: Qos = Qos {
    priority: Priority::Data,
    express: false,
    congestion: CongestionControl::Drop,
};

/// The inputs, by input number.
fn input_keys(s: &Ros2Settings) -> Result<Vec<InputKey>, String> {
    let key = |key, kind, rate_limited| InputKey {
        key,
        kind,
        rate_limited,
    };
    Ok(vec![
        key(
            topic_key::<Imu>(s, &s.imu_topic)?,
            InputKind::Sensors,
            false,
        ),
        key(
            topic_key::<Odometry>(s, &s.odom_topic)?,
            InputKind::Sensors,
            false,
        ),
        // A flood of twists passes the reference rate limit before taking the robot's lock.
        key(
            topic_key::<TwistStamped>(s, &s.cmd_vel_topic)?,
            InputKind::Reference,
            true,
        ),
        key(
            topic_key::<JointState>(s, &s.joint_states_topic)?,
            InputKind::Sensors,
            false,
        ),
    ])
}

/// The outputs, by output number: the command at real-time priority, the rest as data.
fn output_keys(s: &Ros2Settings) -> Result<Vec<OutputKey>, String> {
    let realtime = Qos {
        priority: Priority::RealTime,
        express: true,
        congestion: CongestionControl::Drop,
    };
    let out = |key, qos| OutputKey { key, qos };
    Ok(vec![
        out(
            topic_key::<Float64MultiArray>(s, &s.command_topic)?,
            realtime,
        ),
        out(topic_key::<Float64MultiArray>(s, &s.slip_topic)?, STREAM),
        out(topic_key::<Odometry>(s, &s.corrected_odom_topic)?, STREAM),
        out(
            topic_key::<DiagnosticArray>(s, &s.diagnostics_topic)?,
            STREAM,
        ),
    ])
}

impl Base for Ros2Base {
    fn inputs(&self) -> Vec<InputKey> {
        self.inputs.clone()
    }

    fn outputs(&self) -> Vec<OutputKey> {
        self.outputs.clone()
    }

    fn liveliness(&self) -> Result<Vec<String>, String> {
        graph_keys(&self.settings, &self.zid)
    }

    fn decode(&mut self, input: usize, payload: &[u8]) -> Result<Decoded, Rejected> {
        let m = &mut self.msgs;
        match input {
            IMU => {
                into(&mut m.imu, payload)?;
                self.assembler.on_imu(&m.imu).map_err(assembled)?;
            }
            ODOM => {
                into(&mut m.odom_in, payload)?;
                self.assembler.on_odometry(&m.odom_in).map_err(assembled)?;
            }
            CMD_VEL => {
                into(&mut m.twist, payload)?;
                let (v, w) = (m.twist.twist.linear.x, m.twist.twist.angular.z);
                if !(v.is_finite() && w.is_finite()) {
                    return Err(Rejected {
                        reason: RejectReason::NonFinite,
                        detail: Detail::Text("cmd_vel not finite"),
                    });
                }
                let t = u64::try_from(m.twist.header.stamp.as_nanos()).unwrap_or(0);
                self.reference.on_twist(v, w, t);
            }
            JOINT_STATES => {
                into(&mut m.joint_state, payload)?;
                let sample = self
                    .assembler
                    .on_joint_state(&m.joint_state)
                    .map_err(assembled)?;
                let pose = (sample.valid & measured::POSITION != 0).then_some((
                    sample.x,
                    sample.y,
                    sample.theta,
                ));
                return Ok(Decoded {
                    reference: self.reference.at(sample.t_ns, pose),
                    sample: Some(sample),
                });
            }
            _ => {}
        }
        Ok(Decoded::default())
    }

    fn encode(&mut self, out: &Outgoing, put: &mut Put<'_>) {
        let m = &mut self.msgs;
        let rmw = self.settings.key_format.is_rmw_zenoh();
        let mut pubs = (rmw, &mut self.seq, self.gid);
        // Every command, stops included (a stop is zeros).
        if let Some(c) = &out.command {
            match c {
                Command::Torque(c) => assemble::command(c, &mut m.array),
                Command::WheelSpeed(c) => assemble::wheel_speeds(c, &mut m.array),
            }
            emit(&mut pubs, &mut m.cdr, COMMAND, &m.array, put);
        }
        if let Some(st) = &out.status {
            assemble::diagnostics(&self.settings.robot, st, &mut m.diagnostics);
            emit(&mut pubs, &mut m.cdr, DIAGNOSTICS, &m.diagnostics, put);
        }
        let Some(est) = &out.slip else {
            return;
        };
        assemble::slip(est, &mut m.array);
        emit(&mut pubs, &mut m.cdr, SLIP, &m.array, put);
        let Some(stepped) = out.stepped.filter(|s| s.t_ns == est.t_ns) else {
            return;
        };
        let odo = self.odometry.step(
            stepped.t_ns,
            [stepped.omega_l, stepped.omega_r],
            [est.i_hat_l, est.i_hat_r],
            (stepped.x, stepped.y, stepped.theta),
        );
        let s = &self.settings;
        assemble::odometry(
            stepped.t_ns,
            odo,
            &s.odom_frame,
            &s.base_frame,
            &mut m.odom_out,
        );
        emit(&mut pubs, &mut m.cdr, ODOM_OUT, &m.odom_out, put);
    }
}
