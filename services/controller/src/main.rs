//! `wmr-controller`: the controller service binary.
//!
//! ```text
//! wmr-controller --config services/controller/config/default.toml [--robot ID]... \
//!     [--controller fwnn-smo|fwnn|asmc|asmc-smo] [--zenoh-config FILE | --zenoh-listen EP ...]
//! ```
//! Runs until SIGINT or SIGTERM, then publishes a final zero torque per robot, writes the
//! checkpoints and exits 0. Refuses to start (exit 1) when another controller already serves
//! one of its robots, and stops (exit 1, after the final zero torque) when one started at the
//! same moment wins the tie. Logs go to stderr; filter them with `RUST_LOG`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use wmr_controller::config::ServiceConfig;
use wmr_controller::server::Service;
use wmr_link::{open_session, Role, ZenohArgs};

#[derive(Debug, Parser)]
#[command(
    name = "wmr-controller",
    version,
    about = "wmr-slip controller service"
)]
struct Args {
    /// Service configuration (TOML; required: it must give the base's torque limit,
    /// `controller.torque_limit`). `services/controller/config/default.toml` documents every key.
    #[arg(long, value_name = "FILE")]
    config: PathBuf,
    /// Robot id to serve (repeatable); replaces `service.robots`.
    #[arg(long = "robot", value_name = "ID")]
    robots: Vec<String>,
    /// Controller to run; replaces `controller.kind`.
    #[arg(long, value_name = "NAME")]
    controller: Option<String>,
    /// Checkpoint directory; replaces `service.checkpoint_dir`.
    #[arg(long, value_name = "DIR")]
    checkpoint_dir: Option<PathBuf>,
    #[command(flatten)]
    zenoh: ZenohArgs,
}

fn load(args: &Args) -> Result<ServiceConfig, String> {
    let mut config = ServiceConfig::load(&args.config).map_err(|e| e.to_string())?;
    if !args.robots.is_empty() {
        config.service.robots = args.robots.clone();
    }
    if let Some(name) = &args.controller {
        config.controller.kind = name.parse().map_err(|e| format!("--controller: {e}"))?;
    }
    if let Some(dir) = &args.checkpoint_dir {
        config.service.checkpoint_dir = dir.clone();
    }
    config.validate().map_err(|e| e.to_string())?;
    Ok(config)
}

async fn shutdown_signal() {
    let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
        .expect("SIGTERM handler");
    tokio::select! {
        _ = tokio::signal::ctrl_c() => tracing::info!("SIGINT: shutting down"),
        _ = term.recv() => tracing::info!("SIGTERM: shutting down"),
    }
}

fn main() -> ExitCode {
    wmr_link::init_logging("info,zenoh=warn");
    let args = Args::parse();
    let config = match load(&args) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("wmr-controller: {e}");
            return ExitCode::from(2);
        }
    };
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
    {
        Ok(r) => r,
        Err(e) => {
            eprintln!("wmr-controller: tokio runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    runtime.block_on(async {
        let session = match open_session(&args.zenoh, Role::Server).await {
            Ok(s) => s,
            Err(e) => {
                eprintln!("wmr-controller: {e}");
                return ExitCode::FAILURE;
            }
        };
        let mut service = match Service::start(session, config).await {
            Ok(s) => s,
            Err(e) => {
                eprintln!("wmr-controller: {e}");
                return ExitCode::FAILURE;
            }
        };
        let code = tokio::select! {
            _ = shutdown_signal() => ExitCode::SUCCESS,
            why = service.conflict() => {
                eprintln!("wmr-controller: {why}; stopping");
                ExitCode::FAILURE
            }
        };
        service.shutdown().await;
        code
    })
}
