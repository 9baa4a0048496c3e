//! `wmr-planner`: publish a scenario's reference path for one robot over Zenoh, on the robot's
//! clock.
//!
//! ```text
//! wmr-planner --scenario sim-plant/scenarios/paper-circle-slip.toml [--robot ID]
//!     [--zenoh-config FILE | --zenoh-connect EP ...]
//! ```
//! Reads the scenario's `[planner]` table. Learns the robot's clock from the controller's
//! status (`t_ns` of the last sample it stepped, 50 Hz; not from the 1 kHz sensor stream,
//! whose fan-out to a second subscriber measurably slowed the loop) and keeps the references
//! published `horizon_s` ahead of it on `wmr/<robot>/reference` (reliable, never dropped). With `start = "clock-zero"` the first
//! horizon is published as soon as a controller subscribes; then the liveliness token
//! `wmr/<robot>/alive/planner` is declared, so a harness can start the base after it. When a
//! controller subscribes again (a restarted controller), the window of references it still
//! needs is published again. Runs until SIGINT/SIGTERM. Exit code 0 on a signal, 1 on a runtime error, 2 on bad arguments.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use tokio::sync::watch;
use wmr_link::{open_session, publisher, Role, Stream, ZenohArgs};
use wmr_planner::{Planner, PlannerSpec};
use wmr_protocol::{decode, encode_into, keys, ControllerStatus};
use zenoh::Wait;

#[derive(Debug, Parser)]
#[command(
    name = "wmr-planner",
    version,
    about = "wmr-slip planner: publishes a reference path on the robot's clock"
)]
struct Args {
    /// Scenario TOML file (its `[planner]` table).
    #[arg(long, value_name = "FILE")]
    scenario: PathBuf,
    /// Robot id.
    #[arg(long, default_value = "r1")]
    robot: String,
    #[command(flatten)]
    zenoh: ZenohArgs,
}

/// The robot time a controller status reports (`t_ns` of the last sample it accepted), once it
/// has accepted one. A forged time only moves what the planner publishes, which the
/// controller validates like any reference.
fn robot_time(payload: &[u8]) -> Option<u64> {
    decode::<ControllerStatus>(payload)
        .ok()
        .filter(|s| s.counters.sensor_accepted > 0)
        .map(|s| s.t_ns)
}

async fn run(args: Args) -> Result<(), String> {
    keys::check_robot_id(&args.robot).map_err(|e| e.to_string())?;
    let spec = PlannerSpec::load_scenario(&args.scenario).map_err(|e| e.to_string())?;
    let mut planner = Planner::new(spec);
    let session = open_session(&args.zenoh, Role::Client)
        .await
        .map_err(|e| e.to_string())?;
    let publisher = publisher(&session, Stream::Reference, &args.robot)
        .await
        .map_err(|e| e.to_string())?;
    // Newest robot time seen; the callback only stores it, the loop below publishes.
    let (clock_tx, mut clock_rx) = watch::channel::<Option<u64>>(None);
    let _status = session
        .declare_subscriber(keys::status(&args.robot))
        .callback(move |s| {
            if let Some(t) = robot_time(&s.payload().to_bytes()) {
                clock_tx.send_if_modified(|cur| {
                    let newer = *cur != Some(t);
                    *cur = Some(t);
                    newer
                });
            }
        })
        .await
        .map_err(|e| e.to_string())?;
    // Publish nothing before a controller listens: the first horizon would be lost.
    let matching = publisher
        .matching_listener()
        .await
        .map_err(|e| e.to_string())?;
    if !publisher
        .matching_status()
        .await
        .map_err(|e| e.to_string())?
        .matching()
    {
        tracing::info!(robot = %args.robot, "waiting for a controller to subscribe");
        loop {
            let st = matching.recv_async().await.map_err(|e| e.to_string())?;
            if st.matching() {
                break;
            }
        }
    }
    let mut due = Vec::with_capacity(1024);
    let mut buf = Vec::with_capacity(128);
    let mut publish = |due: &[(u64, wmr_model::Reference)]| -> Result<(), String> {
        for (seq, r) in due {
            encode_into(&wmr_planner::wire::reference_sample(*seq, r), &mut buf);
            publisher.put(&buf[..]).wait().map_err(|e| e.to_string())?;
        }
        Ok(())
    };
    planner.due(None, &mut due);
    publish(&due)?;
    let _alive = session
        .liveliness()
        .declare_token(keys::planner_alive(&args.robot))
        .await
        .map_err(|e| e.to_string())?;
    tracing::info!(robot = %args.robot, published = due.len(), "planner running");
    let mut stop = Box::pin(shutdown_signal());
    let mut matched = true;
    loop {
        tokio::select! {
            _ = &mut stop => break,
            status = matching.recv_async() => {
                let Ok(status) = status else { break };
                if status.matching() && !matched {
                    // A (re)started controller holds no references: send it the window.
                    let t = *clock_rx.borrow();
                    planner.window(t, &mut due);
                    tracing::info!(robot = %args.robot, resent = due.len(), "controller subscribed: reference window re-sent");
                    publish(&due)?;
                }
                matched = status.matching();
            }
            changed = clock_rx.changed() => {
                if changed.is_err() {
                    break;
                }
                let t = *clock_rx.borrow_and_update();
                planner.due(t, &mut due);
                publish(&due)?;
            }
            // Keep a first-sample planner's origin check alive even without new samples.
            _ = tokio::time::sleep(Duration::from_secs(1)) => {}
        }
    }
    drop(_alive);
    let _ = session.close().await;
    Ok(())
}

async fn shutdown_signal() {
    use tokio::signal::unix::{signal, SignalKind};
    match signal(SignalKind::terminate()) {
        Ok(mut term) => {
            tokio::select! {
                _ = tokio::signal::ctrl_c() => {}
                _ = term.recv() => {}
            }
        }
        Err(_) => {
            let _ = tokio::signal::ctrl_c().await;
        }
    }
}

fn main() -> ExitCode {
    wmr_link::init_logging("warn");
    let args = Args::parse();
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
    {
        Ok(r) => r,
        Err(e) => {
            eprintln!("wmr-planner: tokio runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    match runtime.block_on(run(args)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("wmr-planner: {e}");
            ExitCode::FAILURE
        }
    }
}
