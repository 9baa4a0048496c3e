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

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use wmr_link::LinkError;
use wmr_protocol::keys;
use zenoh::sample::SampleKind;
use zenoh::{Session, Wait};

use crate::base::InputKey;
use crate::config::ServiceConfig;
use crate::robot::InputKind;
use crate::served::{serve_robot, Robot};
use crate::watchdog::watchdog_thread;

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

pub(crate) fn zerr(e: impl std::fmt::Display) -> ServeError {
    ServeError::Zenoh(e.to_string())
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
        let me = self.session.zid().to_string();
        refuse_if_served(&self.session, id, &me).await?;
        let robot = Arc::new(serve_robot(&self.session, id, config, &me).await?);
        self.declare_inputs(&robot, config).await?;
        self.declare_queryable(&robot, described.clone()).await?;
        self.declare_identity(id, &me).await?;
        let tokens = robot
            .lock()
            .bases
            .iter()
            .map(|b| b.liveliness())
            .collect::<Result<Vec<_>, _>>();
        for key in tokens.map_err(ServeError::Zenoh)?.into_iter().flatten() {
            let token = self
                .session
                .liveliness()
                .declare_token(key)
                .await
                .map_err(zerr)?;
            self._tokens.push(token);
        }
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
        tracing::info!(robot = id, bases = robot.publishers.len(), "serving");
        self.robots.push(robot);
        Ok(())
    }

    /// Subscribes to every base's inputs, references first: a controller (re)started under a
    /// running planner gets the planner's window of references again as soon as its reference
    /// subscriber is seen; it waits (bounded) for it before taking samples, so no sample is
    /// answered `Waiting` while the window is in flight (with no planner yet, e.g. at a cold
    /// start, this costs the wait once).
    async fn declare_inputs(
        &mut self,
        robot: &Arc<Robot>,
        config: &ServiceConfig,
    ) -> Result<(), ServeError> {
        let inputs: Vec<Vec<InputKey>> = robot.lock().bases.iter().map(|b| b.inputs()).collect();
        for first in [InputKind::Reference, InputKind::Sensors] {
            if first == InputKind::Sensors {
                let wait = Duration::from_secs_f64(config.service.reference_wait_s);
                let waited = Instant::now();
                while waited.elapsed() < wait && !robot.lock().lp.has_reference() {
                    tokio::time::sleep(Duration::from_millis(1)).await;
                }
            }
            for (b, keys) in inputs.iter().enumerate() {
                for (i, input) in keys.iter().enumerate().filter(|(_, k)| k.kind == first) {
                    // The hot path: Zenoh's subscriber callback decodes, steps and publishes
                    // the command in the thread that received the sample, with no hand-off
                    // (a dedicated step thread was measured 7-23 µs slower at the median:
                    // docs/performance.md).
                    let (r, input) = (robot.clone(), input.clone());
                    let sub = self
                        .session
                        .declare_subscriber(input.key.clone())
                        .callback(move |s| r.on_input(b, i, &input, &s))
                        .await
                        .map_err(zerr)?;
                    self._subscribers.push(sub);
                }
            }
        }
        Ok(())
    }

    /// The robot's `config` queryable (rate-limited).
    async fn declare_queryable(
        &mut self,
        robot: &Arc<Robot>,
        described: Arc<serde_json::Value>,
    ) -> Result<(), ServeError> {
        let r = robot.clone();
        let queryable = self
            .session
            .declare_queryable(keys::config(&robot.id))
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
        Ok(())
    }

    /// This controller's liveliness token for the robot, and the watch for another one: two
    /// controllers started at once both passed [`refuse_if_served`]; each sees the other's
    /// token appear, and the one with the greater id yields.
    async fn declare_identity(&mut self, id: &str, me: &str) -> Result<(), ServeError> {
        let token = self
            .session
            .liveliness()
            .declare_token(keys::controller_alive(id, me))
            .await
            .map_err(zerr)?;
        self._tokens.push(token);
        let tx = self.conflict_tx.clone();
        let robot_id = id.to_string();
        let me2 = me.to_string();
        let watch = self
            .session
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

/// Exactly one controller per robot: refuses a robot whose token is already out there, after
/// giving it `ALREADY_SERVED_WAIT` to go away (a controller restarted right after a crash may
/// still see the dead one's token for a moment).
async fn refuse_if_served(session: &Session, id: &str, me: &str) -> Result<(), ServeError> {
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
            None => return Ok(()),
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
}
