//! The plant's side of the protocol: what a real base bridge would declare.
//!
//! Publishes `sensors`, `reference` (acting as the planner) and `truth`; receives `torque`
//! and `slip` in subscriber callbacks that decode, stamp the arrival time and queue them to
//! the stepping loop. Malformed commands are counted and dropped, never applied.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver};
use std::sync::Arc;
use std::time::{Duration, Instant};

use wmr_link::{fast_publisher, leading_publisher, LinkError};
use wmr_protocol::validate::check_torque;
use wmr_protocol::{decode, encode_into, keys, slip_flags, SlipEstimate, TorqueCommand};
use wmr_protocol::{PlantTruth, ReferenceSample, SensorSample};
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::{Session, Wait};

/// Largest torque command the plant accepts at all [N·m]; the scenario's actuator limit then
/// clips what is applied.
pub const MAX_CREDIBLE_TORQUE: f64 = 1.0e4;

/// A torque command and when it arrived.
#[derive(Debug, Clone, Copy)]
pub struct Arrival {
    /// The command.
    pub cmd: TorqueCommand,
    /// Arrival time (plant wall clock).
    pub at: Instant,
}

/// The plant's Zenoh endpoints for one robot.
pub struct PlantLink {
    session: Session,
    robot: String,
    sensors: Publisher<'static>,
    reference: Publisher<'static>,
    truth: Publisher<'static>,
    /// Torque commands in arrival order.
    pub torques: Receiver<Arrival>,
    /// Slip estimates `(seq, [î_l, î_r])` in arrival order.
    pub slips: Receiver<(u64, [f64; 2])>,
    /// Torque payloads that did not decode.
    pub rejected: Arc<AtomicU64>,
    buf: Vec<u8>,
    _subs: Vec<Subscriber<()>>,
}

impl PlantLink {
    /// Declares the plant's publishers and subscribers for `robot`.
    pub async fn declare(session: &Session, robot: &str) -> Result<PlantLink, LinkError> {
        let zerr = |e: zenoh::Error| LinkError::Open(e.to_string());
        let (ttx, trx) = mpsc::channel();
        let rejected = Arc::new(AtomicU64::new(0));
        let rej = rejected.clone();
        let torque_sub = session
            .declare_subscriber(keys::torque(robot))
            .callback(move |s| {
                let at = Instant::now();
                // A base never applies a torque it cannot trust: undecodable, NaN or beyond
                // what any actuator of this class could mean is counted and dropped.
                let checked = decode::<TorqueCommand>(&s.payload().to_bytes())
                    .map_err(|e| e.to_string())
                    .and_then(|cmd| {
                        check_torque("tau_l", cmd.tau_l, MAX_CREDIBLE_TORQUE)
                            .and(check_torque("tau_r", cmd.tau_r, MAX_CREDIBLE_TORQUE))
                            .map(|()| cmd)
                            .map_err(|e| e.to_string())
                    });
                match checked {
                    Ok(cmd) => {
                        let _ = ttx.send(Arrival { cmd, at });
                    }
                    Err(e) => {
                        rej.fetch_add(1, Ordering::Relaxed);
                        tracing::warn!("torque command rejected: {e}");
                    }
                }
            })
            .await
            .map_err(zerr)?;
        let (stx, srx) = mpsc::channel();
        let slip_sub = session
            .declare_subscriber(keys::slip(robot))
            .callback(move |s| {
                if let Ok(e) = decode::<SlipEstimate>(&s.payload().to_bytes()) {
                    if e.flags & slip_flags::NO_OBSERVER == 0 {
                        let _ = stx.send((e.seq, [e.i_hat_l, e.i_hat_r]));
                    }
                }
            })
            .await
            .map_err(zerr)?;
        Ok(PlantLink {
            session: session.clone(),
            robot: robot.to_string(),
            sensors: fast_publisher(session, keys::sensors(robot)).await?,
            // Leaves in the same write as the sensor sample that follows it.
            reference: leading_publisher(session, keys::reference(robot)).await?,
            truth: fast_publisher(session, keys::truth(robot)).await?,
            torques: trx,
            slips: srx,
            rejected,
            buf: Vec::with_capacity(128),
            _subs: vec![torque_sub, slip_sub],
        })
    }

    /// Publishes one step: the reference first, then the sensor sample (same priority, same
    /// session, so they arrive in this order), then the truth. Returns when the sensor sample
    /// left: just before its `put`, the start of the round trip sample → torque.
    pub fn publish_step(
        &mut self,
        s: &SensorSample,
        r: &ReferenceSample,
        t: &PlantTruth,
    ) -> Instant {
        let sent = self.republish(s, r);
        encode_into(t, &mut self.buf);
        let _ = self.truth.put(&self.buf[..]).wait();
        sent
    }

    /// Re-publishes a step's reference and sensor sample (a restarted controller needs them).
    /// Returns when the sensor sample left (just before its `put`).
    pub fn republish(&mut self, s: &SensorSample, r: &ReferenceSample) -> Instant {
        encode_into(r, &mut self.buf);
        let _ = self.reference.put(&self.buf[..]).wait();
        encode_into(s, &mut self.buf);
        let sent = Instant::now();
        let _ = self.sensors.put(&self.buf[..]).wait();
        sent
    }

    /// Waits until a controller's liveliness token for the robot is present.
    pub async fn wait_for_controller(&self, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if let Ok(replies) = self
                .session
                .liveliness()
                .get(keys::controller_alive(&self.robot))
                .timeout(Duration::from_millis(500))
                .await
            {
                if replies.recv_async().await.is_ok() {
                    return true;
                }
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        false
    }

    /// Asks the controller which controller kind it runs (from its config queryable).
    pub async fn controller_name(&self) -> Option<String> {
        let replies = self
            .session
            .get(keys::config(&self.robot))
            .timeout(Duration::from_secs(2))
            .await
            .ok()?;
        let reply = replies.recv_async().await.ok()?;
        let sample = reply.result().ok()?;
        let text = String::from_utf8(sample.payload().to_bytes().into_owned()).ok()?;
        let v: serde_json::Value = serde_json::from_str(&text).ok()?;
        v["config"]["controller"]["kind"]
            .as_str()
            .map(str::to_string)
    }
}
