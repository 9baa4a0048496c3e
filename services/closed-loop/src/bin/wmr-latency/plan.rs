//! Where every process of one run listens, on the chosen transport, and the Zenoh options
//! each gets: free loopback ports (`procs::free_endpoint`) or Unix sockets in the run's
//! scratch directory, the shared-memory configuration file for `--transport shm`, and this
//! process's session configuration (the plant's kind, connected to the controller and the
//! echo process). The scratch directory is removed when the plan is dropped.

use std::path::PathBuf;

use wmr_link::{zenoh_config, Profile, Role, DEFAULT_ENDPOINT};
use wmr_loop::procs::{free_endpoint, scratch_dir};

use crate::cli::{Args, Transport};

/// Zenoh configuration of every process for `--transport shm`: the loopback defaults plus
/// the implicit shared-memory optimisation for payloads of any size.
const SHM_CONFIG: &str = r#"{
  mode: "peer",
  scouting: { multicast: { enabled: false } },
  connect: { timeout_ms: 500, retry: { period_init_ms: 50, period_max_ms: 250, period_increase_factor: 2 } },
  transport: { shared_memory: { enabled: true, mode: "init",
    transport_optimization: { enabled: true, pool_size: 16777216, message_size_threshold: 1 } } },
}
"#;

/// The endpoints and configuration files of one run.
pub struct Plan {
    /// Scratch directory (sockets, configuration files); removed on drop.
    pub dir: PathBuf,
    pub transport: Transport,
    /// Transport profile of every process of this plan.
    pub profile: Profile,
    /// Endpoint the controller started here listens on (None with --connect).
    pub controller_listen: Option<String>,
    /// Endpoint the planner listens on.
    pub planner_listen: String,
    /// Endpoint the raw ping-pong's echo process listens on.
    pub pong_listen: String,
    /// Zenoh JSON5 file for every process (shm), or the user's `--zenoh-config`.
    pub zenoh_config: Option<PathBuf>,
    /// Endpoint of the controller as the planner and the liveliness watcher reach it.
    pub controller_endpoint: String,
}

impl Plan {
    /// Picks the endpoints of a run with `profile` (`tag` makes the scratch directory unique).
    pub fn new(args: &Args, tag: &str, profile: Profile) -> Result<Plan, String> {
        let dir = scratch_dir(&format!("latency-{tag}"));
        let mut zenoh_config = args.zenoh.zenoh_config.clone();
        if args.transport == Transport::Shm && zenoh_config.is_none() {
            let f = dir.join("shm.json5");
            std::fs::write(&f, SHM_CONFIG).map_err(|e| format!("{}: {e}", f.display()))?;
            zenoh_config = Some(f);
        }
        let endpoint = |name: &str| match args.transport {
            Transport::Tcp | Transport::Shm => free_endpoint(),
            Transport::Unix => format!(
                "unixsock-stream/{}",
                dir.join(format!("{name}.sock")).display()
            ),
        };
        let controller_listen = (!args.connect).then(|| endpoint("controller"));
        let controller_endpoint = match &controller_listen {
            Some(ep) => ep.clone(),
            None => args
                .zenoh
                .zenoh_connect
                .first()
                .cloned()
                .unwrap_or_else(|| DEFAULT_ENDPOINT.to_string()),
        };
        Ok(Plan {
            transport: args.transport,
            profile,
            planner_listen: endpoint("planner"),
            pong_listen: endpoint("pong"),
            controller_listen,
            controller_endpoint,
            zenoh_config,
            dir,
        })
    }

    /// `--zenoh-config FILE` for a child process, if the run has one, and the profile.
    pub fn child_zenoh_args(&self) -> Vec<String> {
        let mut a = match &self.zenoh_config {
            Some(f) => vec!["--zenoh-config".into(), f.display().to_string()],
            None => Vec::new(),
        };
        a.extend(["--zenoh-profile".into(), self.profile.name().into()]);
        a
    }

    /// The socket files the children listen on (Unix transport only).
    pub fn sockets(&self) -> Vec<PathBuf> {
        let mut eps = vec![&self.pong_listen];
        eps.extend(self.controller_listen.as_ref());
        eps.into_iter()
            .filter_map(|ep| ep.strip_prefix("unixsock-stream/"))
            .map(PathBuf::from)
            .collect()
    }

    /// This process's session: a client of the controller and of the echo process; with a
    /// transport other than tcp it listens on nothing, so only that transport is used.
    pub fn session_config(&self, args: &Args) -> Result<zenoh::Config, String> {
        let mut z = args.zenoh.clone();
        z.zenoh_config = self.zenoh_config.clone();
        z.zenoh_profile = self.profile;
        match &self.controller_listen {
            Some(ep) => z.zenoh_connect = vec![ep.clone()],
            None if z.zenoh_connect.is_empty() && z.zenoh_config.is_none() => {
                z.zenoh_connect.push(DEFAULT_ENDPOINT.into());
            }
            None => {}
        }
        z.zenoh_connect.push(self.pong_listen.clone());
        let mut config = zenoh_config(&z, Role::Client).map_err(|e| e.to_string())?;
        if self.transport != Transport::Tcp {
            config
                .insert_json5("listen/endpoints", "[]")
                .map_err(|e| format!("zenoh config: {e}"))?;
        }
        Ok(config)
    }
}

impl Drop for Plan {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}
