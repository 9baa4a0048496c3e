//! `wmr-planner`: publish a scenario's reference path for one robot over Zenoh, on the robot's
//! clock.
//!
//! ```text
//! wmr-planner --scenario sim-plant/scenarios/paper-circle-slip.toml [--robot ID[=SCENARIO] ...]
//!     [--zenoh-config FILE | --zenoh-connect EP ...]
//! ```
//! `--robot` may be repeated: one process then plans for every robot given (a lockstep
//! fleet), each on `--scenario` or its own `ID=SCENARIO`, each exactly as a planner of its own
//! would (its own status subscriber, reference publisher and liveliness token).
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
    /// Robot id, optionally with its own scenario file (`ID=FILE`); repeat for several robots.
    #[arg(long = "robot", value_name = "ID[=SCENARIO]", default_value = "r1")]
    robots: Vec<String>,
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
    let mut plans = Vec::with_capacity(args.robots.len());
    for arg in &args.robots {
        let (robot, file) = match arg.split_once('=') {
            Some((id, file)) => (id, PathBuf::from(file)),
            None => (arg.as_str(), args.scenario.clone()),
        };
        keys::check_robot_id(robot).map_err(|e| format!("--robot {arg}: {e}"))?;
        if plans.iter().any(|(r, _)| r == robot) {
            return Err(format!("--robot {robot} given twice"));
        }
        let spec =
            PlannerSpec::load_scenario(&file).map_err(|e| format!("{}: {e}", file.display()))?;
        plans.push((robot.to_string(), spec));
    }
    let session = open_session(&args.zenoh, Role::Client)
        .await
        .map_err(|e| e.to_string())?;
    let (stop_tx, stop_rx) = watch::channel(false);
    let mut tasks = tokio::task::JoinSet::new();
    for (robot, spec) in plans {
        tasks.spawn(serve(session.clone(), robot, spec, stop_rx.clone()));
    }
    let mut signal = Box::pin(shutdown_signal());
    let mut result = Ok(());
    tokio::select! {
        _ = &mut signal => {}
        Some(done) = tasks.join_next() => {
            // A robot's planner ended on its own: that is an error (it runs until a signal).
            result = done.map_err(|e| e.to_string()).and_then(|r| r);
        }
    }
    let _ = stop_tx.send(true);
    while let Some(done) = tasks.join_next().await {
        if let Err(e) = done.map_err(|e| e.to_string()).and_then(|r| r) {
            result = result.and(Err(e));
        }
    }
    let _ = session.close().await;
    result
}

/// Plans for `robot` until `stop` turns true.
async fn serve(
    session: zenoh::Session,
    robot: String,
    spec: PlannerSpec,
    mut stop: watch::Receiver<bool>,
) -> Result<(), String> {
    let mut planner = Planner::new(spec);
    let publisher = publisher(&session, Stream::Reference, &robot)
        .await
        .map_err(|e| e.to_string())?;
    // Newest robot time seen; the callback only stores it, the loop below publishes.
    let (clock_tx, mut clock_rx) = watch::channel::<Option<u64>>(None);
    let _status = session
        .declare_subscriber(keys::status(&robot))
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
        tracing::info!(robot = %robot, "waiting for a controller to subscribe");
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
        .declare_token(keys::planner_alive(&robot))
        .await
        .map_err(|e| e.to_string())?;
    tracing::info!(robot = %robot, published = due.len(), "planner running");
    let mut matched = true;
    loop {
        tokio::select! {
            _ = stop.wait_for(|s| *s) => break,
            status = matching.recv_async() => {
                let Ok(status) = status else { break };
                if status.matching() && !matched {
                    // A (re)started controller holds no references: send it the window.
                    let t = *clock_rx.borrow();
                    planner.window(t, &mut due);
                    tracing::info!(robot = %robot, resent = due.len(), "controller subscribed: reference window re-sent");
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
