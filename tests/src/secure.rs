//! Helpers for the deployment tests with a real Zenoh router (`zenohd`), mutual TLS and
//! access control: finding `zenohd`, generating the test certificates with
//! `scripts/gen-certs.sh`, instantiating the example configurations of `deploy/zenoh/`
//! (their `${CERTS}` placeholder replaced by the scratch certificate directory), and opening
//! Zenoh sessions in the test process under a role's certificate.

use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use wmr_loop::procs::{workspace_root, Proc};
use wmr_protocol::{decode, TorqueCommand};
use zenoh::Wait;

/// The version of `zenohd` the configurations are written for (the zenoh crate's).
pub const ZENOHD_VERSION: &str = "1.10.2";

/// The `zenohd` binary: `$WMR_ZENOHD`, else `zenohd` on `PATH`, else `~/.cargo/bin/zenohd`.
/// Panics (the test fails, it is never skipped) when there is none or it is another version.
pub fn zenohd() -> PathBuf {
    let mut candidates = vec![];
    if let Some(p) = std::env::var_os("WMR_ZENOHD") {
        candidates.push(PathBuf::from(p));
    }
    if let Some(path) = std::env::var_os("PATH") {
        candidates.extend(std::env::split_paths(&path).map(|d| d.join("zenohd")));
    }
    if let Some(home) = std::env::var_os("HOME") {
        candidates.push(Path::new(&home).join(".cargo/bin/zenohd"));
    }
    let found = candidates.into_iter().find(|p| p.is_file());
    let Some(z) = found else {
        panic!(
            "zenohd not found (looked at $WMR_ZENOHD, PATH, ~/.cargo/bin): install it with \
             scripts/install-zenohd.sh (zenohd {ZENOHD_VERSION}), or set WMR_ZENOHD"
        );
    };
    let out = Command::new(&z)
        .arg("--version")
        .output()
        .unwrap_or_else(|e| panic!("run {} --version: {e}", z.display()));
    let v =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(
        v.contains(ZENOHD_VERSION),
        "{} reports {v:?}, not {ZENOHD_VERSION}: run scripts/install-zenohd.sh",
        z.display()
    );
    z
}

/// Generates the test CA and role certificates into `dir/certs` with `scripts/gen-certs.sh`.
pub fn gen_certs(dir: &Path) -> PathBuf {
    let certs = dir.join("certs");
    let out = Command::new(workspace_root().join("scripts/gen-certs.sh"))
        .arg(&certs)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .output()
        .expect("run scripts/gen-certs.sh");
    assert!(
        out.status.success(),
        "gen-certs.sh failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    certs
}

/// The text of `deploy/zenoh/<name>.json5` with `${CERTS}` replaced by `certs` and each
/// `(from, to)` of `edits` applied (each `from` must occur).
pub fn deploy_text(name: &str, certs: &Path, edits: &[(&str, &str)]) -> String {
    let file = workspace_root().join(format!("deploy/zenoh/{name}.json5"));
    let mut text =
        std::fs::read_to_string(&file).unwrap_or_else(|e| panic!("read {}: {e}", file.display()));
    assert!(
        text.contains("${CERTS}"),
        "{name}: no ${{CERTS}} placeholder"
    );
    text = text.replace("${CERTS}", certs.to_str().expect("UTF-8 path"));
    for (from, to) in edits {
        assert!(text.contains(from), "{name}: {from:?} not found");
        text = text.replace(from, to);
    }
    text
}

/// [`deploy_text`] written to `dir/<out>.json5`; returns the file.
pub fn deploy_config(
    name: &str,
    certs: &Path,
    dir: &Path,
    out: &str,
    edits: &[(&str, &str)],
) -> PathBuf {
    let path = dir.join(format!("{out}.json5"));
    std::fs::write(&path, deploy_text(name, certs, edits)).expect("write zenoh config");
    path
}

/// The edit of `router.json5` that turns its access control off (the control case).
pub const ACL_OFF: (&str, &str) = (
    "access_control: {\n    enabled: true,",
    "access_control: {\n    enabled: false,",
);

/// A client configuration of the test process: `deploy/zenoh/<role>.json5` (for roles that
/// have one; others take `dashboard.json5` with the certificate files of `cert`, or no client
/// certificate when `cert` is None), connecting to `endpoint`, trusting `ca` (a file name in
/// `certs`), with a connect timeout of `timeout_ms`.
pub fn client_config(
    certs: &Path,
    cert: Option<&str>,
    ca: &str,
    endpoint: &str,
    timeout_ms: u64,
) -> zenoh::Config {
    let mut text = deploy_text("dashboard", certs, &[]);
    let c = certs.to_str().expect("UTF-8 path");
    text = text.replace(&format!("{c}/ca.pem"), &format!("{c}/{ca}"));
    match cert {
        Some(role) => {
            text = text
                .replace(&format!("{c}/dashboard.pem"), &format!("{c}/{role}.pem"))
                .replace(&format!("{c}/dashboard.key"), &format!("{c}/{role}.key"));
        }
        None => {
            text = text
                .lines()
                .filter(|l| {
                    !["connect_certificate", "connect_private_key", "enable_mtls"]
                        .iter()
                        .any(|k| l.contains(k))
                })
                .collect::<Vec<_>>()
                .join("\n");
        }
    }
    let mut config: zenoh::Config = json5_config(&text);
    config
        .insert_json5("connect/endpoints", &format!("[{endpoint:?}]"))
        .expect("endpoint");
    config
        .insert_json5("connect/timeout_ms", &timeout_ms.to_string())
        .expect("timeout");
    config
}

fn json5_config(text: &str) -> zenoh::Config {
    let file = std::env::temp_dir().join(format!(
        "wmr-zenoh-{}-{}.json5",
        std::process::id(),
        SEQ.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::write(&file, text).expect("write config");
    let c = zenoh::Config::from_file(&file).unwrap_or_else(|e| panic!("zenoh config: {e}"));
    let _ = std::fs::remove_file(&file);
    c
}

static SEQ: AtomicU64 = AtomicU64::new(0);

/// Opens a session (blocking).
pub fn open(config: zenoh::Config) -> zenoh::Result<zenoh::Session> {
    zenoh::open(config).wait()
}

/// `zenohd -c config -l listen` started through `prefix` (e.g. `["ip", "netns", "exec", NS]`),
/// log to stderr at `warn`.
pub fn start_zenohd(prefix: &[&str], config: &Path, listen: &[&str]) -> Proc {
    let z = zenohd();
    let mut cmd = match prefix.split_first() {
        Some((first, rest)) => {
            let mut c = Command::new(first);
            c.args(rest).arg(&z);
            c
        }
        None => Command::new(&z),
    };
    cmd.arg("-c").arg(config);
    for l in listen {
        cmd.args(["-l", l]);
    }
    Proc::spawn(
        "zenohd",
        cmd.env("RUST_LOG", "warn")
            .stdout(Stdio::null())
            .stderr(Stdio::inherit()),
    )
}

/// Waits until something accepts TCP connections at `addr`; false after `timeout`.
pub fn wait_listening(addr: SocketAddr, timeout: Duration) -> bool {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        if TcpStream::connect_timeout(&addr, Duration::from_millis(200)).is_ok() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

/// Waits until a router serves QUIC with mutual TLS at `endpoint`: a `dashboard` session
/// (Zenoh retries its connection every 50 ms up to the timeout) opens. A UDP listener cannot
/// be probed the way [`wait_listening`] probes TCP.
pub fn wait_serving(certs: &Path, endpoint: &str, timeout: Duration) -> bool {
    let config = client_config(
        certs,
        Some("dashboard"),
        "ca.pem",
        endpoint,
        timeout.as_millis() as u64,
    );
    match open(config) {
        Ok(s) => {
            let _ = s.close().wait();
            true
        }
        Err(_) => false,
    }
}

/// A free UDP port on loopback, as a `quic/` endpoint.
pub fn free_quic_endpoint() -> String {
    let s = std::net::UdpSocket::bind("127.0.0.1:0").expect("bind a free UDP port");
    let port = s.local_addr().expect("address").port();
    format!("quic/127.0.0.1:{port}")
}

/// Waits until a liveliness token matching `key` is visible to `session`.
pub fn wait_alive(session: &zenoh::Session, key: &str, timeout: Duration) -> bool {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        if let Ok(replies) = session
            .liveliness()
            .get(key)
            .timeout(Duration::from_millis(500))
            .wait()
        {
            if replies.recv().is_ok() {
                return true;
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

/// The controller's config reply for `robot` (JSON), if one came within `timeout`.
pub fn query_config(
    session: &zenoh::Session,
    robot: &str,
    timeout: Duration,
) -> Option<serde_json::Value> {
    let replies = session
        .get(format!("wmr/{robot}/config"))
        .timeout(timeout)
        .wait()
        .ok()?;
    let reply = replies.recv().ok()?;
    let sample = reply.result().ok()?;
    serde_json::from_slice(&sample.payload().to_bytes()).ok()
}

/// A subscriber that counts the samples on its key, and the torque commands among them
/// with a given sequence number.
pub struct Counter {
    /// Samples received.
    pub samples: Arc<AtomicU64>,
    /// Torque commands received, decoded.
    pub torques: Arc<Mutex<Vec<TorqueCommand>>>,
    _sub: zenoh::pubsub::Subscriber<()>,
}

impl Counter {
    /// Subscribes `session` to `key`.
    pub fn new(session: &zenoh::Session, key: &str) -> Counter {
        let samples = Arc::new(AtomicU64::new(0));
        let torques: Arc<Mutex<Vec<TorqueCommand>>> = Arc::default();
        let (s, t) = (samples.clone(), torques.clone());
        let sub = session
            .declare_subscriber(key.to_string())
            .callback(move |sample| {
                s.fetch_add(1, Ordering::Relaxed);
                if let Ok(cmd) = decode::<TorqueCommand>(&sample.payload().to_bytes()) {
                    t.lock().unwrap_or_else(|p| p.into_inner()).push(cmd);
                }
            })
            .wait()
            .expect("declare subscriber");
        Counter {
            samples,
            torques,
            _sub: sub,
        }
    }

    /// Samples so far.
    pub fn count(&self) -> u64 {
        self.samples.load(Ordering::Relaxed)
    }

    /// Torque commands so far answering sample `seq`.
    pub fn torques_for(&self, seq: u64) -> usize {
        self.torques
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .iter()
            .filter(|c| c.seq == seq)
            .count()
    }

    /// Torque commands so far not answering sample `seq` (e.g. all but a session's own puts,
    /// which Zenoh also delivers to the same session's subscribers).
    pub fn torques_not_for(&self, seq: u64) -> usize {
        self.torques
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .iter()
            .filter(|c| c.seq != seq)
            .count()
    }

    /// Waits until `pred(count)` holds; false after `timeout`.
    pub fn wait(&self, timeout: Duration, pred: impl Fn(u64) -> bool) -> bool {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if pred(self.count()) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        pred(self.count())
    }
}

/// The sum of every rejection counter in a controller's `counters` JSON (all but
/// `sensor_accepted`, `reference_accepted`, `sensor_duplicate`).
pub fn rejections(counters: &serde_json::Value) -> u64 {
    counters
        .as_object()
        .expect("counters object")
        .iter()
        .filter(|(k, _)| {
            !matches!(
                k.as_str(),
                "sensor_accepted" | "reference_accepted" | "sensor_duplicate"
            )
        })
        .map(|(_, v)| v.as_u64().unwrap_or(0))
        .sum()
}
