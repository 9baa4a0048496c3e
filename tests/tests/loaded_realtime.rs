//! The default configuration (`services/controller/config/default.toml`) against a real-time
//! plant on a loaded machine: 20 runs of the paper's circle with slip while a bounded CPU hog
//! spins on one of the two cores. Before the stall handling, 3 of 7 such runs diverged (a
//! 276 ms stall → lost samples → a controller reset → a 22.8 N·m kick → 7.4e4 N·m). Now none
//! diverges and no applied torque exceeds the configured limit; each run's path error and
//! deadline misses are printed.
//!
//! The hog is one thread of this test process spinning until the runs are over (or 10 min at
//! most); the plant restarts its clock at 0 each run, as a rebooted base would, and the one
//! controller and planner follow it.

use std::collections::HashMap;
use std::time::Duration;

use wmr_tests::*;

const RUNS: usize = 20;
const DURATION_S: &str = "3";

/// The largest |τ| of a plant trace's applied torques [N·m].
fn peak_torque(trace: &std::path::Path) -> f64 {
    torque_bits(trace)
        .into_iter()
        .map(|(l, r)| f64::from_bits(l).abs().max(f64::from_bits(r).abs()))
        .fold(0.0, f64::max)
}

#[test]
fn twenty_real_time_runs_of_the_default_config_under_a_cpu_hog_neither_diverge_nor_exceed_the_limit(
) {
    let dir = scratch_dir("loaded-realtime");
    let config = wmr_loop::procs::workspace_root().join("services/controller/config/default.toml");
    let text = std::fs::read_to_string(&config).expect("default config");
    let doc: toml::Table = toml::from_str(&text).expect("TOML");
    let limit = doc["controller"]["torque_limit"]
        .as_float()
        .expect("torque_limit");
    let ep = free_endpoint();
    let ctrl = start_controller(&ep, &["--config", config.to_str().unwrap()], "warn");
    let rec = WireRecorder::connect(&ep, "r1");
    let file = scenario("paper-circle-slip");
    let planner = start_planner(&ep, &file, "r1");
    assert!(
        rec.wait_controller_and_planner("r1", UP),
        "controller and planner up"
    );

    let hog = wmr_tests::hog::CpuHog::start(1);

    let sc = Scenario::load(&file).expect("scenario");
    let mut rows = Vec::new();
    for k in 0..RUNS {
        let trace = dir.join(format!("run-{k}.csv"));
        let run = finish_plant(
            start_plant(
                &ep,
                &[
                    "--robot",
                    "r1",
                    "--scenario",
                    file.to_str().unwrap(),
                    "--clock",
                    "realtime",
                    "--duration-s",
                    DURATION_S,
                    "--trace",
                    trace.to_str().unwrap(),
                ],
            ),
            Duration::from_secs(60),
        );
        assert!(run.success(), "run {k}: plant failed: {}", run.stdout);
        let s = run.summary.clone().expect("plant JSON");
        let (eval, _) = evaluate_trace(
            &sc,
            ControllerKind::FwnnSmo,
            &trace,
            &HashMap::new(),
            0,
            num(&s, "wall_s"),
        )
        .expect("trace");
        let e = json(&eval);
        let peak = peak_torque(&trace);
        let miss = num(&s, "loop.deadline_miss_ratio");
        eprintln!(
            "run {k:2}: diverged {}, max |y_e| {:.2e} m, max |θ_e| {:.2e} rad, peak |τ| {peak:.3} N·m, deadline misses {:.3} %",
            e["diverged"],
            num(&e, "max_abs.y_e"),
            num(&e, "max_abs.theta_e"),
            miss * 100.0
        );
        rows.push((
            e["diverged"] == true || s["diverged"] == true,
            peak,
            num(&e, "max_abs.y_e"),
        ));
    }
    drop(hog);

    let diverged = rows.iter().filter(|r| r.0).count();
    assert_eq!(diverged, 0, "{diverged} of {RUNS} runs diverged");
    for (k, (_, peak, _)) in rows.iter().enumerate() {
        assert!(
            *peak <= limit,
            "run {k}: |τ| {peak} N·m beyond the limit {limit}"
        );
    }
    let mut y: Vec<f64> = rows.iter().map(|r| r.2).collect();
    y.sort_by(f64::total_cmp);
    eprintln!(
        "max |y_e| over the runs: median {:.2e} m, worst {:.2e} m",
        y[RUNS / 2],
        y[RUNS - 1]
    );
    // Measured: median 1.0e-5 m; worst 7.8e-3 m in a run with 44 % deadline misses (other
    // test suites running beside it).
    assert!(y[RUNS / 2] < 3e-5, "median max |y_e| {:.2e} m", y[RUNS / 2]);
    assert!(y[RUNS - 1] < 3e-2, "worst max |y_e| {:.2e} m", y[RUNS - 1]);
    let st = ctrl.stop(UP);
    assert!(st.is_some_and(|s| s.success()), "controller exit {st:?}");
    let st = planner.stop(UP);
    assert!(st.is_some_and(|s| s.success()), "planner exit {st:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
