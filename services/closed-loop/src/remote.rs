//! Watching and judging a run across processes.
//!
//! [`WireRecorder`] is a Zenoh session of its own that records what the controller publishes
//! for one robot (torque commands, slip estimates, statuses) and waits on liveliness tokens
//! (a controller, a planner) instead of sleeping. [`evaluate_trace`] judges the run with the
//! same [`Evaluator`] as `wmr-eval`, from the plant's trace, the planner's path and the slip
//! estimates seen on the wire.

use std::collections::HashMap;
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use wmr_control::ControllerKind;
use wmr_planner::Planner;
use wmr_protocol::{
    decode, keys, slip_flags, ControllerStatus, SlipEstimate, TorqueCommand, WheelSpeedCommand,
};
use wmr_sim::Trace;

use crate::evaluate::{EvalSummary, Evaluator};
use crate::run::evaluator;
use crate::scenario::Scenario;

type Log<T> = Arc<Mutex<Vec<(Instant, T)>>>;

/// A recording Zenoh session for one robot.
pub struct WireRecorder {
    rt: tokio::runtime::Runtime,
    session: zenoh::Session,
    torques: Log<TorqueCommand>,
    wheel_speeds: Log<WheelSpeedCommand>,
    slips: Log<SlipEstimate>,
    statuses: Log<ControllerStatus>,
    _subs: Vec<zenoh::pubsub::Subscriber<()>>,
}

fn subscribe<T: wmr_protocol::WireMessage + Send + 'static>(
    rt: &tokio::runtime::Runtime,
    session: &zenoh::Session,
    key: String,
    log: Log<T>,
) -> zenoh::pubsub::Subscriber<()> {
    rt.block_on(async {
        session
            .declare_subscriber(key)
            .callback(move |s| {
                if let Ok(m) = decode::<T>(&s.payload().to_bytes()) {
                    log.lock()
                        .unwrap_or_else(|p| p.into_inner())
                        .push((Instant::now(), m));
                }
            })
            .await
            .expect("declare subscriber")
    })
}

impl WireRecorder {
    /// Connects to `endpoint` and records `robot`'s outputs from now on.
    pub fn connect(endpoint: &str, robot: &str) -> WireRecorder {
        Self::connect_with(endpoint, robot, wmr_link::Profile::Default)
    }

    /// [`WireRecorder::connect`] with a transport profile (the peers' own).
    pub fn connect_with(endpoint: &str, robot: &str, profile: wmr_link::Profile) -> WireRecorder {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .enable_all()
            .build()
            .expect("tokio runtime");
        let args = wmr_link::ZenohArgs {
            zenoh_connect: vec![endpoint.to_string()],
            zenoh_profile: profile,
            ..Default::default()
        };
        let session = rt
            .block_on(wmr_link::open_session(&args, wmr_link::Role::Client))
            .expect("recorder session");
        let torques: Log<TorqueCommand> = Arc::default();
        let wheel_speeds: Log<WheelSpeedCommand> = Arc::default();
        let slips: Log<SlipEstimate> = Arc::default();
        let statuses: Log<ControllerStatus> = Arc::default();
        let subs = vec![
            subscribe(&rt, &session, keys::torque(robot), torques.clone()),
            subscribe(
                &rt,
                &session,
                keys::wheel_speed(robot),
                wheel_speeds.clone(),
            ),
            subscribe(&rt, &session, keys::slip(robot), slips.clone()),
            subscribe(&rt, &session, keys::status(robot), statuses.clone()),
        ];
        WireRecorder {
            rt,
            session,
            torques,
            wheel_speeds,
            slips,
            statuses,
            _subs: subs,
        }
    }

    /// The session (for tests that publish or query).
    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }

    /// Runs a future on the recorder's runtime.
    pub fn block_on<F: std::future::Future>(&self, f: F) -> F::Output {
        self.rt.block_on(f)
    }

    /// Waits until a liveliness token on `key` is visible; false after `timeout`.
    pub fn wait_alive(&self, key: &str, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        self.rt.block_on(async {
            while Instant::now() < deadline {
                if let Ok(replies) = self
                    .session
                    .liveliness()
                    .get(key)
                    .timeout(Duration::from_millis(500))
                    .await
                {
                    if replies.recv_async().await.is_ok() {
                        return true;
                    }
                }
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
            false
        })
    }

    /// The keys of the liveliness tokens matching `key` now.
    pub fn alive_keys(&self, key: &str) -> Vec<String> {
        self.rt.block_on(async {
            let mut keys = Vec::new();
            if let Ok(replies) = self
                .session
                .liveliness()
                .get(key)
                .timeout(Duration::from_millis(500))
                .await
            {
                while let Ok(reply) = replies.recv_async().await {
                    if let Ok(s) = reply.result() {
                        keys.push(s.key_expr().as_str().to_string());
                    }
                }
            }
            keys
        })
    }

    /// Waits until a liveliness token matching `key` that is not in `known` appears.
    pub fn wait_new_alive(&self, key: &str, known: &[String], timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if self.alive_keys(key).iter().any(|k| !known.contains(k)) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        false
    }

    /// Waits until the controller and the planner of `robot` are both up.
    pub fn wait_controller_and_planner(&self, robot: &str, timeout: Duration) -> bool {
        self.wait_alive(&keys::controllers_alive(robot), timeout)
            && self.wait_alive(&keys::planner_alive(robot), timeout)
    }

    /// Asks the controller's config queryable of `robot` (JSON reply).
    pub fn query_config(&self, robot: &str) -> Option<serde_json::Value> {
        self.rt.block_on(async {
            let replies = self
                .session
                .get(keys::config(robot))
                .timeout(Duration::from_secs(5))
                .await
                .ok()?;
            let reply = replies.recv_async().await.ok()?;
            let sample = reply.result().ok()?;
            serde_json::from_slice(&sample.payload().to_bytes()).ok()
        })
    }

    /// Torque commands seen so far.
    pub fn torques(&self) -> Vec<(Instant, TorqueCommand)> {
        self.torques
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone()
    }

    /// Wheel-speed commands seen so far (a controller in output mode `velocity`).
    pub fn wheel_speeds(&self) -> Vec<(Instant, WheelSpeedCommand)> {
        self.wheel_speeds
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone()
    }

    /// Statuses seen so far.
    pub fn statuses(&self) -> Vec<(Instant, ControllerStatus)> {
        self.statuses
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone()
    }

    /// Slip estimates seen so far, by sample seq (observer controllers only).
    pub fn slip_estimates(&self) -> HashMap<u64, [f64; 2]> {
        self.slips
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .iter()
            .filter(|(_, e)| e.flags & slip_flags::NO_OBSERVER == 0)
            .map(|(_, e)| (e.seq, [e.i_hat_l, e.i_hat_r]))
            .collect()
    }

    /// Waits until `pred` holds for the torques seen, polling every 2 ms; false after
    /// `timeout`.
    pub fn wait_torques(
        &self,
        timeout: Duration,
        pred: impl Fn(&[(Instant, TorqueCommand)]) -> bool,
    ) -> bool {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if pred(&self.torques.lock().unwrap_or_else(|p| p.into_inner())) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        false
    }

    /// Clears everything recorded.
    pub fn clear(&self) {
        self.torques
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clear();
        self.slips.lock().unwrap_or_else(|p| p.into_inner()).clear();
        self.wheel_speeds
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clear();
        self.statuses
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clear();
    }
}

/// Judges a run of `scenario` with `controller` across processes: the plant's trace file,
/// the planner's path at each period's time, and the slip estimates by seq.
pub fn evaluate_trace(
    scenario: &Scenario,
    controller: ControllerKind,
    trace: &Path,
    slips: &HashMap<u64, [f64; 2]>,
    saturated_steps: u64,
    wall_s: f64,
) -> std::io::Result<(EvalSummary, Evaluator)> {
    let trace = Trace::read_csv(trace)?;
    let planner = Planner::new(scenario.planner.clone());
    let mut eval = evaluator(scenario, controller);
    for row in trace.rows() {
        let i_hat = controller
            .has_observer()
            .then(|| slips.get(&row.k).copied())
            .flatten();
        eval.record(*row, planner.reference_at(row.t_ns), i_hat);
    }
    Ok((eval.summary(saturated_steps, wall_s), eval))
}
