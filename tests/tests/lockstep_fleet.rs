//! Lockstep at scale: N robots in one `wmr-plant` process, stepping concurrently
//! against one `wmr-controller` process (one `wmr-planner` process plans for all of them),
//! so that N round trips are in flight and a campaign's throughput is not one round trip per
//! step.
//!
//! Each robot runs its own variant of the paper's circle with slip (the left wheel's slip
//! level differs per robot, 0.30 + 0.01·k), so no two runs are alike; every robot's torques
//! must be bit-identical to the one-process `wmr-eval` run of its own scenario. The aggregate
//! throughput is printed, never asserted (a speed is this machine's, not the code's): the
//! figures and their same-run baseline (one robot) are in `docs/performance.md`, "Lockstep at
//! scale", measured with the second command below.
//!
//! ```text
//! cargo test --release -p wmr-tests --test lockstep_fleet -- --nocapture
//! WMR_FLEET_SIZES=1,4,16,64 cargo test --release -p wmr-tests --test lockstep_fleet -- --nocapture
//! ```
//! `WMR_FLEET_SIZES` lists the fleet sizes to run (default `16`). The plants run as a campaign runs them, without the simulator-only truth
//! stream (each run is judged from its trace); `WMR_FLEET_TRUTH=1` publishes it too.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serde_json::Value;
use wmr_tests::*;

const SCENARIO: &str = "paper-circle-slip";
const KIND: &str = "fwnn-smo";
/// Simulated seconds per robot.
const RUN_S: f64 = 4.0;

fn sizes() -> Vec<usize> {
    std::env::var("WMR_FLEET_SIZES")
        .unwrap_or_else(|_| "16".into())
        .split(',')
        .map(|s| {
            s.trim()
                .parse()
                .expect("WMR_FLEET_SIZES: comma-separated sizes")
        })
        .collect()
}

/// Robot `k`'s scenario: the paper's circle with slip, `RUN_S` long, its left-wheel slip
/// level 0.30 + 0.01·k (k from 0).
fn robot_scenario(dir: &Path, k: usize) -> PathBuf {
    let text = std::fs::read_to_string(scenario(SCENARIO)).expect("scenario");
    let left = "from_s = 6.0\nto_s = 14.0\nvalue = 0.3\n";
    assert!(
        text.contains(left),
        "the scenario's left slip segment moved"
    );
    let text = text
        .replace(
            left,
            &format!(
                "from_s = 1.0\nto_s = 14.0\nvalue = {:.2}\n",
                0.30 + 0.01 * k as f64
            ),
        )
        .replace("duration_s = 20.0", &format!("duration_s = {RUN_S:.1}"));
    let path = dir.join(format!("robot-{k}.toml"));
    std::fs::write(&path, text).expect("write scenario");
    path
}

/// Runs a fleet of `n`: every robot's run bit-identical to its `wmr-eval` run; prints the
/// aggregate steps/s.
fn fleet(n: usize) {
    let dir = scratch_dir(&format!("fleet-lockstep-{n}"));
    let robots: Vec<String> = (1..=n).map(|k| format!("r{k}")).collect();
    let files: Vec<PathBuf> = (0..n).map(|k| robot_scenario(&dir, k)).collect();
    let sc = Scenario::load(&files[0]).expect("scenario");
    let list = robots
        .iter()
        .map(|r| format!("\"{r}\""))
        .collect::<Vec<_>>()
        .join(", ");
    let config = service_config(&dir, &sc, KIND, &format!("robots = [{list}]"));
    let endpoint = free_endpoint();
    let controller = start_controller(&endpoint, &["--config", config.to_str().unwrap()], "warn");
    let pairs: Vec<String> = robots
        .iter()
        .zip(&files)
        .map(|(r, f)| format!("{r}={}", f.display()))
        .collect();
    let mut planner_args = vec![];
    for p in &pairs[1..] {
        planner_args.extend(["--robot", p.as_str()]);
    }
    let planner = start_planner_with(&endpoint, &files[0], &robots[0], &planner_args);
    let rec = WireRecorder::connect(&endpoint, &robots[0]);
    for r in &robots {
        assert!(
            rec.wait_controller_and_planner(r, UP),
            "controller and planner of {r} up"
        );
    }
    let trace = dir.join("plant-{robot}.csv");
    let mut plant_args = vec!["--scenario", files[0].to_str().unwrap()];
    for p in &pairs {
        plant_args.extend(["--robot", p.as_str()]);
    }
    let trace_arg = trace.to_str().unwrap().to_string();
    plant_args.extend(["--trace", trace_arg.as_str()]);
    // A campaign judges each run from the plant's trace: the simulator-only truth stream
    // (for dashboards) is off unless WMR_FLEET_TRUTH=1.
    let truth = std::env::var("WMR_FLEET_TRUTH").is_ok_and(|v| v == "1");
    if !truth {
        plant_args.push("--no-truth");
    }
    let t0 = Instant::now();
    let run = finish_plant(
        start_plant(&endpoint, &plant_args),
        Duration::from_secs(300),
    );
    let wall = t0.elapsed().as_secs_f64();
    assert!(run.success(), "fleet plant failed: {}", run.stdout);
    let summary: Value = run.summary.clone().expect("fleet JSON");
    let per_robot = if n == 1 {
        vec![summary.clone()]
    } else {
        summary["robots"].as_array().expect("robots").clone()
    };
    assert_eq!(per_robot.len(), n);
    let steps_per_s = if n == 1 {
        num(&summary, "loop.steps_per_s")
    } else {
        num(&summary, "steps_per_s")
    };
    let mut rtt_p50 = vec![];
    for (k, (robot, s)) in robots.iter().zip(&per_robot).enumerate() {
        assert_eq!(s["robot"], robot.as_str());
        assert_eq!(s["diverged"], false, "{robot} diverged");
        assert_eq!(num(s, "loop.steps"), RUN_S * 1000.0, "{robot} steps");
        assert_eq!(num(s, "loop.rejected"), 0.0, "{robot} rejected");
        rtt_p50.push(num(s, "loop.rtt.p50_us"));
        let eval_csv = dir.join(format!("eval-{robot}.csv"));
        run_eval(&files[k], KIND, &eval_csv);
        let a = torque_bits(&eval_csv);
        let b = torque_bits(&dir.join(format!("plant-{robot}.csv")));
        assert_eq!(a.len(), b.len(), "{robot}: run lengths");
        let first_diff = a.iter().zip(&b).position(|(x, y)| x != y);
        assert_eq!(first_diff, None, "{robot}: torques differ from wmr-eval");
    }
    // The runs differ from each other (each robot its own slip), so identity is per robot.
    if n > 1 {
        let a = torque_bits(&dir.join("plant-r1.csv"));
        let b = torque_bits(&dir.join("plant-r2.csv"));
        assert_ne!(a, b, "r1 and r2 ran different scenarios");
    }
    rtt_p50.sort_by(f64::total_cmp);
    println!(
        "lockstep fleet of {n:>2} (truth {}): {steps_per_s:>7.0} steps/s aggregate ({:.0} per robot), process wall {wall:.2} s, round trip p50 median {:.0} µs; all {n} bit-identical to wmr-eval; load {}",
        if truth { "on" } else { "off" },
        steps_per_s / n as f64,
        rtt_p50[rtt_p50.len() / 2],
        loadavg()
    );
    let st = planner.stop(UP);
    assert!(st.is_some_and(|s| s.success()), "planner exit {st:?}");
    let st = controller.stop(UP);
    assert!(st.is_some_and(|s| s.success()), "controller exit {st:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn robots_in_one_plant_process_step_concurrently_and_each_run_is_its_wmr_eval_run() {
    for n in sizes() {
        fleet(n);
    }
}
