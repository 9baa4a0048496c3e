//! Real processes for runs across processes: the workspace's release binaries started as
//! children, each guarded so that none outlives the run or test that started it (a failed
//! assertion drops the guard, which kills the child), plus loopback endpoints, scratch
//! directories and the controller service's configuration for a scenario.
//!
//! The one place for these helpers: the demo, the latency bench and the integration tests
//! all use them.

use std::io::Read;
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use crate::scenario::Scenario;

/// The workspace root (two levels above this crate).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .nth(2)
        .expect("services/closed-loop is inside the workspace")
        .to_path_buf()
}

/// A scenario file of `sim-plant/scenarios/` by name.
pub fn scenario(name: &str) -> PathBuf {
    workspace_root().join(format!("sim-plant/scenarios/{name}.toml"))
}

/// A binary of the workspace, next to the running executable (`target/<profile>/`), or in
/// `$WMR_BIN_DIR` when set (to run the cross-process tests against other builds, e.g. the
/// binaries of an earlier commit: what a test shows failing before a fix).
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("current exe");
    let mut dir = exe.parent().expect("exe dir").to_path_buf();
    if dir.ends_with("deps") {
        dir.pop();
    }
    if let Some(d) = std::env::var_os("WMR_BIN_DIR") {
        dir = PathBuf::from(d);
    }
    let path = dir.join(name);
    assert!(
        path.exists(),
        "{} not found: build it first with `cargo build --release --workspace --bins`",
        path.display()
    );
    path
}

/// A loopback TCP endpoint on a port that was free a moment ago (the OS picks it).
pub fn free_endpoint() -> String {
    let l = TcpListener::bind("127.0.0.1:0").expect("bind a free port");
    let port = l.local_addr().expect("local address").port();
    format!("tcp/127.0.0.1:{port}")
}

/// A fresh, empty scratch directory for `tag`, unique per process.
pub fn scratch_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("wmr-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// Sends a signal (`TERM`, `INT`, `STOP`, `CONT`, `KILL`) to a process.
pub fn signal_pid(pid: u32, sig: &str) {
    let _ = Command::new("kill")
        .args([format!("-{sig}"), pid.to_string()])
        .status();
}

/// Waits for a child to exit, up to `timeout`.
pub fn wait_timeout(child: &mut Child, timeout: Duration) -> Option<ExitStatus> {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        if let Ok(Some(status)) = child.try_wait() {
            return Some(status);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    None
}

/// A child process that is killed when dropped (unless it was stopped or waited for).
#[derive(Debug)]
pub struct Proc {
    name: String,
    child: Option<Child>,
}

impl Proc {
    /// Starts `cmd` as a guarded child called `name` (for messages).
    pub fn spawn(name: &str, cmd: &mut Command) -> Proc {
        let child = cmd.spawn().unwrap_or_else(|e| panic!("start {name}: {e}"));
        Proc {
            name: name.to_string(),
            child: Some(child),
        }
    }

    /// Its name (as given to [`Proc::spawn`]).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Its process id.
    pub fn pid(&self) -> u32 {
        self.child.as_ref().map(|c| c.id()).unwrap_or(0)
    }

    /// The child, for its pipes.
    pub fn child_mut(&mut self) -> &mut Child {
        self.child.as_mut().expect("child is running")
    }

    /// Sends a signal.
    pub fn signal(&self, sig: &str) {
        signal_pid(self.pid(), sig);
    }

    /// Whether it is still running.
    pub fn is_running(&mut self) -> bool {
        matches!(self.child.as_mut().map(|c| c.try_wait()), Some(Ok(None)))
    }

    /// SIGTERM, then waits up to `timeout` for the exit (killed if it does not exit).
    pub fn stop(mut self, timeout: Duration) -> Option<ExitStatus> {
        self.signal("TERM");
        self.wait(timeout)
    }

    /// Waits up to `timeout` for the exit; kills it if it does not exit in time.
    pub fn wait(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let mut child = self.child.take()?;
        let status = wait_timeout(&mut child, timeout);
        if status.is_none() {
            eprintln!("{} did not exit within {timeout:?}: killed", self.name);
            let _ = child.kill();
            let _ = child.wait();
        }
        status
    }

    /// Waits for the exit and returns its status and stdout (which must be piped).
    pub fn output(mut self, timeout: Duration) -> (Option<ExitStatus>, String) {
        let mut stdout = String::new();
        let pipe = self.child.as_mut().and_then(|c| c.stdout.take());
        let reader = pipe.map(|mut p| {
            std::thread::spawn(move || {
                let mut s = String::new();
                let _ = p.read_to_string(&mut s);
                s
            })
        });
        let status = self.wait(timeout);
        if let Some(r) = reader {
            stdout = r.join().unwrap_or_default();
        }
        (status, stdout)
    }

    /// Kills it at once (SIGKILL) and reaps it.
    pub fn kill(mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            if let Ok(None) = c.try_wait() {
                let _ = c.kill();
            }
            let _ = c.wait();
        }
    }
}

/// `wmr-controller` listening on `endpoint` with extra `args`; stderr inherited, log level
/// `log`.
pub fn start_controller(endpoint: &str, args: &[&str], log: &str) -> Proc {
    start_controller_from(&bin("wmr-controller"), endpoint, args, log)
}

/// [`start_controller`] with the controller binary `exe` (another build of it).
pub fn start_controller_from(exe: &Path, endpoint: &str, args: &[&str], log: &str) -> Proc {
    Proc::spawn(
        "wmr-controller",
        Command::new(exe)
            .args(["--zenoh-listen", endpoint])
            .args(args)
            .env("RUST_LOG", log)
            .stdout(Stdio::null())
            .stderr(Stdio::inherit()),
    )
}

/// `wmr-planner` for `robot` publishing `scenario`'s path, connected to `endpoint`.
pub fn start_planner(endpoint: &str, scenario: &Path, robot: &str) -> Proc {
    start_planner_with(endpoint, scenario, robot, &[])
}

/// [`start_planner`] with extra `args` (e.g. `--zenoh-listen EP`, `--zenoh-config FILE`).
pub fn start_planner_with(endpoint: &str, scenario: &Path, robot: &str, args: &[&str]) -> Proc {
    Proc::spawn(
        "wmr-planner",
        Command::new(bin("wmr-planner"))
            .args(["--zenoh-connect", endpoint, "--robot", robot, "--scenario"])
            .arg(scenario)
            .args(args)
            .env("RUST_LOG", "warn")
            .stdout(Stdio::null())
            .stderr(Stdio::inherit()),
    )
}

/// `wmr-plant` connected to `endpoint` with `args` (stdout piped for its JSON summary).
pub fn start_plant(endpoint: &str, args: &[&str]) -> Proc {
    Proc::spawn(
        "wmr-plant",
        Command::new(bin("wmr-plant"))
            .args(["--zenoh-connect", endpoint, "--json"])
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit()),
    )
}

/// A finished plant run: exit status, stdout, and its JSON summary (last stdout line).
#[derive(Debug)]
pub struct PlantRun {
    /// Exit status (None: killed after the timeout).
    pub status: Option<ExitStatus>,
    /// Everything it printed.
    pub stdout: String,
    /// The JSON summary, if it printed one.
    pub summary: Option<serde_json::Value>,
}

impl PlantRun {
    /// Whether the plant exited 0.
    pub fn success(&self) -> bool {
        self.status.is_some_and(|s| s.success())
    }
}

/// Waits for a plant started with [`start_plant`] to finish.
pub fn finish_plant(plant: Proc, timeout: Duration) -> PlantRun {
    let (status, stdout) = plant.output(timeout);
    let summary = stdout
        .lines()
        .last()
        .and_then(|l| serde_json::from_str(l).ok());
    PlantRun {
        status,
        stdout,
        summary,
    }
}

/// Writes the controller service configuration of a run of `scenario` with `controller`
/// (the scenario's controller overrides on the defaults, the plant's period as the nominal
/// period) and the `[service]` table `service` (TOML text); returns the file.
pub fn service_config(dir: &Path, scenario: &Scenario, controller: &str, service: &str) -> PathBuf {
    let kind: wmr_control::ControllerKind = controller.parse().expect("controller kind");
    let cfg = scenario.controller_config(kind);
    let mut service: toml::Table = toml::from_str(service).expect("service table");
    service
        .entry("control_period_s")
        .or_insert(toml::Value::Float(scenario.plant.dt_s));
    let mut doc = toml::Table::new();
    doc.insert("service".into(), toml::Value::Table(service));
    doc.insert(
        "controller".into(),
        toml::Value::try_from(&cfg).expect("controller config as TOML"),
    );
    let path = dir.join(format!("{}-{controller}.toml", scenario.name));
    std::fs::write(&path, toml::to_string(&doc).expect("TOML")).expect("write service config");
    path
}
