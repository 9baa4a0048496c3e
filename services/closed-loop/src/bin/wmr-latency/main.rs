//! `wmr-latency`: how long from a sensor sample leaving the base to its torque coming back,
//! across processes, beside the floor Zenoh itself sets in the same run.
//!
//! ```text
//! wmr-latency [--samples 10000] [--warmup 1000] [--rate-hz 1000] [--transport tcp|unix|shm]
//!     [--scenario FILE] [--controller KIND | --controller-config FILE] [--connect] [--kernel]
//!     [--json] [--zenoh-config FILE ...]
//! wmr-latency --pong --pong-key KEY --zenoh-listen EP   (the echo process, started by the above)
//! wmr-latency --pong-tcp                                (the kernel TCP echo, with --kernel)
//! ```
//!
//! Two measurements, interleaved tick by tick at `--rate-hz` so that both see the same machine:
//!
//! - **loop** ([`plant`]): this process plays the base. It runs the scenario's simulated robot
//!   and, per tick, publishes the sensor sample (and the truth) exactly as `wmr-plant` does,
//!   through the plant's own link, and waits for the `TorqueCommand` answering it from a
//!   `wmr-controller` process (started here from the binary beside this one, or already running
//!   with `--connect`), while a `wmr-planner` process started here publishes the references.
//!   Round trip = sensor `put` → torque arrival in the subscriber callback.
//! - **raw** ([`raw`]): a ping of a sensor sample's size to a second process
//!   (`wmr-latency --pong`) whose subscriber callback answers with a pong of a torque command's
//!   size, both on publishers with the loop's QoS, between the same kinds of sessions on the
//!   same transport.
//! - with `--kernel` ([`kernel`]): the same sizes over a plain kernel TCP socket.
//!
//! Both Zenoh sides are stamped the same way (`Instant::now()` just before `put`, and in the
//! receiving callback). The ratio loop/raw is what the controller service adds on top of Zenoh.
//! `--json` prints one JSON object as the last stdout line ([`report`]).
//!
//! `--profiles default,lowlatency` measures transport profiles side by side in one run: a
//! controller, planner and echo process per profile (each profile's processes all use it,
//! as a deployment must), and each tick measures every profile in turn.
//!
//! The other modules: [`cli`] (options), [`plan`] (endpoints per transport), [`children`] (the
//! controller, planner and echo processes), [`bench`] (the paced ticks).

mod bench;
mod children;
mod cli;
mod kernel;
mod plan;
mod plant;
mod raw;
mod report;

use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use wmr_link::Profile;
use wmr_loop::{procs, Scenario};
use wmr_plant::link::{CommandSink, PlantLink};
use wmr_protocol::{keys, SensorSample, TorqueCommand, WireMessage, HEADER_LEN};
use wmr_sim::Simulation;
use zenoh::Wait;

use crate::bench::{Pacing, Probes};
use crate::children::Children;
use crate::children::STARTUP;
use crate::cli::Args;
use crate::kernel::KernelProbe;
use crate::plan::Plan;
use crate::plant::LoopProbe;
use crate::raw::RawProbe;
use crate::report::{Compared, Report};

/// Bytes of a sensor sample on the wire, and of every ping.
pub const PING_LEN: usize = HEADER_LEN + SensorSample::BODY_LEN;
/// Bytes of a torque command on the wire, and of every pong.
pub const PONG_LEN: usize = HEADER_LEN + TorqueCommand::BODY_LEN;

/// A runtime for declaring on a session: multi-threaded (one worker), because Zenoh sends
/// declarations from `block_in_place`, which panics on a current-thread runtime (seen with
/// the `lowlatency` transport).
pub fn runtime() -> Result<tokio::runtime::Runtime, String> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .map_err(|e| format!("tokio runtime: {e}"))
}

/// One transport profile's processes, session and probes.
struct Rig {
    profile: Profile,
    plan: Plan,
    children: Children,
    session: zenoh::Session,
    controller: String,
}

/// Which profile a rig measures, under which robot id and scratch/echo tag.
struct RigId {
    profile: Profile,
    tag: String,
    robot: String,
}

/// Starts the processes of `id.profile` and primes its probes.
fn start_rig(
    args: &Args,
    id: RigId,
    scenario: &Scenario,
    scenario_file: &std::path::Path,
    rt: &tokio::runtime::Runtime,
    kernel: Option<KernelProbe>,
) -> Result<(Rig, Probes), String> {
    let RigId {
        profile,
        tag,
        robot,
    } = id;
    let (tag, robot) = (tag.as_str(), robot.as_str());
    let sim = Simulation::new(&scenario.plant).map_err(|e| e.to_string())?;
    let plan = Plan::new(args, tag, profile)?;
    let mut children = children::start(args, &plan, scenario, scenario_file, robot, tag)?;
    // This process: a session of the plant's kind, connected to the controller and the echo.
    let session = zenoh::open(plan.session_config(args)?)
        .wait()
        .map_err(|e| format!("zenoh ({}): {e}", profile.name()))?;
    let timeout = Duration::from_millis(args.answer_timeout_ms.max(1));
    let (tx, commands) = wmr_plant::link::commands();
    let (link, raw) = rt.block_on(async {
        let link = PlantLink::declare(&session, robot, true, false, CommandSink::new(0, tx))
            .await
            .map_err(|e| e.to_string())?;
        Ok::<_, String>((link, RawProbe::declare(&session, tag, timeout).await?))
    })?;
    let controller = children.wait_ready(&plan, robot)?;
    let mut probes = Probes {
        plant: LoopProbe::new(sim, link, commands, timeout),
        raw,
        kernel,
    };
    probes.plant.prime(STARTUP)?;
    probes.raw.prime(STARTUP)?;
    let rig = Rig {
        profile,
        plan,
        children,
        session,
        controller,
    };
    Ok((rig, probes))
}

fn run(args: &Args) -> Result<Vec<Report>, String> {
    args.validate()?;
    let tag = std::process::id().to_string();
    let base_robot = match &args.robot {
        Some(r) => r.clone(),
        None if args.connect => "r1".into(),
        None => format!("lat{tag}"),
    };
    keys::check_robot_id(&base_robot).map_err(|e| e.to_string())?;
    let scenario_file = args
        .scenario
        .clone()
        .unwrap_or_else(|| procs::scenario("paper-circle-slip"));
    let mut scenario = Scenario::load(&scenario_file)
        .map_err(|e| format!("--scenario {}: {e}", scenario_file.display()))?;
    // The priming sample, every tick, and a margin: the plant must not end before the bench.
    let ticks = args.warmup + args.samples;
    scenario.plant.duration_s = scenario.plant.dt_s * (ticks + 10) as f64;

    let rt = runtime()?;
    let profiles = args.profiles();
    let mut rigs: Vec<Rig> = Vec::new();
    let mut sets: Vec<Probes> = Vec::new();
    let mut started = Ok(());
    for (j, &profile) in profiles.iter().enumerate() {
        // Each profile its own robot id and echo key (a single profile keeps the plain ones).
        let (robot, rig_tag) = match j {
            0 => (base_robot.clone(), tag.clone()),
            _ => (
                format!("{base_robot}p{j}"),
                format!("{tag}-{}", profile.name()),
            ),
        };
        let kernel = if args.kernel && j == 0 {
            match KernelProbe::start() {
                Ok(k) => Some(k),
                Err(e) => {
                    started = Err(e);
                    break;
                }
            }
        } else {
            None
        };
        let id = RigId {
            profile,
            tag: rig_tag,
            robot,
        };
        match start_rig(args, id, &scenario, &scenario_file, &rt, kernel) {
            Ok((rig, probes)) => {
                rigs.push(rig);
                sets.push(probes);
            }
            Err(e) => {
                started = Err(e);
                break;
            }
        }
    }
    let measured = match started {
        Ok(()) => {
            let pacing = Pacing {
                rate_hz: args.rate_hz,
                warmup: args.warmup,
                samples: args.samples,
            };
            let pids: Vec<Option<u32>> = rigs.iter().map(|r| r.children.controller_pid()).collect();
            bench::run(&mut sets, pacing, &pids)
        }
        Err(e) => Err(e),
    };
    let alive: Result<(), String> = rigs.iter_mut().try_for_each(|r| r.children.check());
    let kernels: Vec<KernelProbe> = sets.into_iter().filter_map(|p| p.kernel).collect();
    let mut reports = Vec::new();
    let measured = measured.map(|m| {
        for (rig, m) in rigs.iter().zip(&m) {
            reports.push(Report::new(
                args,
                rig.profile,
                &scenario.name,
                rig.controller.clone(),
                m,
            ));
        }
    });
    for rig in rigs {
        let _ = rig.session.close().wait();
        rig.children.stop();
        drop(rig.plan);
    }
    for k in kernels {
        k.stop();
    }
    measured?;
    alive?;
    Ok(reports)
}

fn main() -> ExitCode {
    wmr_link::init_logging("warn");
    let args = Args::parse();
    let (what, result) = if args.pong_tcp {
        ("wmr-latency --pong-tcp", kernel::run_echo())
    } else if args.pong {
        (
            "wmr-latency --pong",
            raw::run_echo(&args.zenoh, &args.pong_key),
        )
    } else {
        match run(&args) {
            Ok(reports) => {
                for r in &reports {
                    print!("{}", r.render());
                }
                let compared = Compared::new(reports);
                if let Some(c) = &compared.lowlatency_over_default_p50 {
                    println!("lowlatency / default loop p50: {c:.2}x");
                }
                if args.json {
                    println!("{}", compared.json());
                }
                return ExitCode::SUCCESS;
            }
            Err(e) => ("wmr-latency", Err(e)),
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{what}: {e}");
            ExitCode::FAILURE
        }
    }
}
