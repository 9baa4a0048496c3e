//! `wmr-plant`: run a scenario's simulated robot against a controller over Zenoh.
//!
//! ```text
//! wmr-plant --scenario sim-plant/scenarios/paper-circle-slip.toml [--clock lockstep|realtime]
//!     [--robot ID] [--zenoh-config FILE | --zenoh-connect EP ...] [--trace FILE] [--json]
//! ```
//! Reads the scenario's `[plant]` table. Prints its loop report (and with `--json` one JSON
//! object as the last stdout line); `--trace` writes what it did per period (true state,
//! slip, applied torque). Exit code 0 on a completed run, 1 when the controller is missing,
//! refused a sample or the plant diverged, 2 on bad arguments.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::{Parser, ValueEnum};
use wmr_link::realtime::Realtime;
use wmr_link::{open_session, Role, ZenohArgs};
use wmr_plant::link::PlantLink;
use wmr_plant::realtime::RealtimeOptions;
use wmr_plant::report::{render, PlantSummary};
use wmr_plant::{lockstep, realtime};
use wmr_sim::{PlantSpec, Simulation};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Clock {
    /// Step only when the answer to the last sample has arrived (deterministic).
    Lockstep,
    /// Step on the wall clock at the plant's period, bounded zero-order hold on the torque.
    Realtime,
}

#[derive(Debug, Parser)]
#[command(
    name = "wmr-plant",
    version,
    about = "wmr-slip simulated robot over Zenoh"
)]
struct Args {
    /// Scenario TOML file (its `[plant]` table).
    #[arg(long, value_name = "FILE")]
    scenario: PathBuf,
    /// Stepping clock.
    #[arg(long, value_enum, default_value = "lockstep")]
    clock: Clock,
    /// Robot id.
    #[arg(long, default_value = "r1")]
    robot: String,
    /// Replace the plant's duration [s].
    #[arg(long, value_name = "SECONDS")]
    duration_s: Option<f64>,
    /// Write the plant's trace (CSV) to this file.
    #[arg(long, value_name = "FILE")]
    trace: Option<PathBuf>,
    /// Print the summary as one JSON object on the last stdout line.
    #[arg(long)]
    json: bool,
    /// Do not publish the simulator-only truth (a base that publishes only sensor samples).
    #[arg(long)]
    no_truth: bool,
    /// Give up when the controller is silent this long [s].
    #[arg(long, default_value_t = 10.0)]
    timeout_s: f64,
    /// Lockstep: send a sample again after this long without an answer [ms].
    #[arg(long, default_value_t = 20)]
    retry_ms: u64,
    /// Lockstep fault injection: discard the first answer to this sample, as if lost.
    #[arg(long, value_name = "SEQ")]
    drop_answer_to: Option<u64>,
    /// Real time: zero torque after this long without a valid answer [ms].
    #[arg(long, default_value_t = 20)]
    command_timeout_ms: u64,
    /// Real time: apply only answers to the last this many samples sent.
    #[arg(long, default_value_t = 2)]
    max_answer_age: u64,
    #[command(flatten)]
    zenoh: ZenohArgs,
    /// Real-time options of the plant process (`--rt-priority`, `--rt-mlockall`,
    /// `--rt-cpus`; `wmr_link::realtime`), applied once the session is open.
    #[command(flatten)]
    realtime: Realtime,
}

fn progress_printer(enabled: bool) -> impl FnMut(&Simulation) {
    let start = Instant::now();
    let mut next = start + Duration::from_secs(2);
    move |sim: &Simulation| {
        if !enabled || Instant::now() < next {
            return;
        }
        next += Duration::from_secs(1);
        let wall = start.elapsed().as_secs_f64();
        let s = sim.state();
        eprint!(
            "\r  t = {:6.2} s / {:.1} s   {:7.0} steps/s   x {:+.3} m  y {:+.3} m  θ {:+.3} rad   ",
            sim.time(),
            sim.spec().duration_s,
            sim.step_index() as f64 / wall,
            s[0],
            s[1],
            s[2],
        );
    }
}

async fn run(args: Args) -> Result<PlantSummary, String> {
    wmr_protocol::keys::check_robot_id(&args.robot).map_err(|e| e.to_string())?;
    let (name, mut spec) = PlantSpec::load_scenario(&args.scenario).map_err(|e| e.to_string())?;
    if let Some(d) = args.duration_s {
        if !(d.is_finite() && d > 0.0) {
            return Err(format!("--duration-s {d} must be > 0"));
        }
        spec.duration_s = d;
    }
    let mut sim = Simulation::new(&spec).map_err(|e| e.to_string())?;
    let session = open_session(&args.zenoh, Role::Client)
        .await
        .map_err(|e| e.to_string())?;
    let mut link = PlantLink::declare(&session, &args.robot, !args.no_truth)
        .await
        .map_err(|e| e.to_string())?;
    args.realtime.validate()?;
    args.realtime.apply();
    let timeout = Duration::from_secs_f64(args.timeout_s.max(0.1));
    if !link.wait_for_controller(timeout).await {
        return Err(format!(
            "no controller for robot {:?} appeared within {} s (liveliness wmr/{}/alive/controller/*)",
            args.robot, args.timeout_s, args.robot
        ));
    }
    tracing::info!(robot = %args.robot, scenario = %name, controller = ?link.bound_controller(), "controller found, running");
    let start = Instant::now();
    let tty = std::io::stderr().is_terminal();
    let stats = tokio::task::block_in_place(|| match args.clock {
        Clock::Lockstep => lockstep::run(
            &mut sim,
            &mut link,
            lockstep::LockstepOptions {
                timeout,
                retry: Duration::from_millis(args.retry_ms.max(1)),
                drop_answer_to: args.drop_answer_to,
            },
            progress_printer(tty),
        )
        .map_err(|e| e.to_string()),
        Clock::Realtime => Ok({
            // The loop's own thread (it blocks in place on a runtime worker): its stack.
            args.realtime.prefault_stack();
            realtime::run(
                &mut sim,
                &mut link,
                RealtimeOptions {
                    command_timeout: Duration::from_millis(args.command_timeout_ms.max(1)),
                    max_answer_age: args.max_answer_age.max(1),
                },
                progress_printer(tty),
            )
        }),
    });
    if tty {
        eprintln!();
    }
    let wall_s = start.elapsed().as_secs_f64();
    if let Some(path) = &args.trace {
        sim.trace()
            .write_csv(path)
            .map_err(|e| format!("{}: {e}", path.display()))?;
    }
    let stats = stats?;
    if args.clock == Clock::Realtime && stats.applied == 0 {
        // A token and a queryable are not a controller: a run nothing steered is a failure.
        return Err(format!(
            "no answer from controller {:?} was applied in {} periods ({} foreign commands ignored)",
            link.bound_controller(),
            stats.steps,
            stats.foreign
        ));
    }
    drop(link);
    let _ = session.close().await;
    Ok(PlantSummary {
        scenario: name,
        diverged: sim.diverged(),
        saturated_steps: sim.saturated_steps(),
        wall_s,
        loop_stats: stats,
    })
}

fn main() -> ExitCode {
    wmr_link::init_logging("warn");
    let args = Args::parse();
    let json = args.json;
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
    {
        Ok(r) => r,
        Err(e) => {
            eprintln!("wmr-plant: tokio runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    match runtime.block_on(run(args)) {
        Ok(summary) => {
            print!("{}", render(&summary));
            if json {
                println!(
                    "{}",
                    serde_json::to_string(&summary).expect("summary is plain data")
                );
            }
            if summary.diverged {
                eprintln!("wmr-plant: the plant diverged");
                return ExitCode::FAILURE;
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("wmr-plant: {e}");
            ExitCode::FAILURE
        }
    }
}
