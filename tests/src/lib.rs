//! Harness for the cross-process tests: a [`Rig`] is a real `wmr-controller` and one real
//! `wmr-planner` per robot on a fresh loopback endpoint, with a [`WireRecorder`] watching the
//! controller's outputs; plants are started against it as real `wmr-plant` processes. Every
//! process is a guarded child ([`Proc`]): a failed assertion kills it.
//!
//! Nothing here imitates a component; the helpers themselves live in `wmr_loop::procs` and
//! `wmr_loop::remote`, shared with the demo and the latency bench.

pub mod hog;
pub mod secure;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use serde_json::Value;
pub use wmr_control::ControllerKind;
pub use wmr_loop::procs::{
    bin, finish_plant, free_endpoint, scenario, scratch_dir, service_config, start_controller,
    start_planner, start_planner_with, start_plant, PlantRun, Proc,
};
pub use wmr_loop::remote::{evaluate_trace, WireRecorder};
pub use wmr_loop::{EvalSummary, Evaluator, Scenario};

/// How long a harness waits for a process to come up (liveliness) or to stop.
pub const UP: Duration = Duration::from_secs(30);

/// Controller, planners and a recorder on one endpoint.
pub struct Rig {
    /// Scratch directory (removed when the rig is dropped).
    pub dir: PathBuf,
    /// The controller's endpoint.
    pub endpoint: String,
    /// The controller service's config file.
    pub config: PathBuf,
    /// The controller (None once stopped or killed).
    pub controller: Option<Proc>,
    /// One planner per robot.
    pub planners: Vec<Proc>,
    /// Watches `recorded`'s outputs.
    pub rec: WireRecorder,
    /// The robot the recorder watches.
    pub recorded: String,
    log: String,
}

impl Rig {
    /// Starts a controller of `controller` kind configured from scenario `config_from` with
    /// the `[service]` table `service` (TOML), a planner per (robot, scenario name) in
    /// `robots`, and a recorder on `recorded_robot`; waits for every liveliness token.
    pub fn start(
        tag: &str,
        config_from: &str,
        controller: &str,
        service: &str,
        robots: &[(&str, &str)],
        recorded_robot: &str,
    ) -> Rig {
        Self::start_with_log(
            tag,
            config_from,
            controller,
            service,
            robots,
            recorded_robot,
            "warn",
        )
    }

    /// [`Rig::start`] with the controller's `RUST_LOG`.
    pub fn start_with_log(
        tag: &str,
        config_from: &str,
        controller: &str,
        service: &str,
        robots: &[(&str, &str)],
        recorded_robot: &str,
        log: &str,
    ) -> Rig {
        let dir = scratch_dir(tag);
        let sc = Scenario::load(&scenario(config_from)).expect("scenario");
        let config = service_config(&dir, &sc, controller, service);
        let endpoint = free_endpoint();
        let ctrl = start_controller(&endpoint, &["--config", config.to_str().unwrap()], log);
        let rec = WireRecorder::connect(&endpoint, recorded_robot);
        let planners = robots
            .iter()
            .map(|(robot, name)| start_planner(&endpoint, &scenario(name), robot))
            .collect();
        let rig = Rig {
            dir,
            endpoint,
            config,
            controller: Some(ctrl),
            planners,
            rec,
            recorded: recorded_robot.to_string(),
            log: log.to_string(),
        };
        for (robot, _) in robots {
            assert!(
                rig.rec.wait_controller_and_planner(robot, UP),
                "controller and planner of {robot} up"
            );
        }
        rig
    }

    /// Restarts the controller with the same configuration (after a kill) and waits for the
    /// new one's token (a new id: the killed one's may still be visible for a moment).
    pub fn restart_controller(&mut self, robot: &str) {
        let key = wmr_protocol::keys::controllers_alive(robot);
        let before = self.rec.alive_keys(&key);
        self.controller = Some(start_controller(
            &self.endpoint,
            &["--config", self.config.to_str().unwrap()],
            &self.log,
        ));
        assert!(
            self.rec.wait_new_alive(&key, &before, UP),
            "restarted controller up"
        );
    }

    /// The trace file of `robot`'s plant.
    pub fn trace(&self, robot: &str) -> PathBuf {
        self.dir.join(format!("plant-{robot}.csv"))
    }

    /// Starts a lockstep plant for `robot` on scenario `name` writing its trace, with `extra`
    /// arguments.
    pub fn plant(&self, robot: &str, name: &str, extra: &[&str]) -> Proc {
        let file = scenario(name);
        let trace = self.trace(robot);
        let mut args = vec![
            "--robot",
            robot,
            "--scenario",
            file.to_str().unwrap(),
            "--trace",
            trace.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        start_plant(&self.endpoint, &args)
    }

    /// Judges `robot`'s finished run of scenario `name` with `kind`.
    pub fn evaluate(&self, robot: &str, name: &str, kind: &str, run: &PlantRun) -> EvalSummary {
        self.evaluator(robot, name, kind, run).0
    }

    /// [`Rig::evaluate`], with the evaluator (per-period errors).
    pub fn evaluator(
        &self,
        robot: &str,
        name: &str,
        kind: &str,
        run: &PlantRun,
    ) -> (EvalSummary, Evaluator) {
        let sc = Scenario::load(&scenario(name)).expect("scenario");
        let s = run.summary.as_ref().expect("plant JSON summary");
        // Slip estimates are judged only for the robot the recorder watched.
        let slips = if robot == self.recorded {
            self.rec.slip_estimates()
        } else {
            Default::default()
        };
        evaluate_trace(
            &sc,
            kind.parse().expect("controller kind"),
            &self.trace(robot),
            &slips,
            s["saturated_steps"].as_u64().unwrap_or(0),
            s["wall_s"].as_f64().unwrap_or(0.0),
        )
        .expect("plant trace")
    }

    /// Stops the controller (SIGTERM) and the planners; asserts they exit 0.
    pub fn stop(mut self) {
        if let Some(c) = self.controller.take() {
            let st = c.stop(UP);
            assert!(st.is_some_and(|s| s.success()), "controller exit {st:?}");
        }
        for p in self.planners.drain(..) {
            let st = p.stop(UP);
            assert!(st.is_some_and(|s| s.success()), "planner exit {st:?}");
        }
    }
}

impl Drop for Rig {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// `wmr-eval` on a scenario file with `controller`, time series to `csv`; its JSON summary.
pub fn run_eval(scenario: &Path, controller: &str, csv: &Path) -> Value {
    let out = Command::new(bin("wmr-eval"))
        .arg("--scenario")
        .arg(scenario)
        .args(["--controller", controller, "--json", "--csv"])
        .arg(csv)
        .output()
        .expect("run wmr-eval");
    assert!(out.status.success(), "wmr-eval failed: {out:?}");
    let stdout = String::from_utf8(out.stdout).expect("UTF-8");
    serde_json::from_str(stdout.lines().last().expect("a line")).expect("wmr-eval JSON")
}

/// The applied torques of a CSV with `tau_l`, `tau_r` columns (a plant trace or a `wmr-eval`
/// time series), as bit patterns.
pub fn torque_bits(csv: &Path) -> Vec<(u64, u64)> {
    let text = std::fs::read_to_string(csv).expect("read csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .expect("torque column")
    };
    let (l, r) = (col("tau_l"), col("tau_r"));
    lines
        .map(|line| {
            let f: Vec<&str> = line.split(',').collect();
            let p = |s: &str| s.parse::<f64>().expect("number").to_bits();
            (p(f[l]), p(f[r]))
        })
        .collect()
}

/// The machine's load averages (1, 5, 15 min), for printing beside a measurement.
pub fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .unwrap_or_default()
        .split_whitespace()
        .take(3)
        .collect::<Vec<_>>()
        .join(" ")
}

/// The gaps between consecutive arrivals of `Answer`s at a recorder [ms]: in lockstep each is
/// one whole round of the loop (a delivery and a wake-up on each side, the plant's step and
/// the controller's), so they are the run's own measure of how fast this machine schedules
/// the loop right now. Timing bounds are stated in them rather than in a fixed wall time.
pub fn answer_gaps_ms(torques: &[(std::time::Instant, wmr_protocol::TorqueCommand)]) -> Vec<f64> {
    let answers: Vec<std::time::Instant> = torques
        .iter()
        .filter(|(_, c)| c.kind == wmr_protocol::CommandKind::Answer)
        .map(|(at, _)| *at)
        .collect();
    answers
        .windows(2)
        .map(|w| (w[1] - w[0]).as_secs_f64() * 1e3)
        .collect()
}

/// The `q` quantile (0..=1) of `v`, nearest rank; `v` need not be sorted.
pub fn quantile(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[((s.len() - 1) as f64 * q).round() as usize]
}

/// A number at a dotted path of a JSON value.
pub fn num(v: &Value, path: &str) -> f64 {
    let mut cur = v;
    for part in path.split('.') {
        cur = &cur[part];
    }
    cur.as_f64()
        .unwrap_or_else(|| panic!("{path} missing in {v}"))
}

/// An [`EvalSummary`] as JSON, for [`num`].
pub fn json(s: &EvalSummary) -> Value {
    serde_json::to_value(s).expect("summary is plain data")
}
