//! One served robot on Zenoh: its loop and kinds of base behind one lock, its publishers, the
//! rate limits peers pass before taking the lock, and what each of its callbacks does.
//!
//! Hot path: Zenoh's subscriber callback decodes, steps and publishes the command in the same
//! thread that received the sample, with no hand-off.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

use zenoh::pubsub::Publisher;
use zenoh::{Session, Wait};

use crate::base::wire::WireBase;
use crate::base::{Base, InputKey, Served};
use crate::checkpoint;
use crate::config::ServiceConfig;
use crate::log_budget::LogBudget;
use crate::rate_limit::TokenBucket;
use crate::robot::{Outgoing, RobotLoop};
use crate::ros2::Ros2Base;
use crate::server::{zerr, ServeError};

/// What peers cost a robot beyond its loop: the reference and query buckets, and what they
/// dropped.
struct Budgets {
    reference: Mutex<(TokenBucket, LogBudget)>,
    query: Mutex<(TokenBucket, LogBudget)>,
    reference_dropped: AtomicU64,
    query_dropped: AtomicU64,
    references_per_sample: f64,
}

/// One served robot: its loop and its kinds of base behind one lock, and every base's
/// publishers.
pub struct Robot {
    pub(crate) id: String,
    /// This controller's id (its Zenoh session id).
    me: String,
    state: Mutex<Served>,
    /// Publishers by base and output number ([`Base::outputs`]).
    pub(crate) publishers: Vec<Vec<Publisher<'static>>>,
    budgets: Budgets,
    pub(crate) checkpoint: Option<std::path::PathBuf>,
}

impl Robot {
    pub(crate) fn lock(&self) -> MutexGuard<'_, Served> {
        // A panic while holding the lock cannot leave the loop half-updated in a way that
        // matters more than stopping the robot; keep serving rather than poisoning forever.
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The robot's id.
    pub fn id(&self) -> &str {
        &self.id
    }

    /// Puts one encoded message of base `base` on its output `output`.
    fn put(&self, base: usize, output: usize, bytes: &[u8], attachment: Option<&[u8]>) {
        let p = &self.publishers[base][output];
        let put = p.put(bytes);
        let res = match attachment {
            Some(a) => put.attachment(a).wait(),
            None => put.wait(),
        };
        if let Err(e) = res {
            tracing::warn!(robot = %self.id, key = %p.key_expr(), "not published: {e}");
        }
    }

    /// A payload on input `index` (`input`) of base `base`: decoded, stepped and answered on
    /// every base, in the thread that received it.
    pub(crate) fn on_input(
        &self,
        base: usize,
        index: usize,
        input: &InputKey,
        sample: &zenoh::sample::Sample,
    ) {
        let key = sample.key_expr().as_str();
        if key != input.key {
            return self.lock().lp.on_misrouted(input.kind, key);
        }
        if input.rate_limited && !self.reference_allowed() {
            return;
        }
        let payload = sample.payload().to_bytes();
        let now = Instant::now();
        let mut st = self.lock();
        let accepted = st.lp.counters().sensor_accepted;
        st.on_payload(
            base,
            index,
            input.kind,
            &payload,
            now,
            &mut |b, o, bytes, att| self.put(b, o, bytes, att),
        );
        if st.lp.counters().sensor_accepted > accepted {
            // The reference budget follows the robot's clock.
            self.budgets
                .reference
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .0
                .add(self.budgets.references_per_sample);
        }
    }

    /// Takes a reference token; false (counted, logged rate-limited) when the reference rate
    /// limit is exceeded.
    fn reference_allowed(&self) -> bool {
        let now = Instant::now();
        let mut b = self
            .budgets
            .reference
            .lock()
            .unwrap_or_else(|p| p.into_inner());
        if b.0.take(now) {
            return true;
        }
        let n = self
            .budgets
            .reference_dropped
            .fetch_add(1, Ordering::Relaxed)
            + 1;
        if let Some(suppressed) = b.1.allow(now) {
            tracing::warn!(robot = %self.id, dropped = n, suppressed, "reference rate limit: references dropped");
        }
        false
    }

    /// Publishes `out` of the loop on every base.
    fn publish(&self, st: &mut Served, out: &Outgoing) {
        st.publish(out, &mut |b, o, bytes, att| self.put(b, o, bytes, att));
    }

    /// Watchdog and status check; returns when it must run again at the latest.
    pub(crate) fn on_tick(&self, now: Instant) -> Option<Instant> {
        let mut st = self.lock();
        let out = st.lp.on_tick(now);
        self.publish(&mut st, &out);
        st.lp.watchdog_deadline()
    }

    pub(crate) fn on_stall(&self, late: Duration) {
        self.lock().lp.on_stall(late);
    }

    /// Takes a query token; false when the query rate limit is exceeded.
    pub(crate) fn query_allowed(&self) -> bool {
        let now = Instant::now();
        let mut b = self.budgets.query.lock().unwrap_or_else(|p| p.into_inner());
        if b.0.take(now) {
            return true;
        }
        let n = self.budgets.query_dropped.fetch_add(1, Ordering::Relaxed) + 1;
        if let Some(suppressed) = b.1.allow(now) {
            tracing::warn!(robot = %self.id, dropped = n, suppressed, "config query rate limit: queries not answered");
        }
        false
    }

    pub(crate) fn save_checkpoint(&self) {
        if let Some(file) = &self.checkpoint {
            let controller = self.lock().lp.controller().clone();
            checkpoint::save_controller(file, &controller);
        }
    }

    pub(crate) fn shutdown(&self) {
        let mut st = self.lock();
        let out = st.lp.on_shutdown();
        self.publish(&mut st, &out);
    }

    pub(crate) fn describe(&self, config: &serde_json::Value) -> String {
        let (mode, reason, trips, stalls, counters, status) = {
            let st = self.lock();
            let lp = &st.lp;
            let (mode, reason) = lp.mode();
            (
                mode,
                reason,
                lp.watchdog_trips(),
                lp.stalls(),
                *lp.counters(),
                lp.status(),
            )
        };
        serde_json::json!({
            "robot": self.id,
            "controller_id": self.me,
            "mode": mode,
            "reason": reason,
            "watchdog_trips": trips,
            "stalls": stalls,
            "counters": counters,
            "reference_rate_limited": self.budgets.reference_dropped.load(Ordering::Relaxed),
            "query_rate_limited": self.budgets.query_dropped.load(Ordering::Relaxed),
            "status": status,
            "config": config,
        })
        .to_string()
    }
}

/// The robot `id` as served by the controller `me`: its loop (restored from its checkpoint),
/// its kinds of base (the wire protocol, and the ROS 2 profile if it serves this robot) and
/// their publishers.
pub(crate) async fn serve_robot(
    session: &Session,
    id: &str,
    config: &ServiceConfig,
    me: &str,
) -> Result<Robot, ServeError> {
    let mut lp = RobotLoop::new(id, config)?;
    let checkpoint_file = (!config.service.checkpoint_dir.as_os_str().is_empty())
        .then(|| checkpoint::path(&config.service.checkpoint_dir, id));
    if let Some(file) = &checkpoint_file {
        checkpoint::restore(file, lp.controller_mut());
    }
    let velocity = config.controller.mode == wmr_control::OutputMode::Velocity;
    let mut bases: Vec<Box<dyn Base>> = vec![Box::new(WireBase::new(id, me, velocity))];
    let ros2 = &config.ros2;
    if ros2.enabled && ros2.robot == id {
        let geometry = &config.controller.robot;
        let zid = session.zid();
        let base = Ros2Base::new(
            ros2,
            geometry.r,
            geometry.b,
            zid.to_string(),
            zid.to_le_bytes(),
        )
        .map_err(ServeError::Zenoh)?;
        tracing::info!(robot = id, format = ?ros2.key_format, domain = ros2.domain_id, "serving the ROS 2 profile");
        bases.push(Box::new(base));
    }
    let mut publishers = Vec::with_capacity(bases.len());
    for b in &bases {
        let mut ps = Vec::new();
        for o in b.outputs() {
            ps.push(
                session
                    .declare_publisher(o.key)
                    .priority(o.qos.priority)
                    .express(o.qos.express)
                    .congestion_control(o.qos.congestion)
                    .await
                    .map_err(zerr)?,
            );
        }
        publishers.push(ps);
    }
    let s = &config.service;
    Ok(Robot {
        id: id.to_string(),
        me: me.to_string(),
        state: Mutex::new(Served { lp, bases }),
        publishers,
        budgets: Budgets {
            reference: Mutex::new((
                TokenBucket::manual(s.reference_burst),
                LogBudget::new(Duration::from_secs(1)),
            )),
            query: Mutex::new((
                TokenBucket::new(s.query_rate_max, 10),
                LogBudget::new(Duration::from_secs(1)),
            )),
            reference_dropped: AtomicU64::new(0),
            query_dropped: AtomicU64::new(0),
            references_per_sample: s.references_per_sample,
        },
        checkpoint: checkpoint_file,
    })
}
