//! The Zenoh side of the controller service: one session, every configured robot.
//!
//! Per robot: subscribers on `sensors` and `reference`, publishers for `torque`, `slip` and
//! `status`, a liveliness token, a `config` queryable and a checkpoint task; one watchdog
//! thread for all robots. Each robot's [`RobotLoop`] sits behind its own mutex, so robots
//! never wait on each other.
//!
//! Hot path: Zenoh's subscriber callback decodes, steps and publishes the torque in the same
//! thread that received the sample, with no hand-off.
//!
//! Identity and exclusivity: the liveliness token is `wmr/<robot>/alive/controller/<zid>`
//! and every `torque`, `slip` and `status` put carries the session id (`zid`) as its
//! attachment, so a base binds to one controller and ignores any other publisher. A second
//! controller for a robot already served refuses to start (after waiting 1 s for the other's
//! token to go away: a restart right after a crash); two started at once both see the
//! other's token and the one with the greater id stops ([`Service::conflict`]).
//!
//! Inputs a peer controls: a payload on a key other than the robot's own (a wildcard put) is
//! counted and dropped; references and config queries pass a token bucket first
//! ([`crate::rate_limit`]), so a flood never takes the robot's lock.
//!
//! Shutdown: the subscribers are undeclared, then every robot loop is stopped (its final
//! `ShutdownStop` zero torque published); a sample whose callback was already running when
//! the loop stopped finds it stopped and is not stepped, so nothing follows the final zero.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use wmr_link::{publisher, LinkError, Stream};
use wmr_protocol::keys;
use zenoh::pubsub::Publisher;
use zenoh::sample::SampleKind;
use zenoh::{Session, Wait};

use crate::checkpoint;
use crate::config::ServiceConfig;
use crate::log_budget::LogBudget;
use crate::rate_limit::TokenBucket;
use crate::robot::{Outgoing, RobotLoop};

/// Why the service could not start.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// Zenoh refused a declaration.
    #[error(transparent)]
    Link(#[from] LinkError),
    /// A declaration failed.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// The controller configuration is invalid.
    #[error("controller: {0}")]
    Controller(#[from] wmr_control::ConfigError),
    /// Another controller already serves the robot.
    #[error("robot {robot:?} is already served by controller {other} (liveliness {key}); refusing to serve it twice")]
    AlreadyServed {
        /// The robot.
        robot: String,
        /// The other controller's id.
        other: String,
        /// Its token.
        key: String,
    },
}

fn zerr(e: impl std::fmt::Display) -> ServeError {
    ServeError::Zenoh(e.to_string())
}

/// Publishers of one robot, and the identity they attach.
struct Outputs {
    torque: Publisher<'static>,
    slip: Publisher<'static>,
    status: Publisher<'static>,
    /// This controller's id (its Zenoh session id), attached to every put.
    me: String,
    /// The ROS 2 profile's outputs, for the robot it serves (`[ros2]`).
    ros2: Option<Arc<crate::ros2::node::RosOutputs>>,
}

impl Outputs {
    fn publish(&self, robot: &str, out: &Outgoing<'_>) {
        let me = self.me.as_bytes();
        // Torque first: it is what the base is waiting for.
        if let Some(b) = out.torque {
            if let Err(e) = self.torque.put(b).attachment(me).wait() {
                tracing::error!(robot, "torque not published: {e}");
            }
        }
        if let Some(b) = out.slip {
            if let Err(e) = self.slip.put(b).attachment(me).wait() {
                tracing::warn!(robot, "slip estimate not published: {e}");
            }
        }
        if let Some(b) = out.status {
            if let Err(e) = self.status.put(b).attachment(me).wait() {
                tracing::warn!(robot, "status not published: {e}");
            }
        }
        if let Some(r) = &self.ros2 {
            r.publish(out);
        }
    }
}

/// What peers cost a robot beyond its loop: the reference and query buckets, and what they
/// dropped.
struct Budgets {
    reference: Mutex<(TokenBucket, LogBudget)>,
    query: Mutex<(TokenBucket, LogBudget)>,
    reference_dropped: AtomicU64,
    query_dropped: AtomicU64,
    references_per_sample: f64,
}

/// One served robot: its loop and its publishers.
pub struct Robot {
    id: String,
    state: Mutex<RobotLoop>,
    outputs: Outputs,
    budgets: Budgets,
    /// The robot's own input keys: a payload on any other (a wildcard put) is dropped.
    sensors_key: String,
    reference_key: String,
    checkpoint: Option<std::path::PathBuf>,
}

impl Robot {
    fn lock(&self) -> MutexGuard<'_, RobotLoop> {
        // A panic while holding the lock cannot leave the loop half-updated in a way that
        // matters more than stopping the robot; keep serving rather than poisoning forever.
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The robot's id.
    pub fn id(&self) -> &str {
        &self.id
    }

    fn on_sensor(&self, sample: &zenoh::sample::Sample) {
        let key = sample.key_expr().as_str();
        if key != self.sensors_key {
            return self.lock().on_misrouted(true, key);
        }
        self.on_sensor_payload(&sample.payload().to_bytes());
    }

    /// Steps a sensor sample (the encoded message) and publishes what it produced.
    pub fn on_sensor_payload(&self, payload: &[u8]) {
        let now = Instant::now();
        let mut lp = self.lock();
        let accepted = lp.counters().sensor_accepted;
        let out = lp.on_sensor(payload, now);
        self.outputs.publish(&self.id, &out);
        if lp.counters().sensor_accepted > accepted {
            // The reference budget follows the robot's clock.
            self.budgets
                .reference
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .0
                .add(self.budgets.references_per_sample);
        }
    }

    fn on_reference(&self, sample: &zenoh::sample::Sample) {
        let key = sample.key_expr().as_str();
        if key != self.reference_key {
            return self.lock().on_misrouted(false, key);
        }
        self.on_reference_payload(&sample.payload().to_bytes());
    }

    /// Takes a reference (the encoded message), within the reference rate limit.
    pub fn on_reference_payload(&self, payload: &[u8]) {
        let now = Instant::now();
        {
            let mut b = self
                .budgets
                .reference
                .lock()
                .unwrap_or_else(|p| p.into_inner());
            if !b.0.take(now) {
                let n = self
                    .budgets
                    .reference_dropped
                    .fetch_add(1, Ordering::Relaxed)
                    + 1;
                if let Some(suppressed) = b.1.allow(now) {
                    tracing::warn!(robot = %self.id, dropped = n, suppressed, "reference rate limit: references dropped");
                }
                return;
            }
        }
        self.lock().on_reference(payload);
    }

    /// Watchdog and status check; returns when it must run again at the latest.
    fn on_tick(&self, now: Instant) -> Option<Instant> {
        let mut lp = self.lock();
        let out = lp.on_tick(now);
        self.outputs.publish(&self.id, &out);
        lp.watchdog_deadline()
    }

    fn on_stall(&self, late: Duration) {
        self.lock().on_stall(late);
    }

    /// Takes a query token; false when the query rate limit is exceeded.
    fn query_allowed(&self) -> bool {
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

    fn save_checkpoint(&self) {
        if let Some(file) = &self.checkpoint {
            let controller = self.lock().controller().clone();
            checkpoint::save_controller(file, &controller);
        }
    }

    fn shutdown(&self) {
        let mut lp = self.lock();
        let out = lp.on_shutdown();
        self.outputs.publish(&self.id, &out);
    }

    fn describe(&self, config: &serde_json::Value) -> String {
        let (mode, reason, trips, stalls, counters, status) = {
            let lp = self.lock();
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
            "controller_id": self.outputs.me,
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

/// Gives the calling thread (the watchdog) a real-time priority (`SCHED_FIFO` 10) where the
/// process may: on a loaded machine an ordinary thread wakes a millisecond or more late, and
/// the watchdog's stop is then late by as much. It sleeps almost all the time, so it costs the
/// machine nothing. Without the privilege: one warning, and the ordinary priority.
fn raise_priority(rt: &wmr_link::realtime::Realtime) {
    match rt.raise_current(1, 10) {
        Ok(p) => tracing::info!("watchdog thread at SCHED_FIFO priority {p}"),
        Err(e) => tracing::warn!(
            "watchdog thread keeps the ordinary priority (SCHED_FIFO refused: {e}); its stop may be late on a loaded machine"
        ),
    }
    rt.prefault_stack();
}

/// The watchdog thread: runs every robot's [`RobotLoop::on_tick`] at each robot's watchdog
/// deadline (a precise `std::thread::sleep`, not the async runtime's millisecond timer) and
/// at least every control period, and notices when it woke far later than due (the process
/// was frozen or starved).
fn watchdog_thread(
    robots: Vec<Arc<Robot>>,
    period: Duration,
    stall: Duration,
    stop: Arc<AtomicBool>,
    rt: wmr_link::realtime::Realtime,
) -> std::thread::JoinHandle<()> {
    std::thread::Builder::new()
        .name("wmr-watchdog".into())
        .spawn(move || {
            raise_priority(&rt);
            let mut due = Instant::now() + period;
            while !stop.load(Ordering::Relaxed) {
                let now = Instant::now();
                if due > now {
                    std::thread::sleep(due - now);
                }
                let now = Instant::now();
                let late = now.saturating_duration_since(due);
                if late > stall {
                    for r in &robots {
                        r.on_stall(late);
                    }
                }
                let mut next = now + period;
                for r in &robots {
                    if let Some(d) = r.on_tick(now) {
                        // Just past the deadline, so the check sees it expired.
                        next = next.min(d + Duration::from_micros(20));
                    }
                }
                due = next.max(now + Duration::from_micros(50));
            }
        })
        .expect("spawn the watchdog thread")
}

/// A running service: drop it (or call [`Service::shutdown`]) to stop.
pub struct Service {
    session: Session,
    robots: Vec<Arc<Robot>>,
    tasks: Vec<tokio::task::JoinHandle<()>>,
    watchdog: Option<std::thread::JoinHandle<()>>,
    stop_watchdog: Arc<AtomicBool>,
    conflict_rx: tokio::sync::mpsc::UnboundedReceiver<String>,
    conflict_tx: tokio::sync::mpsc::UnboundedSender<String>,
    // Declarations live as long as the service.
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    _queryables: Vec<zenoh::query::Queryable<()>>,
    _tokens: Vec<zenoh::liveliness::LivelinessToken>,
}

impl Service {
    /// Declares everything for every configured robot on `session` and starts serving.
    /// Refuses ([`ServeError::AlreadyServed`]) a robot another live controller serves.
    pub async fn start(session: Session, config: ServiceConfig) -> Result<Service, ServeError> {
        let config = Arc::new(config);
        let (conflict_tx, conflict_rx) = tokio::sync::mpsc::unbounded_channel();
        let mut service = Service {
            session: session.clone(),
            robots: Vec::new(),
            tasks: Vec::new(),
            watchdog: None,
            stop_watchdog: Arc::new(AtomicBool::new(false)),
            conflict_rx,
            conflict_tx,
            _subscribers: Vec::new(),
            _queryables: Vec::new(),
            _tokens: Vec::new(),
        };
        let described = Arc::new(serde_json::to_value(&*config).unwrap_or_default());
        for id in &config.service.robots {
            service.add_robot(id, &config, &described).await?;
        }
        // The session's threads exist now: the real-time options reach them (and the threads
        // created later inherit them); then the watchdog raises itself above them.
        config.service.realtime.apply();
        service.watchdog = Some(watchdog_thread(
            service.robots.clone(),
            Duration::from_secs_f64(config.service.control_period_s),
            Duration::from_secs_f64(config.service.stall_s),
            service.stop_watchdog.clone(),
            config.service.realtime.clone(),
        ));
        tracing::info!(robots = ?config.service.robots, kind = config.controller.kind.name(), id = %session.zid(), "controller service ready");
        Ok(service)
    }

    /// Resolves when another controller for one of this service's robots appeared and this
    /// one must stop serving (the one with the greater id yields): the reason.
    pub async fn conflict(&mut self) -> String {
        self.conflict_rx
            .recv()
            .await
            .unwrap_or_else(|| "conflict channel closed".into())
    }

    async fn add_robot(
        &mut self,
        id: &str,
        config: &Arc<ServiceConfig>,
        described: &Arc<serde_json::Value>,
    ) -> Result<(), ServeError> {
        let session = &self.session;
        let me = session.zid().to_string();

        // Exactly one controller per robot: refuse a robot whose token is already out there,
        // after giving it `ALREADY_SERVED_WAIT` to go away (a controller restarted right after
        // a crash may still see the dead one's token for a moment).
        const ALREADY_SERVED_WAIT: Duration = Duration::from_secs(1);
        let asked = Instant::now();
        loop {
            let others = session
                .liveliness()
                .get(keys::controllers_alive(id))
                .timeout(Duration::from_millis(300))
                .await
                .map_err(zerr)?;
            let mut other = None;
            while let Ok(reply) = others.recv_async().await {
                if let Ok(sample) = reply.result() {
                    let key = sample.key_expr().as_str().to_string();
                    let who = keys::controller_id_of(&key).unwrap_or("?").to_string();
                    if who != me {
                        other = Some((who, key));
                    }
                }
            }
            match other {
                None => break,
                Some((other, key)) if asked.elapsed() >= ALREADY_SERVED_WAIT => {
                    return Err(ServeError::AlreadyServed {
                        robot: id.to_string(),
                        other,
                        key,
                    });
                }
                Some(_) => tokio::time::sleep(Duration::from_millis(100)).await,
            }
        }

        let mut lp = RobotLoop::new(id, config)?;
        let checkpoint_file = (!config.service.checkpoint_dir.as_os_str().is_empty())
            .then(|| checkpoint::path(&config.service.checkpoint_dir, id));
        if let Some(file) = &checkpoint_file {
            checkpoint::restore(file, lp.controller_mut());
        }
        let s = &config.service;
        let ros2 = &config.ros2;
        let ros2_outputs = if ros2.enabled && ros2.robot == id {
            let geometry = &config.controller.robot;
            Some(
                crate::ros2::node::RosOutputs::declare(session, ros2, geometry.r, geometry.b)
                    .await
                    .map_err(ServeError::Zenoh)?,
            )
        } else {
            None
        };
        let robot = Arc::new(Robot {
            id: id.to_string(),
            state: Mutex::new(lp),
            outputs: Outputs {
                // Output mode `velocity`: the commands are wheel speeds, on `wheel_speed`.
                torque: publisher(
                    session,
                    if config.controller.mode == wmr_control::OutputMode::Velocity {
                        Stream::WheelSpeed
                    } else {
                        Stream::Torque
                    },
                    id,
                )
                .await?,
                slip: publisher(session, Stream::Slip, id).await?,
                status: publisher(session, Stream::Status, id).await?,
                me: me.clone(),
                ros2: ros2_outputs.clone(),
            },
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
            sensors_key: keys::sensors(id),
            reference_key: keys::reference(id),
            checkpoint: checkpoint_file,
        });

        let r = robot.clone();
        let reference = session
            .declare_subscriber(keys::reference(id))
            .callback(move |s| r.on_reference(&s))
            .await
            .map_err(zerr)?;
        self._subscribers.push(reference);

        // A controller (re)started under a running planner gets the planner's window of
        // references again as soon as its reference subscriber is seen; wait (bounded) for it
        // before taking samples, so no sample is answered `Waiting` while the window is in
        // flight (with no planner yet, e.g. at a cold start, this costs the wait once).
        let wait = Duration::from_secs_f64(config.service.reference_wait_s);
        let waited = Instant::now();
        while waited.elapsed() < wait && !robot.lock().has_reference() {
            tokio::time::sleep(Duration::from_millis(1)).await;
        }

        // The hot path: Zenoh's subscriber callback decodes, steps and publishes the torque
        // in the thread that received the sample, with no hand-off (a dedicated step thread
        // was measured 7-23 µs slower at the median: docs/performance.md).
        let r = robot.clone();
        let sensors = session
            .declare_subscriber(keys::sensors(id))
            .callback(move |s| r.on_sensor(&s))
            .await
            .map_err(zerr)?;
        self._subscribers.push(sensors);
        if let Some(outputs) = ros2_outputs {
            let subs = crate::ros2::node::declare_inputs(session, ros2, robot.clone(), outputs)
                .await
                .map_err(ServeError::Zenoh)?;
            let tokens = crate::ros2::node::declare_graph(session, ros2)
                .await
                .map_err(ServeError::Zenoh)?;
            tracing::info!(robot = id, format = ?ros2.key_format, domain = ros2.domain_id, "serving the ROS 2 profile");
            self._subscribers.extend(subs);
            self._tokens.extend(tokens);
        }

        let r = robot.clone();
        let described = described.clone();
        let queryable = session
            .declare_queryable(keys::config(id))
            .callback(move |q| {
                if !r.query_allowed() {
                    return;
                }
                let body = r.describe(&described);
                if let Err(e) = q.reply(q.key_expr().clone(), body).wait() {
                    tracing::warn!(robot = %r.id, "config query not answered: {e}");
                }
            })
            .await
            .map_err(zerr)?;
        self._queryables.push(queryable);

        let token = session
            .liveliness()
            .declare_token(keys::controller_alive(id, &me))
            .await
            .map_err(zerr)?;
        self._tokens.push(token);

        // Two controllers started at once both passed the check above: each sees the other's
        // token appear, and the one with the greater id yields.
        let tx = self.conflict_tx.clone();
        let robot_id = id.to_string();
        let me2 = me.clone();
        let watch = session
            .liveliness()
            .declare_subscriber(keys::controllers_alive(id))
            .callback(move |s| {
                if s.kind() != SampleKind::Put {
                    return;
                }
                let Some(other) = keys::controller_id_of(s.key_expr().as_str()) else {
                    return;
                };
                if other != me2 && other < me2.as_str() {
                    let _ = tx.send(format!(
                        "controller {other} also serves robot {robot_id:?}; this one ({me2}) yields"
                    ));
                } else if other != me2 {
                    tracing::warn!(robot = %robot_id, other, "another controller appeared for this robot; it must yield (its id is greater)");
                }
            })
            .await
            .map_err(zerr)?;
        self._subscribers.push(watch);

        if robot.checkpoint.is_some() {
            let r = robot.clone();
            let period = Duration::from_secs_f64(config.service.checkpoint_period_s);
            self.tasks.push(tokio::spawn(async move {
                let mut tick = tokio::time::interval(period);
                tick.tick().await;
                loop {
                    tick.tick().await;
                    let r = r.clone();
                    let _ = tokio::task::spawn_blocking(move || r.save_checkpoint()).await;
                }
            }));
        }
        tracing::info!(robot = id, "serving");
        self.robots.push(robot);
        Ok(())
    }

    /// Stops cleanly: no more steps, a final zero torque and status per robot, checkpoints
    /// written, declarations undone, session closed.
    pub async fn shutdown(mut self) {
        for t in self.tasks.drain(..) {
            t.abort();
        }
        self.stop_watchdog.store(true, Ordering::Relaxed);
        if let Some(w) = self.watchdog.take() {
            let _ = tokio::task::spawn_blocking(move || w.join()).await;
        }
        // Undeclare the subscribers first so no step runs after the final zero torque.
        for s in self._subscribers.drain(..) {
            let _ = s.undeclare().await;
        }
        for r in &self.robots {
            r.shutdown();
            r.save_checkpoint();
        }
        self._tokens.clear();
        self._queryables.clear();
        if let Err(e) = self.session.close().await {
            tracing::warn!("zenoh session close: {e}");
        }
        tracing::info!("controller service stopped");
    }
}
