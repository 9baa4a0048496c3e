//! Zenoh session set-up shared by every wmr-slip process.
//!
//! All processes (controller, plant, latency bench, demo) open their session through
//! [`open_session`], so they agree on the defaults that make a single machine work with no
//! router: peer mode, multicast scouting off, TCP on loopback, the controller listening on a
//! well-known port ([`DEFAULT_ENDPOINT`]) and everyone else connecting to it (gossip scouting
//! then lets the other peers find each other), shared memory off. `--zenoh-config FILE`
//! replaces all of this with any Zenoh JSON5 configuration for other deployments.
//!
//! Safe by default off the machine: an endpoint that is not on loopback (or a Unix socket)
//! must be `quic/` (QUIC: TLS 1.3 with mutual authentication, with access control at the
//! router: `docs/deployment.md`, `deploy/zenoh/`); a plain `tcp/` or `udp/` endpoint on a
//! network address is refused unless `--zenoh-insecure` says so ([`check_endpoints`]).
//! Zenoh's `tls/` link is not built in and is refused with its reason: in zenoh 1.10 it
//! reads and writes one rustls stream from two tasks at once (eclipse-zenoh/zenoh#2557), which
//! corrupted memory and aborted our plant within seconds of a 1 kHz run. QUIC keeps the two
//! directions on separate streams.
//!
//! [`publisher`] declares every publisher with its stream's QoS ([`qos`]: the table of the
//! wire specification).

pub mod realtime;

use std::path::PathBuf;

use wmr_protocol::keys;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::Session;

/// Endpoint the controller listens on by default, and the others connect to.
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";

/// Logs to stderr, filtered by `RUST_LOG`, else by `default_filter` (e.g. `"warn"`): the one
/// logging set-up of every wmr-slip binary.
pub fn init_logging(default_filter: &str) {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default_filter)),
        )
        .with_writer(std::io::stderr)
        .init();
}

/// Which side of the default loopback set-up a process takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// Listens on [`DEFAULT_ENDPOINT`] (the controller service).
    Server,
    /// Connects to [`DEFAULT_ENDPOINT`] (plant, dashboard, benches).
    Client,
}

/// A transport profile: settings applied on top of the defaults or of `--zenoh-config`.
/// Every process of one deployment must use the same profile (Zenoh refuses a link between
/// a `lowlatency` and a regular transport).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Profile {
    /// Zenoh's regular unicast transport: per-priority queues drained by a transmit task, so
    /// the torque travels ahead of bulk traffic (`protocol/README.md`, QoS).
    #[default]
    Default,
    /// `transport/unicast/lowlatency`: the publishing thread writes to the link itself (no
    /// transmit-task wake-up, ~40 µs less per round trip here: `docs/performance.md`). Zenoh
    /// requires QoS off with it, so priorities are not applied: right for a link that carries
    /// only the control loop. `deploy/zenoh/lowlatency.json5` is the same for other peers.
    Lowlatency,
}

impl Profile {
    /// The name (as on the command line).
    pub fn name(self) -> &'static str {
        match self {
            Profile::Default => "default",
            Profile::Lowlatency => "lowlatency",
        }
    }

    /// Applies the profile to a configuration.
    pub fn apply(self, config: &mut zenoh::Config) -> Result<(), LinkError> {
        match self {
            Profile::Default => Ok(()),
            Profile::Lowlatency => {
                set(config, "transport/unicast/lowlatency", "true")?;
                set(config, "transport/unicast/qos/enabled", "false")
            }
        }
    }
}

/// Zenoh options common to every binary's command line.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ZenohArgs {
    /// Zenoh JSON5 configuration file; replaces the loopback defaults entirely.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// Endpoint(s) to listen on, e.g. tcp/127.0.0.1:7447 or unixsock-stream//tmp/wmr.sock.
    #[arg(long, value_name = "ENDPOINT")]
    pub zenoh_listen: Vec<String>,
    /// Endpoint(s) to connect to.
    #[arg(long, value_name = "ENDPOINT")]
    pub zenoh_connect: Vec<String>,
    /// Allow unencrypted, unauthenticated endpoints on network (non-loopback) addresses.
    #[arg(long)]
    pub zenoh_insecure: bool,
    /// Transport profile, on top of the defaults or of --zenoh-config (every process of a
    /// deployment must use the same).
    #[arg(long, value_enum, default_value = "default")]
    pub zenoh_profile: Profile,
}

/// Why a session could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The configuration file or an option was not accepted by Zenoh.
    #[error("zenoh configuration: {0}")]
    Config(String),
    /// Zenoh failed to open the session.
    #[error("zenoh session: {0}")]
    Open(String),
}

fn set(config: &mut zenoh::Config, key: &str, json5: &str) -> Result<(), LinkError> {
    config
        .insert_json5(key, json5)
        .map_err(|e| LinkError::Config(format!("{key} = {json5}: {e}")))
}

fn endpoints_json(endpoints: &[String]) -> String {
    let quoted: Vec<String> = endpoints.iter().map(|e| format!("{e:?}")).collect();
    format!("[{}]", quoted.join(","))
}

/// Builds the Zenoh configuration for `role` from the command-line options.
pub fn zenoh_config(args: &ZenohArgs, role: Role) -> Result<zenoh::Config, LinkError> {
    let mut config = match &args.zenoh_config {
        Some(path) => zenoh::Config::from_file(path)
            .map_err(|e| LinkError::Config(format!("{}: {e}", path.display())))?,
        None => {
            let mut c = zenoh::Config::default();
            set(&mut c, "mode", "\"peer\"")?;
            set(&mut c, "scouting/multicast/enabled", "false")?;
            // Reconnect quickly when a peer restarts (default backoff is 1 s to 4 s).
            set(
                &mut c,
                "connect/retry",
                "{ period_init_ms: 50, period_max_ms: 250, period_increase_factor: 2 }",
            )?;
            set(&mut c, "connect/timeout_ms", "500")?;
            // Room for 16 express messages per link on the real-time queue (default 2), so a
            // burst (reference + sample + truth) on a briefly descheduled sender waits for a
            // slot instead of being dropped after `wait_before_drop` (1 ms).
            set(&mut c, "transport/link/tx/queue/size/real_time", "16")?;
            // Shared memory only where configured: a peer's large payloads would otherwise
            // stay mapped in this process after it disconnects.
            set(&mut c, "transport/shared_memory/enabled", "false")?;
            let (listen, connect) = match role {
                Role::Server => (vec![DEFAULT_ENDPOINT.to_string()], vec![]),
                Role::Client => (
                    vec!["tcp/127.0.0.1:0".to_string()],
                    vec![DEFAULT_ENDPOINT.to_string()],
                ),
            };
            set(&mut c, "listen/endpoints", &endpoints_json(&listen))?;
            set(&mut c, "connect/endpoints", &endpoints_json(&connect))?;
            c
        }
    };
    args.zenoh_profile.apply(&mut config)?;
    if !args.zenoh_listen.is_empty() {
        set(
            &mut config,
            "listen/endpoints",
            &endpoints_json(&args.zenoh_listen),
        )?;
    }
    if !args.zenoh_connect.is_empty() {
        set(
            &mut config,
            "connect/endpoints",
            &endpoints_json(&args.zenoh_connect),
        )?;
    }
    if !args.zenoh_insecure {
        let mode: String = config
            .get_json("mode")
            .ok()
            .and_then(|j| serde_json::from_str(&j).ok())
            .unwrap_or_else(|| "peer".into());
        // A client listens on nothing, whatever the (default) listen endpoints say.
        let keys: &[&str] = if mode == "client" {
            &["connect/endpoints"]
        } else {
            &["listen/endpoints", "connect/endpoints"]
        };
        for key in keys {
            let json = config.get_json(key).unwrap_or_default();
            let value: serde_json::Value = serde_json::from_str(&json).unwrap_or_default();
            // Per-mode lists: only the active mode's.
            let active = match &value {
                serde_json::Value::Object(m) => m.get(&mode).cloned().unwrap_or_default(),
                v => v.clone(),
            };
            check_endpoints(&active).map_err(|e| LinkError::Config(format!("{key}: {e}")))?;
        }
    }
    Ok(config)
}

/// Whether an endpoint stays on this machine: a Unix socket, or an IP endpoint on a loopback
/// address (`127.0.0.0/8`, `::1`, `localhost`).
pub fn is_local(endpoint: &str) -> bool {
    let Some((proto, rest)) = endpoint.split_once('/') else {
        return false;
    };
    if proto.starts_with("unixsock") {
        return true;
    }
    // Drop `?config` / `#metadata`, then the port.
    let addr = rest.split(['?', '#']).next().unwrap_or_default();
    let host = match addr.rsplit_once(':') {
        Some((h, _)) => h.trim_start_matches('[').trim_end_matches(']'),
        None => addr,
    };
    host == "localhost"
        || host
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
}

/// Refuses, in the endpoints of a configuration (a list, or per-mode lists), any endpoint
/// that leaves the machine without TLS, and any `tls/` endpoint (see the module doc).
pub fn check_endpoints(value: &serde_json::Value) -> Result<(), String> {
    match value {
        serde_json::Value::String(ep) => {
            if ep.starts_with("tls/") {
                Err(format!(
                    "endpoint {ep:?}: zenoh's tls/ link is unsound in zenoh 1.10 (concurrent \
                     use of one TLS stream, eclipse-zenoh/zenoh#2557) and not built in: use \
                     quic/ with the same certificates (docs/deployment.md)"
                ))
            } else if is_local(ep) || ep.starts_with("quic/") {
                Ok(())
            } else {
                Err(format!(
                    "endpoint {ep:?} leaves this machine without TLS: use a quic/ endpoint \
                     with certificates and access control (docs/deployment.md, \
                     deploy/zenoh/), or pass --zenoh-insecure"
                ))
            }
        }
        serde_json::Value::Array(v) => v.iter().try_for_each(check_endpoints),
        serde_json::Value::Object(m) => m.values().try_for_each(check_endpoints),
        _ => Ok(()),
    }
}

/// Opens a Zenoh session for `role` with the command-line options.
pub async fn open_session(args: &ZenohArgs, role: Role) -> Result<Session, LinkError> {
    let config = zenoh_config(args, role)?;
    let session = zenoh::open(config)
        .await
        .map_err(|e| LinkError::Open(e.to_string()))?;
    tracing::info!(zid = %session.zid(), "zenoh session open");
    Ok(session)
}

/// The streams a wmr-slip process publishes, each with one QoS (the table in
/// `protocol/README.md`, checked against [`qos`] by a test).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// `sensors`: base → controller.
    Sensors,
    /// `reference`: planner → controller.
    Reference,
    /// `torque`: controller → base.
    Torque,
    /// `wheel_speed`: controller → a base with its own wheel-speed loop (output mode
    /// `velocity`).
    WheelSpeed,
    /// `slip`: controller → anyone.
    Slip,
    /// `status`: controller → anyone.
    Status,
    /// `truth`: simulator → dashboards.
    Truth,
}

impl Stream {
    /// Every stream.
    pub const ALL: [Stream; 7] = [
        Stream::Sensors,
        Stream::Reference,
        Stream::Torque,
        Stream::WheelSpeed,
        Stream::Slip,
        Stream::Status,
        Stream::Truth,
    ];

    /// Its key for `robot`.
    pub fn key(self, robot: &str) -> String {
        match self {
            Stream::Sensors => keys::sensors(robot),
            Stream::Reference => keys::reference(robot),
            Stream::Torque => keys::torque(robot),
            Stream::WheelSpeed => keys::wheel_speed(robot),
            Stream::Slip => keys::slip(robot),
            Stream::Status => keys::status(robot),
            Stream::Truth => keys::truth(robot),
        }
    }

    /// The key's last segment (`sensors`, `torque`, …).
    pub fn name(self) -> &'static str {
        match self {
            Stream::Sensors => "sensors",
            Stream::Reference => "reference",
            Stream::Torque => "torque",
            Stream::WheelSpeed => "wheel_speed",
            Stream::Slip => "slip",
            Stream::Status => "status",
            Stream::Truth => "truth",
        }
    }
}

/// Quality of service of a publisher.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Zenoh priority.
    pub priority: Priority,
    /// Sent at once, not batched.
    pub express: bool,
    /// What a congested link does with it.
    pub congestion: CongestionControl,
}

/// The QoS of each stream. The control loop's messages (sensor sample, torque, slip, truth)
/// are express, real-time and dropped rather than blocked when congested (a late command is
/// worth nothing; the next one follows in a period). Status and references are never dropped
/// (a reference is published ahead of its time, so a lost one would be missed at its sample).
pub fn qos(stream: Stream) -> Qos {
    let (priority, express, congestion) = match stream {
        Stream::Sensors | Stream::Torque | Stream::WheelSpeed | Stream::Slip | Stream::Truth => {
            (Priority::RealTime, true, CongestionControl::Drop)
        }
        Stream::Reference | Stream::Status => (Priority::Data, false, CongestionControl::Block),
    };
    Qos {
        priority,
        express,
        congestion,
    }
}

/// Declares the publisher of `stream` for `robot` with its QoS ([`qos`]).
pub async fn publisher(
    session: &Session,
    stream: Stream,
    robot: &str,
) -> Result<zenoh::pubsub::Publisher<'static>, LinkError> {
    let q = qos(stream);
    session
        .declare_publisher(stream.key(robot))
        .priority(q.priority)
        .express(q.express)
        .congestion_control(q.congestion)
        .await
        .map_err(|e| LinkError::Open(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_config_is_peer_without_multicast() {
        let c = zenoh_config(&ZenohArgs::default(), Role::Server).unwrap();
        let json = format!("{c}");
        assert!(json.contains("\"peer\""), "{json}");
        assert!(json.contains(DEFAULT_ENDPOINT), "{json}");
    }

    #[test]
    fn options_override_endpoints() {
        let args = ZenohArgs {
            zenoh_listen: vec!["tcp/127.0.0.1:17000".into()],
            ..Default::default()
        };
        let c = zenoh_config(&args, Role::Server).unwrap();
        assert!(format!("{c}").contains("17000"));
    }

    #[test]
    fn network_endpoints_need_tls_unless_insecure() {
        assert!(is_local("tcp/127.0.0.1:7447"));
        assert!(is_local("tcp/[::1]:7447"));
        assert!(is_local("tcp/localhost:7447"));
        assert!(is_local("unixsock-stream//tmp/wmr.sock"));
        assert!(!is_local("tcp/10.0.0.2:7447"));
        assert!(!is_local("tcp/0.0.0.0:7447"));
        let args = ZenohArgs {
            zenoh_listen: vec!["tcp/0.0.0.0:7447".into()],
            ..Default::default()
        };
        let e = zenoh_config(&args, Role::Server).unwrap_err();
        assert!(e.to_string().contains("without TLS"), "{e}");
        let args = ZenohArgs {
            zenoh_insecure: true,
            ..args
        };
        assert!(zenoh_config(&args, Role::Server).is_ok());
        let args = ZenohArgs {
            zenoh_connect: vec!["quic/10.0.0.2:7447".into()],
            ..Default::default()
        };
        assert!(zenoh_config(&args, Role::Client).is_ok());
        let tls = check_endpoints(&serde_json::json!(["tls/10.0.0.2:7447"])).unwrap_err();
        assert!(tls.contains("zenoh#2557") && tls.contains("quic/"), "{tls}");
        let per_mode = serde_json::json!({"router": ["tcp/192.168.1.2:7447"], "peer": []});
        assert!(check_endpoints(&per_mode).is_err());
    }

    #[test]
    fn the_lowlatency_profile_is_the_shipped_file_and_applies_over_a_file() {
        let get = |c: &zenoh::Config, k: &str| c.get_json(k).unwrap();
        let args = ZenohArgs {
            zenoh_profile: Profile::Lowlatency,
            ..Default::default()
        };
        let built = zenoh_config(&args, Role::Client).unwrap();
        let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../deploy/zenoh/lowlatency.json5");
        let shipped = zenoh::Config::from_file(&file).unwrap();
        for key in [
            "transport/unicast/lowlatency",
            "transport/unicast/qos/enabled",
            "transport/shared_memory/enabled",
            "scouting/multicast/enabled",
            "mode",
        ] {
            assert_eq!(get(&built, key), get(&shipped, key), "{key}");
        }
        assert_eq!(get(&built, "transport/unicast/lowlatency"), "true");
        // On top of a file too (here the shipped one, with the default profile: unchanged).
        let over = ZenohArgs {
            zenoh_config: Some(file),
            ..Default::default()
        };
        let c = zenoh_config(&over, Role::Client).unwrap();
        assert_eq!(get(&c, "transport/unicast/lowlatency"), "true");
        assert_eq!(
            get(
                &zenoh_config(&ZenohArgs::default(), Role::Client).unwrap(),
                "transport/unicast/lowlatency"
            ),
            "false"
        );
    }

    #[test]
    fn a_missing_config_file_is_a_clear_error() {
        let args = ZenohArgs {
            zenoh_config: Some("/nonexistent/zenoh.json5".into()),
            ..Default::default()
        };
        let e = zenoh_config(&args, Role::Client).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/zenoh.json5"), "{e}");
    }

    /// The QoS table of `protocol/README.md` is what [`qos`] gives every stream.
    #[test]
    fn the_specs_qos_table_is_the_code() {
        let spec = std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../protocol/README.md"),
        )
        .unwrap();
        let rows: Vec<Vec<String>> = spec
            .lines()
            .skip_while(|l| !l.starts_with("| stream "))
            .skip(2)
            .take_while(|l| l.starts_with('|'))
            .map(|l| {
                l.trim_matches('|')
                    .split('|')
                    .map(|c| c.trim().trim_matches('`').to_string())
                    .collect()
            })
            .collect();
        assert_eq!(
            rows.len(),
            Stream::ALL.len(),
            "one row per stream: {rows:?}"
        );
        for s in Stream::ALL {
            let row = rows
                .iter()
                .find(|r| r[0] == s.name())
                .unwrap_or_else(|| panic!("no row for {}", s.name()));
            let q = qos(s);
            assert_eq!(row[1], format!("{:?}", q.priority), "{} priority", s.name());
            assert_eq!(
                row[2],
                if q.express { "yes" } else { "no" },
                "{} express",
                s.name()
            );
            assert_eq!(
                row[3],
                format!("{:?}", q.congestion),
                "{} congestion",
                s.name()
            );
        }
    }
}
