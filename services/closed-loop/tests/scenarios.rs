//! Scenario files as diagrams: every file loads (plant, planner, controller overrides), the
//! controller's period is the plant's, and the one-process loop is deterministic.

use std::path::PathBuf;
use wmr_control::{Controller, ControllerKind};
use wmr_loop::{run_closed_loop, Scenario};
use wmr_planner::Planner;
use wmr_sim::Simulation;

fn dir() -> PathBuf {
    wmr_loop::procs::workspace_root().join("sim-plant/scenarios")
}

#[test]
fn every_scenario_loads() {
    let mut names = Vec::new();
    for e in std::fs::read_dir(dir()).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            let s = Scenario::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            assert_eq!(s.plant.duration_s, 20.0);
            assert_eq!(s.planner.period_s, s.plant.dt_s, "grid = sample period");
            assert_eq!(
                s.controller_config(ControllerKind::FwnnSmo).dt,
                s.plant.dt_s
            );
            names.push(s.name);
        }
    }
    for n in [
        "paper-circle-noslip",
        "paper-circle-slip",
        "paper-circle-slip-lab",
        "unicycle-slip",
        "paper-origin-slip-limited",
        "circle-slip-loss",
        "circle-slip-500hz",
        "circle-slip-200hz",
        "circle-slip-100hz",
        "circle-slip-radius-plus5",
        "circle-slip-radius-minus5",
        "lemniscate-slip-lab",
        "lemniscate-heavy-lab",
        "circle-slip-clip-untold",
        "circle-slip-base-faults",
        "waypoints-slip-lab",
        "calibration-wheels-lab",
        "ice-patch-velocity",
    ] {
        assert!(names.iter().any(|m| m == n), "missing {n}");
    }
    assert!(Scenario::from_toml_str("bogus = 1", None).is_err());
    assert!(
        Scenario::from_toml_str("[controller]\nmode = \"velocity\"", None).is_err(),
        "a velocity controller needs a velocity base"
    );
    assert!(Scenario::from_toml_str(
        "[controller]\nmode = \"velocity\"\n[plant.base]\nkind = \"velocity\"",
        None
    )
    .is_ok());
    assert!(Scenario::from_toml_str("[controller]\nbogus = 1", None).is_err());
    assert!(
        Scenario::from_toml_str("[controller]\ndt = 0.002", None).is_err(),
        "the controller's period is the plant's: one source of truth"
    );
    let s = Scenario::load(&dir().join("paper-origin-slip-limited.toml")).unwrap();
    let c = s.controller_config(ControllerKind::Asmc);
    assert_eq!(
        (c.torque_limit, c.speed_limit, c.kind),
        (5.0, Some(1.5), ControllerKind::Asmc)
    );
}

#[test]
fn closed_loop_is_deterministic_and_matches_a_manual_loop() {
    let s = Scenario::load(&dir().join("paper-circle-slip-lab.toml")).unwrap();
    let (a, eval_a) = run_closed_loop(&s, ControllerKind::FwnnSmo);
    let (a2, _) = run_closed_loop(&s, ControllerKind::FwnnSmo);
    assert_eq!(a.max_abs, a2.max_abs);
    // The loop as three systems driven by hand, as the processes drive them.
    let mut sim = Simulation::new(&s.plant).unwrap();
    let planner = Planner::new(s.planner.clone());
    let mut c = Controller::new(&s.controller_config(ControllerKind::FwnnSmo)).unwrap();
    let mut torques = Vec::new();
    while !sim.is_done() {
        let st = sim.sample();
        let o = c.step(&st.measurement, &planner.reference_at(st.truth.t_ns));
        torques.push(sim.apply(o.tau));
    }
    let ta = eval_a.torques();
    assert_eq!(ta.len(), 20_000);
    assert!(ta
        .iter()
        .zip(&torques)
        .all(|(x, y)| x[0].to_bits() == y[0].to_bits() && x[1].to_bits() == y[1].to_bits()));
}

#[test]
fn the_evaluation_csv_has_the_applied_torques() {
    let s = Scenario::from_toml_str("[plant]\nduration_s = 0.2", None).unwrap();
    let (_, eval) = run_closed_loop(&s, ControllerKind::FwnnSmo);
    let path = std::env::temp_dir().join(format!("wmr-eval-test-{}.csv", std::process::id()));
    eval.write_csv(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let _ = std::fs::remove_file(&path);
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let il = head.iter().position(|h| *h == "tau_l").unwrap();
    let ir = head.iter().position(|h| *h == "tau_r").unwrap();
    let tq = eval.torques();
    let mut n = 0;
    for (k, l) in lines.enumerate() {
        let f: Vec<&str> = l.split(',').collect();
        assert_eq!(f[il].parse::<f64>().unwrap().to_bits(), tq[k][0].to_bits());
        assert_eq!(f[ir].parse::<f64>().unwrap().to_bits(), tq[k][1].to_bits());
        n += 1;
    }
    assert_eq!(n, 200);
}
