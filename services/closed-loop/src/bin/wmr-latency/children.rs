//! The other processes of a run, all `wmr_loop::procs::Proc` guards (none outlives the bench):
//! the controller service (unless `--connect`), the planner publishing the scenario's path,
//! and the raw ping-pong's echo process. Waits for them on liveliness tokens with a
//! `WireRecorder` (which also asks the controller its kind), never by sleeping.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use wmr_loop::procs::{self, start_controller_from, start_planner_with, Proc};
use wmr_loop::remote::WireRecorder;
use wmr_loop::Scenario;
use wmr_protocol::keys;
use zenoh::Wait;

use crate::cli::Args;
use crate::plan::Plan;

/// How long the children get to come up. Generous: with two profiles started at once beside
/// another suite, a peer's first connection can be refused and retried on Zenoh's back-off
/// (measured: the low-latency profile's controller or planner not up within 15 s, twice in
/// seven fresh-clone test runs); a bench that waits longer costs nothing.
pub const STARTUP: Duration = Duration::from_secs(60);

/// The running children.
pub struct Children {
    /// The controller started here (None with --connect).
    pub controller: Option<Proc>,
    pub planner: Proc,
    pub pong: Proc,
}

/// Fails if one of `procs` is no longer running.
fn check_running<'a>(
    procs: impl IntoIterator<Item = &'a mut Proc>,
    when: &str,
) -> Result<(), String> {
    for p in procs {
        if !p.is_running() {
            return Err(format!("{} exited {when}", p.name()));
        }
    }
    Ok(())
}

/// Starts the controller (its configuration written into the plan's directory) and the echo
/// process, then, once their endpoints exist, the planner.
pub fn start(
    args: &Args,
    plan: &Plan,
    scenario: &Scenario,
    scenario_file: &Path,
    robot: &str,
    tag: &str,
) -> Result<Children, String> {
    let zargs = plan.child_zenoh_args();
    let zargs: Vec<&str> = zargs.iter().map(String::as_str).collect();
    let mut controller = match &plan.controller_listen {
        None => None,
        Some(listen) => {
            let config = match &args.controller_config {
                Some(f) => f.clone(),
                None => procs::service_config(&plan.dir, scenario, args.controller.name(), ""),
            };
            let exe = match &args.controller_bin {
                Some(f) => f.clone(),
                None => procs::bin("wmr-controller"),
            };
            let config = config.to_str().ok_or("non-UTF-8 config path")?.to_string();
            let mut a = vec!["--config", &config, "--robot", robot];
            a.extend(&zargs);
            let log = if args.child_logs {
                "info,zenoh=warn"
            } else {
                "error"
            };
            Some(start_controller_from(&exe, listen, &a, log))
        }
    };
    // The echo process: a session of the controller's kind, on the same transport.
    let me = std::env::current_exe().map_err(|e| format!("current_exe: {e}"))?;
    let logs = || {
        if args.child_logs {
            Stdio::inherit()
        } else {
            Stdio::null()
        }
    };
    let mut pong = Proc::spawn(
        "wmr-latency --pong",
        Command::new(me)
            .args([
                "--pong",
                "--pong-key",
                tag,
                "--zenoh-listen",
                &plan.pong_listen,
            ])
            .args(&zargs)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(logs()),
    );
    // Unix sockets: connect once the listeners' files exist (Zenoh would retry, noisily).
    let until = Instant::now() + STARTUP;
    for path in plan.sockets() {
        while !path.exists() && Instant::now() < until {
            check_running(controller.iter_mut().chain([&mut pong]), "early")?;
            std::thread::sleep(Duration::from_millis(10));
        }
    }
    let mut a = vec!["--zenoh-listen", plan.planner_listen.as_str()];
    a.extend(&zargs);
    let planner = start_planner_with(&plan.controller_endpoint, scenario_file, robot, &a);
    Ok(Children {
        controller,
        planner,
        pong,
    })
}

impl Children {
    fn all(&mut self) -> impl Iterator<Item = &mut Proc> {
        self.controller
            .iter_mut()
            .chain([&mut self.planner, &mut self.pong])
    }

    /// Waits until the controller and the planner of `robot` are up (liveliness tokens) and
    /// returns the controller's kind from its config queryable. The watcher's session is
    /// closed again before returning, so it subscribes to nothing while the bench measures.
    pub fn wait_ready(&mut self, plan: &Plan, robot: &str) -> Result<String, String> {
        let recorder = WireRecorder::connect_with(&plan.controller_endpoint, robot, plan.profile);
        if !recorder.wait_controller_and_planner(robot, STARTUP) {
            check_running(self.all(), "early")?;
            return Err(format!(
                "the controller or the planner of {robot} did not come up within {} s",
                STARTUP.as_secs()
            ));
        }
        let kind = controller_kind(recorder.session(), robot).unwrap_or_else(|| "unknown".into());
        let _ = recorder.session().close().wait();
        Ok(kind)
    }

    /// Fails if a child exited during the run.
    pub fn check(&mut self) -> Result<(), String> {
        check_running(self.all(), "during the run")
    }

    /// The controller's process id, if it was started here.
    pub fn controller_pid(&self) -> Option<u32> {
        self.controller.as_ref().map(Proc::pid)
    }

    /// Stops every child (SIGTERM, then SIGKILL after 5 s); the planner first, so that it
    /// does not try to reconnect to a controller that is gone.
    pub fn stop(self) {
        let t = Duration::from_secs(5);
        self.planner.stop(t);
        if let Some(c) = self.controller {
            c.stop(t);
        }
        self.pong.stop(t);
    }
}

/// The controller kind a controller reports in its config queryable.
fn controller_kind(session: &zenoh::Session, robot: &str) -> Option<String> {
    let replies = session
        .get(keys::config(robot))
        .timeout(Duration::from_secs(2))
        .wait()
        .ok()?;
    let reply = replies.recv().ok()?;
    let sample = reply.result().ok()?;
    let v: serde_json::Value = serde_json::from_slice(&sample.payload().to_bytes()).ok()?;
    v["config"]["controller"]["kind"]
        .as_str()
        .map(str::to_string)
}
