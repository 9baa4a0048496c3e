//! The command line of `wmr-latency`: the bench's options, and the hidden ones of the echo
//! processes it starts as copies of itself.

use std::path::PathBuf;

use clap::{Parser, ValueEnum};
use serde::Serialize;
use wmr_control::ControllerKind;
use wmr_link::{Profile, ZenohArgs};

/// What carries the messages between the processes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Transport {
    /// TCP on 127.0.0.1 (ephemeral ports).
    Tcp,
    /// Unix domain stream sockets (`unixsock-stream/...`).
    Unix,
    /// TCP on 127.0.0.1 with Zenoh's implicit shared-memory transport optimisation forced on
    /// for every payload size (its default threshold is 3072 bytes).
    Shm,
}

#[derive(Debug, Parser)]
#[command(
    name = "wmr-latency",
    version,
    about = "wmr-slip round-trip latency (sensor sample -> torque) beside a raw Zenoh ping-pong"
)]
pub struct Args {
    /// Measured samples of each kind (after the warm-up).
    #[arg(long, default_value_t = 10_000)]
    pub samples: u64,
    /// Warm-up samples of each kind, not recorded.
    #[arg(long, default_value_t = 1_000)]
    pub warmup: u64,
    /// Ticks per second; each tick sends one loop sample and one raw ping.
    #[arg(long, default_value_t = 1000.0)]
    pub rate_hz: f64,
    /// Transport between the processes (ignored for the controller with --connect).
    #[arg(long, value_enum, default_value = "tcp")]
    pub transport: Transport,
    /// Use an already running controller (reached with the --zenoh-* options, default
    /// tcp/127.0.0.1:7447) instead of starting one. The planner is started here either way.
    #[arg(long)]
    pub connect: bool,
    /// Robot id of the loop (default: r1 with --connect, a per-run id otherwise).
    #[arg(long)]
    pub robot: Option<String>,
    /// The controller binary (default: wmr-controller beside this executable).
    #[arg(long, value_name = "FILE")]
    pub controller_bin: Option<PathBuf>,
    /// Controller service TOML config for the controller started here (its `service.robots`
    /// is overridden). Default: the scenario's controller (`--controller`) at the plant's period.
    #[arg(long, value_name = "FILE")]
    pub controller_config: Option<PathBuf>,
    /// Controller kind of the default config (without --controller-config).
    #[arg(long, default_value = "fwnn-smo")]
    pub controller: ControllerKind,
    /// Scenario TOML driving the loop, for the plant here and the planner
    /// (default: sim-plant/scenarios/paper-circle-slip.toml).
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Give up on one answer after this long [ms] (counted as lost).
    #[arg(long, default_value_t = 200)]
    pub answer_timeout_ms: u64,
    /// Show the child processes' logs (the controller's at info level; without it only its
    /// errors, and the planner's warnings).
    #[arg(long)]
    pub child_logs: bool,
    /// Print the result as one JSON object on the last stdout line.
    #[arg(long)]
    pub json: bool,
    /// Measure these transport profiles side by side in one run (e.g. default,lowlatency):
    /// a controller, planner and echo per profile, their ticks interleaved. Default: the
    /// one of --zenoh-profile.
    #[arg(long, value_enum, value_delimiter = ',')]
    pub profiles: Vec<Profile>,
    /// Also measure a plain kernel TCP ping-pong (std::net, TCP_NODELAY, blocking reads, same
    /// payload sizes) to a third process in the same run: the floor under Zenoh.
    #[arg(long)]
    pub kernel: bool,
    /// Run as the echo process of the raw ping-pong.
    #[arg(long, hide = true)]
    pub pong: bool,
    /// Run as the echo process of the kernel TCP ping-pong (prints its port).
    #[arg(long, hide = true)]
    pub pong_tcp: bool,
    /// Key suffix of the raw ping-pong (`wmr-latency/KEY/{ping,pong}`).
    #[arg(long, hide = true, default_value = "default")]
    pub pong_key: String,
    #[command(flatten)]
    pub zenoh: ZenohArgs,
}

impl Args {
    /// Checks the values clap cannot.
    pub fn validate(&self) -> Result<(), String> {
        if self.samples == 0 || !(self.rate_hz.is_finite() && self.rate_hz > 0.0) {
            return Err("--samples must be >= 1 and --rate-hz > 0".into());
        }
        let p = self.profiles();
        if (1..p.len()).any(|i| p[..i].contains(&p[i])) {
            return Err("--profiles: each profile once".into());
        }
        if self.connect && p.len() > 1 {
            return Err(
                "--profiles with several profiles starts its own controllers: not with --connect"
                    .into(),
            );
        }
        Ok(())
    }

    /// The profiles to measure, in order.
    pub fn profiles(&self) -> Vec<Profile> {
        if self.profiles.is_empty() {
            vec![self.zenoh.zenoh_profile]
        } else {
            self.profiles.clone()
        }
    }
}
