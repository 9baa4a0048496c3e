//! Velocity output mode (docs/control.md §17) across processes: a real `wmr-controller` in
//! output mode `velocity` publishes `WheelSpeedCommand`s on `wheel_speed` (nothing on
//! `torque`), a real `wmr-plant` with a velocity base (`--base velocity`: its own wheel-speed
//! PI loop) applies them in lockstep, and a real `wmr-planner` drives the reference.
//!
//! - `paper-circle-slip`: velocity mode against torque mode and against the open-loop
//!   `diff_drive_controller` behaviour (wheel speeds from the reference twist) on the same
//!   scenario, each run across processes; the velocity run is bit-identical to the
//!   one-process evaluation (`wmr_loop::run_closed_loop`).
//! - `ice-patch-velocity`: a wheel on ice under a wheel-speed loop is not spun beyond the cap
//!   (commanded on the wire, and spun in the plant's trace).

use std::path::{Path, PathBuf};
use std::time::Duration;

use wmr_loop::{run_closed_loop, Output};
use wmr_protocol::{wheel_speed_limit, CommandKind, WheelSpeedCommand};
use wmr_tests::*;

/// One lockstep run across processes of scenario `name` driven as `output`.
struct Run {
    summary: EvalSummary,
    trace: PathBuf,
    wheel_speeds: Vec<WheelSpeedCommand>,
    torques: usize,
    _dir: Scratch,
}

/// Removes the scratch directory when dropped.
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn across(name: &str, output: Output) -> Run {
    let dir = scratch_dir(&format!("velocity-{name}-{}", output.name()));
    let file = scenario(name);
    let sc = Scenario::load(&file)
        .expect("scenario")
        .with_output(output)
        .expect("output");
    let config = service_config(&dir, &sc, "fwnn-smo", "robots = [\"r1\"]");
    let endpoint = free_endpoint();
    let ctrl = start_controller(&endpoint, &["--config", config.to_str().unwrap()], "error");
    let rec = WireRecorder::connect(&endpoint, "r1");
    let planner = start_planner(&endpoint, &file, "r1");
    assert!(
        rec.wait_controller_and_planner("r1", UP),
        "controller and planner up"
    );
    rec.clear();
    let trace = dir.join("plant.csv");
    let base = match output {
        Output::Torque => "torque",
        Output::Velocity | Output::OpenLoop => "velocity",
    };
    let run = finish_plant(
        start_plant(
            &endpoint,
            &[
                "--robot",
                "r1",
                "--scenario",
                file.to_str().unwrap(),
                "--trace",
                trace.to_str().unwrap(),
                "--base",
                base,
            ],
        ),
        Duration::from_secs(120),
    );
    assert!(
        run.success(),
        "{name}/{}: plant failed: {}",
        output.name(),
        run.stdout
    );
    let s = run.summary.as_ref().expect("plant JSON");
    let (summary, _) = evaluate_trace(
        &sc,
        ControllerKind::FwnnSmo,
        &trace,
        &rec.slip_estimates(),
        s["saturated_steps"].as_u64().unwrap_or(0),
        s["wall_s"].as_f64().unwrap_or(0.0),
    )
    .expect("plant trace");
    let wheel_speeds = rec.wheel_speeds().into_iter().map(|(_, c)| c).collect();
    let torques = rec.torques().len();
    assert!(
        planner.stop(UP).is_some_and(|s| s.success()),
        "planner exit"
    );
    assert!(
        ctrl.stop(UP).is_some_and(|s| s.success()),
        "controller exit"
    );
    Run {
        summary,
        trace,
        wheel_speeds,
        torques,
        _dir: Scratch(dir),
    }
}

/// Max |ω| of either wheel in a plant trace [rad/s].
fn max_wheel_speed(trace: &Path) -> f64 {
    let text = std::fs::read_to_string(trace).expect("trace");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).expect("omega column");
    let (l, r) = (col("omega_l"), col("omega_r"));
    lines
        .map(|line| {
            let f: Vec<&str> = line.split(',').collect();
            let p = |s: &str| s.parse::<f64>().expect("number").abs();
            p(f[l]).max(p(f[r]))
        })
        .fold(0.0, f64::max)
}

#[test]
fn velocity_mode_tracks_the_paper_circle_under_slip_far_better_than_open_loop() {
    let name = "paper-circle-slip";
    let velocity = across(name, Output::Velocity);
    let torque = across(name, Output::Torque);
    let open = across(name, Output::OpenLoop);
    let pos = |r: &Run| r.summary.traction.max_position;
    // Measured (release, 2-core VM; identical in wmr-eval): velocity 1.59e-5 m, torque
    // 9.65e-6 m (1.65x), open loop 2.665 m.
    eprintln!(
        "max position error: velocity {:.3e} m, torque {:.3e} m, open loop {:.3e} m",
        pos(&velocity),
        pos(&torque),
        pos(&open)
    );
    assert!(!velocity.summary.diverged && !torque.summary.diverged);
    assert!(pos(&velocity) < 4.0e-5, "velocity {:.3e} m", pos(&velocity));
    // The bound: velocity mode within 2x torque mode.
    assert!(
        pos(&velocity) < 2.0 * pos(&torque),
        "velocity {:.3e} m, torque {:.3e} m",
        pos(&velocity),
        pos(&torque)
    );
    assert!(pos(&torque) < 2.0e-5, "torque {:.3e} m", pos(&torque));
    assert!(
        pos(&open) > 5.0 * pos(&velocity),
        "open loop {:.3e} m, velocity {:.3e} m",
        pos(&open),
        pos(&velocity)
    );
    assert!(pos(&open) > 1.0, "open loop {:.3e} m", pos(&open));

    // On the wire: wheel speeds only, one answer per sample, the compensation visible
    // (left wheel under 30 % slip turns 1/(1 − 0.3) faster than its 17 rad/s ground speed).
    assert_eq!(
        velocity.torques, 0,
        "a velocity controller publishes no torque"
    );
    let answers: Vec<&WheelSpeedCommand> = velocity
        .wheel_speeds
        .iter()
        .filter(|c| c.kind == CommandKind::Answer)
        .collect();
    assert!(answers.len() >= 20_000, "{} answers", answers.len());
    let at = |seq: u64| answers.iter().find(|c| c.seq == seq).expect("answer");
    let slipping = at(10_000); // t = 10 s: left 30 %, right 20 %
    assert!(
        (slipping.omega_d_l - 17.0 / 0.7).abs() < 0.5
            && (slipping.omega_d_r - 23.0 / 0.8).abs() < 0.5,
        "{slipping:?}"
    );
    let dry = at(18_000);
    assert!((dry.omega_d_l - 17.0).abs() < 0.5, "{dry:?}");

    // Bit-identical to the one-process evaluation.
    let sc = Scenario::load(&scenario(name))
        .unwrap()
        .with_output(Output::Velocity)
        .unwrap();
    let (one, eval) = run_closed_loop(&sc, ControllerKind::FwnnSmo);
    let csv = velocity.trace.with_file_name("eval.csv");
    eval.write_csv(&csv).unwrap();
    let a = torque_bits(&csv);
    let b = torque_bits(&velocity.trace);
    assert_eq!(a.len(), 20_000);
    assert_eq!(
        a.iter().zip(&b).position(|(x, y)| x != y),
        None,
        "velocity mode across processes differs from the one-process run"
    );
    assert_eq!(one.traction.max_position, pos(&velocity));
}

#[test]
fn a_wheel_on_ice_is_not_commanded_or_spun_beyond_the_cap() {
    let name = "ice-patch-velocity";
    let run = across(name, Output::Velocity);
    let cap = 20.0; // [controller.velocity] max_wheel_speed of the scenario [rad/s]
    let commanded = run
        .wheel_speeds
        .iter()
        .map(|c| c.omega_d_l.abs().max(c.omega_d_r.abs()))
        .fold(0.0, f64::max);
    let capped = run
        .wheel_speeds
        .iter()
        .filter(|c| c.limited & wheel_speed_limit::LEFT != 0)
        .count();
    let spun = max_wheel_speed(&run.trace);
    // Measured: commanded 20.000 rad/s (the cap; 14 889 of 20 000 commands capped on the
    // left), spun 20.047 rad/s (the base loop's overshoot); uncapped (max_compensation 20,
    // max_wheel_speed 1000) the left wheel spun to 710 rad/s (wmr-eval, docs/control.md §17).
    eprintln!("ice: commanded {commanded:.3} rad/s, spun {spun:.3} rad/s, {capped} capped");
    assert!(commanded <= cap, "commanded {commanded} rad/s");
    assert!(spun <= cap * 1.01, "spun {spun} rad/s");
    assert!(
        capped > 100,
        "the cap never acted: {capped} capped commands"
    );
    assert!(!run.summary.diverged);
}

/// On the tyre model the slip is what the wheel speed makes: with traction control on (the
/// default) the velocity mode compensates nothing and holds its set-points in the peak-slip
/// window (docs/control.md §17.5). Compensating the measured slip there ran the dry-floor
/// circle 3.3 m off. One process (`run_closed_loop`): the law, not the wire, is under test.
#[test]
fn velocity_mode_tracks_on_tyre_floors_dry_and_wet() {
    // Measured: dry-circle 4.95e-3 m, wet-patch-circle 3.26e-2 m (torque mode 2.77e-3,
    // 1.68e-2 m).
    for (name, bound) in [("dry-circle", 1.5e-2), ("wet-patch-circle", 8e-2)] {
        let sc = Scenario::load(&scenario(name))
            .unwrap()
            .with_output(Output::Velocity)
            .unwrap();
        let cfg = sc.controller_config(ControllerKind::FwnnSmo);
        assert!(cfg.traction.enabled, "{name}: traction control on");
        let (s, _) = run_closed_loop(&sc, ControllerKind::FwnnSmo);
        let pos = s.traction.max_position;
        eprintln!("{name}: velocity mode max position error {pos:.3e} m");
        assert!(
            !s.diverged && pos < bound,
            "{name}: {pos:.3e} m ≥ {bound:.0e} m"
        );
    }
}
