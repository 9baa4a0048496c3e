//! Harness for the cross-process tests and the demo: find the workspace's release binaries,
//! pick free loopback ports, start `wmr-controller` and `wmr-plant` as real processes, stop
//! them with real signals, and read what they print.
//!
//! Nothing here imitates a component: every test talks to the real binaries over real Zenoh
//! sessions on loopback.

use std::io::Read;
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

/// Root of the workspace.
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is inside the workspace")
        .to_path_buf()
}

/// A scenario file of `sim-plant/scenarios/`.
pub fn scenario(name: &str) -> PathBuf {
    workspace_root().join(format!("sim-plant/scenarios/{name}.toml"))
}

/// Path of a workspace binary, next to the running executable (target/<profile>/ or its
/// deps/ directory). Panics with the command to run when it has not been built.
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("current exe");
    let mut dir = exe.parent().expect("exe dir").to_path_buf();
    if dir.ends_with("deps") {
        dir.pop();
    }
    let path = dir.join(name);
    assert!(
        path.exists(),
        "{} not found: build it first with `cargo build --release --workspace --bins`",
        path.display()
    );
    path
}

/// A TCP endpoint on a free loopback port.
pub fn free_endpoint() -> String {
    let l = TcpListener::bind("127.0.0.1:0").expect("bind a free port");
    let port = l.local_addr().unwrap().port();
    format!("tcp/127.0.0.1:{port}")
}

/// A scratch directory unique to this process and `tag`.
pub fn scratch_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("wmr-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// Sends a signal to a process with the system's `kill` command.
pub fn signal(child: &Child, sig: &str) {
    let _ = Command::new("kill")
        .args([format!("-{sig}"), child.id().to_string()])
        .status();
}

/// A running `wmr-controller`; SIGKILLed if dropped while running.
pub struct ControllerProc {
    /// The process.
    pub child: Child,
    /// Endpoint it listens on.
    pub endpoint: String,
}

impl ControllerProc {
    /// Starts `wmr-controller` listening on `endpoint` with extra arguments; its log (stderr)
    /// shows warnings and errors.
    pub fn start(endpoint: &str, args: &[&str]) -> ControllerProc {
        Self::start_with_log(endpoint, args, "warn")
    }

    /// As [`ControllerProc::start`] with a `RUST_LOG` filter.
    pub fn start_with_log(endpoint: &str, args: &[&str], log: &str) -> ControllerProc {
        let child = Command::new(bin("wmr-controller"))
            .args(["--zenoh-listen", endpoint])
            .args(args)
            .env("RUST_LOG", log)
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start wmr-controller");
        ControllerProc {
            child,
            endpoint: endpoint.to_string(),
        }
    }

    /// SIGTERM and wait for the exit status.
    pub fn stop(mut self) -> ExitStatus {
        signal(&self.child, "TERM");
        wait_timeout(&mut self.child, Duration::from_secs(10)).expect("controller exits on SIGTERM")
    }

    /// SIGKILL (no clean-up at all, as a crash).
    pub fn kill9(mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for ControllerProc {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Waits for a child to exit, at most `timeout`.
pub fn wait_timeout(child: &mut Child, timeout: Duration) -> Option<ExitStatus> {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        if let Ok(Some(status)) = child.try_wait() {
            return Some(status);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    None
}

/// Starts `wmr-plant` connected to `endpoint` (stdout piped).
pub fn spawn_plant(endpoint: &str, args: &[&str]) -> Child {
    Command::new(bin("wmr-plant"))
        .args(["--zenoh-connect", endpoint, "--json"])
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start wmr-plant")
}

/// Output of a finished plant run.
#[derive(Debug)]
pub struct PlantRun {
    /// Exit status.
    pub status: ExitStatus,
    /// Everything printed on stdout.
    pub stdout: String,
    /// The JSON summary (last stdout line), if the run completed.
    pub summary: Option<Value>,
}

/// Waits for a plant started with [`spawn_plant`] and parses its summary.
pub fn finish_plant(mut child: Child, timeout: Duration) -> PlantRun {
    let status = wait_timeout(&mut child, timeout).unwrap_or_else(|| {
        let _ = child.kill();
        panic!("wmr-plant did not finish within {timeout:?}");
    });
    let mut stdout = String::new();
    child
        .stdout
        .take()
        .expect("piped stdout")
        .read_to_string(&mut stdout)
        .unwrap();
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

/// Runs `wmr-plant` to completion.
pub fn run_plant(endpoint: &str, args: &[&str], timeout: Duration) -> PlantRun {
    finish_plant(spawn_plant(endpoint, args), timeout)
}

/// Runs `wmr-eval` for one scenario and controller, writing its CSV to `csv`.
pub fn run_eval(scenario: &Path, controller: &str, csv: &Path) -> Value {
    let out = Command::new(bin("wmr-eval"))
        .arg("--scenario")
        .arg(scenario)
        .args(["--controller", controller, "--json", "--csv"])
        .arg(csv)
        .output()
        .expect("run wmr-eval");
    assert!(out.status.success(), "wmr-eval failed: {out:?}");
    let stdout = String::from_utf8(out.stdout).unwrap();
    serde_json::from_str(stdout.lines().last().unwrap()).expect("wmr-eval JSON")
}

/// The `tau_l`, `tau_r` columns of a CSV written by `wmr-eval` / `wmr-plant`, as exact bits.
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

/// Writes a service configuration whose `[controller]` is what `scenario` prescribes for
/// `controller` (so the service runs exactly what `wmr-eval` runs), with `service` extras.
pub fn service_config(
    dir: &Path,
    scenario_file: &Path,
    controller: &str,
    service: &str,
) -> PathBuf {
    let scenario = wmr_sim::Scenario::load(scenario_file).expect("scenario");
    let kind: wmr_control::ControllerKind = controller.parse().expect("controller kind");
    let cfg = scenario.controller_config(kind);
    let mut doc = toml::Table::new();
    let service: toml::Table = toml::from_str(service).expect("service table");
    doc.insert("service".into(), toml::Value::Table(service));
    doc.insert(
        "controller".into(),
        toml::Value::try_from(&cfg).expect("controller config as TOML"),
    );
    let path = dir.join(format!("{}-{controller}.toml", scenario.name));
    std::fs::write(&path, toml::to_string(&doc).unwrap()).unwrap();
    path
}

/// A number inside a JSON summary, by path like `max_abs.y_e`.
pub fn num(v: &Value, path: &str) -> f64 {
    let mut cur = v;
    for part in path.split('.') {
        cur = &cur[part];
    }
    cur.as_f64()
        .unwrap_or_else(|| panic!("{path} missing in {v}"))
}

/// A test's own Zenoh session on the controller's endpoint, recording what the controller
/// publishes for one robot (arrival time and decoded message).
pub struct Observer {
    /// The tokio runtime the session lives on.
    pub rt: tokio::runtime::Runtime,
    /// The session.
    pub session: zenoh::Session,
    /// Torque commands received.
    pub torques: std::sync::Arc<std::sync::Mutex<Vec<(Instant, wmr_protocol::TorqueCommand)>>>,
    /// Status messages received.
    pub statuses: std::sync::Arc<std::sync::Mutex<Vec<(Instant, wmr_protocol::ControllerStatus)>>>,
    _subs: Vec<zenoh::pubsub::Subscriber<()>>,
}

impl Observer {
    /// Connects to `endpoint` and subscribes to `robot`'s torque and status.
    pub fn connect(endpoint: &str, robot: &str) -> Observer {
        use wmr_protocol::{decode, keys};
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .enable_all()
            .build()
            .unwrap();
        let args = wmr_link::ZenohArgs {
            zenoh_connect: vec![endpoint.to_string()],
            ..Default::default()
        };
        let session = rt
            .block_on(wmr_link::open_session(&args, wmr_link::Role::Client))
            .expect("test session");
        let torques = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let statuses = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let (t, s) = (torques.clone(), statuses.clone());
        let subs = rt.block_on(async {
            let a = session
                .declare_subscriber(keys::torque(robot))
                .callback(move |x| {
                    if let Ok(m) = decode(&x.payload().to_bytes()) {
                        t.lock().unwrap().push((Instant::now(), m));
                    }
                })
                .await
                .unwrap();
            let b = session
                .declare_subscriber(keys::status(robot))
                .callback(move |x| {
                    if let Ok(m) = decode(&x.payload().to_bytes()) {
                        s.lock().unwrap().push((Instant::now(), m));
                    }
                })
                .await
                .unwrap();
            vec![a, b]
        });
        Observer {
            rt,
            session,
            torques,
            statuses,
            _subs: subs,
        }
    }

    /// Queries the controller's `config` queryable for `robot` and parses the JSON reply.
    pub fn query_config(&self, robot: &str) -> Value {
        self.rt.block_on(async {
            let replies = self
                .session
                .get(wmr_protocol::keys::config(robot))
                .timeout(Duration::from_secs(5))
                .await
                .expect("query");
            let reply = replies.recv_async().await.expect("a reply");
            let sample = reply.result().expect("ok reply");
            serde_json::from_slice(&sample.payload().to_bytes()).expect("JSON reply")
        })
    }

    /// Waits until `pred` holds for the torques received, at most `timeout`.
    pub fn wait_torques(
        &self,
        timeout: Duration,
        pred: impl Fn(&[(Instant, wmr_protocol::TorqueCommand)]) -> bool,
    ) -> bool {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if pred(&self.torques.lock().unwrap()) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        false
    }
}
