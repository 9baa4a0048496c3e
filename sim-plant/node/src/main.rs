//! `wmr-plant`: run a scenario's simulated robot against a controller over Zenoh.
//!
//! ```text
//! wmr-plant --scenario sim-plant/scenarios/paper-circle-slip.toml [--clock lockstep|realtime]
//!     [--robot ID[=SCENARIO] ...] [--zenoh-config FILE | --zenoh-connect EP ...]
//!     [--base torque|velocity] [--trace FILE] [--json]
//! ```
//! Reads the scenario's `[plant]` table. Prints its loop report (and with `--json` one JSON
//! object as the last stdout line); `--trace` writes what it did per period (true state,
//! slip, applied torque). Exit code 0 on a completed run, 1 when the controller is missing,
//! refused a sample or the plant diverged, 2 on bad arguments.
//!
//! In lockstep, `--robot` may be given several times: the robots (each on `--scenario` or its
//! own `ID=SCENARIO`) run in this one process on one session, concurrently, each waiting only
//! on its own answers (a lockstep fleet for campaigns). `--trace` then needs `{robot}` in
//! the file name, and `--json` prints a fleet summary (aggregate steps/s, one plant summary
//! per robot).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::{Parser, ValueEnum};
use wmr_link::realtime::Realtime;
use wmr_link::{open_session, Role, ZenohArgs};
use wmr_plant::link::{self, CommandSink, PlantLink};
use wmr_plant::lockstep::Robot;
use wmr_plant::realtime::RealtimeOptions;
use wmr_plant::report::{render, render_fleet, FleetSummary, PlantSummary};
use wmr_plant::{lockstep, realtime};
use wmr_sim::{PlantSpec, Simulation};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Clock {
    /// Step only when the answer to the last sample has arrived (deterministic).
    Lockstep,
    /// Step on the wall clock at the plant's period, bounded zero-order hold on the torque.
    Realtime,
}

/// `--base`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum BaseArg {
    /// Wheel torques on `torque`.
    Torque,
    /// Wheel speeds on `wheel_speed`, tracked by the base's PI loop.
    Velocity,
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
    /// Robot id, optionally with its own scenario file (`ID=FILE`). Repeat for a lockstep
    /// fleet in this process.
    #[arg(long = "robot", value_name = "ID[=SCENARIO]", default_value = "r1")]
    robots: Vec<String>,
    /// Replace the base kind of every robot's scenario (`[plant.base] kind`): `velocity`
    /// takes `WheelSpeedCommand`s on `wheel_speed` through the base's own wheel-speed loop.
    #[arg(long, value_enum)]
    base: Option<BaseArg>,
    /// Replace the plant's duration [s].
    #[arg(long, value_name = "SECONDS")]
    duration_s: Option<f64>,
    /// Write the plant's trace (CSV) to this file (`{robot}` in the name is replaced by the
    /// robot id; required with several robots).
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

/// The terminal's progress line: the last robot stepped, and the steps per second of all
/// `robots` together.
fn progress_printer(enabled: bool, robots: usize) -> impl FnMut(&Simulation) {
    let start = Instant::now();
    let mut next = start + Duration::from_secs(2);
    let mut steps = 0u64;
    move |sim: &Simulation| {
        steps += 1;
        if !enabled || Instant::now() < next {
            return;
        }
        next += Duration::from_secs(1);
        let wall = start.elapsed().as_secs_f64();
        let s = sim.state();
        eprint!(
            "\r  t = {:6.2} s / {:.1} s   {:7.0} steps/s ({robots} robots)   x {:+.3} m  y {:+.3} m  θ {:+.3} rad   ",
            sim.time(),
            sim.spec().duration_s,
            steps as f64 / wall,
            s[0],
            s[1],
            s[2],
        );
    }
}

/// One `--robot` argument: the id and the scenario file it runs.
fn robot_arg(arg: &str, default: &Path) -> Result<(String, PathBuf), String> {
    let (id, file) = match arg.split_once('=') {
        Some((id, file)) => (id, PathBuf::from(file)),
        None => (arg, default.to_path_buf()),
    };
    wmr_protocol::keys::check_robot_id(id).map_err(|e| format!("--robot {arg}: {e}"))?;
    Ok((id.to_string(), file))
}

/// The trace file of robot `id`.
fn trace_path(template: &Path, id: &str, fleet: bool) -> Result<PathBuf, String> {
    let text = template.to_string_lossy();
    if fleet && !text.contains("{robot}") {
        return Err(format!(
            "--trace {text}: with several robots the name needs {{robot}}"
        ));
    }
    Ok(PathBuf::from(text.replace("{robot}", id)))
}

/// What a run printed as JSON: one plant's summary, or a fleet's.
enum Outcome {
    One(Box<PlantSummary>),
    Fleet(FleetSummary),
}

async fn run(args: Args) -> Result<Outcome, String> {
    let mut ids = std::collections::BTreeSet::new();
    let mut plan = Vec::with_capacity(args.robots.len());
    for arg in &args.robots {
        let (id, file) = robot_arg(arg, &args.scenario)?;
        if !ids.insert(id.clone()) {
            return Err(format!("--robot {id} given twice"));
        }
        plan.push((id, file));
    }
    let fleet = plan.len() > 1;
    if fleet && args.clock == Clock::Realtime {
        return Err(
            "--clock realtime runs one robot per process (start one wmr-plant per robot)".into(),
        );
    }
    let mut sims = Vec::with_capacity(plan.len());
    for (id, file) in &plan {
        let (name, mut spec) = PlantSpec::load_scenario(file).map_err(|e| e.to_string())?;
        if let Some(d) = args.duration_s {
            if !(d.is_finite() && d > 0.0) {
                return Err(format!("--duration-s {d} must be > 0"));
            }
            spec.duration_s = d;
        }
        if let Some(b) = args.base {
            let mut base = spec.base_spec();
            base.kind = match b {
                BaseArg::Torque => wmr_sim::spec::BaseKind::Torque,
                BaseArg::Velocity => wmr_sim::spec::BaseKind::Velocity,
            };
            spec.base = base;
        }
        let sim = Simulation::new(&spec).map_err(|e| format!("{id}: {e}"))?;
        let trace = match &args.trace {
            Some(t) => Some(trace_path(t, id, fleet)?),
            None => None,
        };
        sims.push((id.clone(), name, sim, trace));
    }
    let session = open_session(&args.zenoh, Role::Client)
        .await
        .map_err(|e| e.to_string())?;
    let (tx, commands) = link::commands();
    let mut robots = Vec::with_capacity(sims.len());
    let mut meta = Vec::with_capacity(sims.len());
    for (index, (id, name, sim, trace)) in sims.into_iter().enumerate() {
        let link = PlantLink::declare(
            &session,
            &id,
            !args.no_truth,
            sim.takes_wheel_speeds(),
            CommandSink::new(index, tx.clone()),
        )
        .await
        .map_err(|e| e.to_string())?;
        robots.push(Robot { id, sim, link });
        meta.push((name, trace));
    }
    drop(tx);
    args.realtime.validate()?;
    args.realtime.apply();
    let timeout = Duration::from_secs_f64(args.timeout_s.max(0.1));
    for robot in &robots {
        if !robot.link.wait_for_controller(timeout).await {
            return Err(format!(
                "no controller for robot {:?} appeared within {} s (liveliness wmr/{}/alive/controller/*)",
                robot.id, args.timeout_s, robot.id
            ));
        }
        tracing::info!(robot = %robot.id, controller = ?robot.link.bound_controller(), "controller found");
    }
    let start = Instant::now();
    let tty = std::io::stderr().is_terminal();
    let n_robots = robots.len();
    let stats = tokio::task::block_in_place(|| match args.clock {
        Clock::Lockstep => lockstep::run(
            &mut robots,
            &commands,
            lockstep::LockstepOptions {
                timeout,
                retry: Duration::from_millis(args.retry_ms.max(1)),
                drop_answer_to: args.drop_answer_to,
            },
            progress_printer(tty, n_robots),
        )
        .map_err(|e| e.to_string()),
        Clock::Realtime => Ok({
            // The loop's own thread (it blocks in place on a runtime worker): its stack.
            args.realtime.prefault_stack();
            let robot = &mut robots[0];
            vec![realtime::run(
                &mut robot.sim,
                &mut robot.link,
                &commands,
                RealtimeOptions {
                    command_timeout: Duration::from_millis(args.command_timeout_ms.max(1)),
                    max_answer_age: args.max_answer_age.max(1),
                },
                progress_printer(tty, 1),
            )]
        }),
    });
    if tty {
        eprintln!();
    }
    let wall_s = start.elapsed().as_secs_f64();
    for (robot, (_, trace)) in robots.iter().zip(&meta) {
        if let Some(path) = trace {
            robot
                .sim
                .trace()
                .write_csv(path)
                .map_err(|e| format!("{}: {e}", path.display()))?;
        }
    }
    let stats = stats?;
    if args.clock == Clock::Realtime && stats[0].applied == 0 {
        // A token and a queryable are not a controller: a run nothing steered is a failure.
        return Err(format!(
            "no answer from controller {:?} was applied in {} periods ({} foreign commands ignored)",
            robots[0].link.bound_controller(),
            stats[0].steps,
            stats[0].foreign
        ));
    }
    let summaries: Vec<PlantSummary> = robots
        .iter()
        .zip(meta)
        .zip(stats)
        .map(|((robot, (name, _)), loop_stats)| PlantSummary {
            robot: robot.id.clone(),
            scenario: name,
            diverged: robot.sim.diverged(),
            saturated_steps: robot.sim.saturated_steps(),
            wall_s,
            loop_stats,
        })
        .collect();
    drop(robots);
    let _ = session.close().await;
    Ok(if fleet {
        Outcome::Fleet(FleetSummary::new(summaries, wall_s))
    } else {
        Outcome::One(Box::new(summaries.into_iter().next().expect("one robot")))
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
    let outcome = runtime.block_on(run(args));
    let (diverged, text, json_line) = match &outcome {
        Ok(Outcome::One(s)) => (s.diverged, render(s), serde_json::to_string(s)),
        Ok(Outcome::Fleet(f)) => (
            f.robots.iter().any(|s| s.diverged),
            render_fleet(f),
            serde_json::to_string(f),
        ),
        Err(_) => (false, String::new(), Ok(String::new())),
    };
    match outcome {
        Ok(_) => {
            print!("{text}");
            if json {
                println!("{}", json_line.expect("summary is plain data"));
            }
            if diverged {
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
