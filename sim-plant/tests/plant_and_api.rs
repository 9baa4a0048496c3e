//! Plant, sensors, scenario files, determinism and the CSV.

use std::path::PathBuf;
use wmr_control::{Controller, ControllerKind};
use wmr_protocol::sensor_valid;
use wmr_sim::{run_closed_loop, Scenario, Simulation};

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

#[test]
fn every_scenario_loads() {
    let mut names = Vec::new();
    for e in std::fs::read_dir(dir()).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            let s = Scenario::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            assert_eq!(s.duration_s, 20.0);
            names.push(s.name);
        }
    }
    for n in [
        "paper-circle-noslip",
        "paper-circle-slip",
        "paper-circle-slip-lab",
        "unicycle-slip",
        "paper-origin-slip-limited",
    ] {
        assert!(names.iter().any(|m| m == n), "missing {n}");
    }
    assert!(Scenario::from_toml_str("bogus = 1", None).is_err());
    assert!(Scenario::from_toml_str("[controller]\nbogus = 1", None).is_err());
    let s = Scenario::load(&dir().join("paper-origin-slip-limited.toml")).unwrap();
    let c = s.controller_config(ControllerKind::Asmc);
    assert_eq!(
        (c.torque_limit, c.speed_limit, c.kind),
        (Some(5.0), Some(1.5), ControllerKind::Asmc)
    );
}

#[test]
fn free_plant_conserves_and_slip_only_touches_encoders() {
    // No torque, no disturbance: straight motion at constant speed; the encoders show η/(1−i).
    let s = Scenario::from_toml_str(
        "duration_s = 1.0\n[disturbance]\namplitude = [0.0, 0.0]\n[initial]\nv = 0.5\n[[slip.left]]\nfrom_s = 0.0\nto_s = 1.0\nvalue = 0.25\n",
        None,
    )
    .unwrap();
    let mut sim = Simulation::new(&s).unwrap();
    let (m0, _, _) = sim.sample();
    assert_eq!(m0.valid, sensor_valid::ALL);
    assert!((m0.omega_l - 10.0 / 0.75).abs() < 1e-12 && (m0.omega_r - 10.0).abs() < 1e-12);
    while !sim.is_done() {
        sim.sample();
        sim.apply([0.0, 0.0]);
    }
    let st = sim.state();
    assert!((st[3] - 10.0).abs() < 1e-12 && (st[4] - 10.0).abs() < 1e-12);
    assert!((st[0] - 0.5).abs() < 1e-9 && st[1].abs() < 1e-9, "{st:?}");
}

#[test]
fn rk4_converges_at_fourth_order() {
    let p = wmr_sim::plant::Plant::new(wmr_control::RobotParams::default());
    let x0 = [0.0, 0.0, 0.3, 15.0, 25.0];
    let tau = [0.4, -0.2];
    let run = |n: usize| {
        let h = 0.5 / n as f64;
        let mut s = x0;
        for k in 0..n {
            s = p.rk4(&s, k as f64 * h, h, tau, |t| [0.1 * t.sin(), 0.1 * t.cos()]);
        }
        s
    };
    let (a, b, c) = (run(50), run(100), run(200));
    let e1 = (0..5).map(|i| (a[i] - c[i]).abs()).fold(0.0, f64::max);
    let e2 = (0..5).map(|i| (b[i] - c[i]).abs()).fold(0.0, f64::max);
    assert!(e1 / e2 > 12.0, "order ratio {}", e1 / e2);
}

#[test]
fn lab_noise_is_seeded_and_has_the_right_sigma() {
    let s = Scenario::load(&dir().join("paper-circle-slip-lab.toml")).unwrap();
    let collect = |seed: u64| {
        let mut s2 = s.clone();
        s2.seed = seed;
        let mut sim = Simulation::new(&s2).unwrap();
        let mut xs = Vec::new();
        for _ in 0..4000 {
            let (m, _, t) = sim.sample();
            xs.push((m.x - t.x, m.theta - t.theta, m.v - t.v));
            sim.apply([0.0, 0.0]);
        }
        xs
    };
    let a = collect(7);
    assert_eq!(a, collect(7));
    assert_ne!(a, collect(8));
    let sd = |f: &dyn Fn(&(f64, f64, f64)) -> f64| {
        (a.iter().map(|e| f(e).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
    };
    assert!((sd(&|e| e.0) / 1e-3 - 1.0).abs() < 0.1);
    assert!((sd(&|e| e.1) / 1e-3 - 1.0).abs() < 0.1);
    assert!((sd(&|e| e.2) / 5e-3 - 1.0).abs() < 0.1);
}

#[test]
fn sensor_rates_clear_valid_bits() {
    let s = Scenario::from_toml_str(
        "duration_s = 1.0\n[sensors]\nprofile = \"ideal\"\n[sensors.position]\nrate_hz = 100.0\n",
        None,
    )
    .unwrap();
    let mut sim = Simulation::new(&s).unwrap();
    let mut with_pos = 0;
    for _ in 0..100 {
        let (m, _, _) = sim.sample();
        if m.valid & sensor_valid::POSITION != 0 {
            with_pos += 1;
        }
        assert_ne!(m.valid & sensor_valid::ENCODERS, 0);
        sim.apply([0.0, 0.0]);
    }
    assert_eq!(with_pos, 10);
}

#[test]
fn closed_loop_is_deterministic_and_matches_manual_loop() {
    let s = Scenario::load(&dir().join("paper-circle-slip-lab.toml")).unwrap();
    let (a, sim_a) = run_closed_loop(&s, ControllerKind::FwnnSmo);
    // Manual loop exactly as a plant process would drive it (sample twice: same values).
    let mut sim = Simulation::new(&s).unwrap();
    let mut c = Controller::new(&s.controller_config(ControllerKind::FwnnSmo)).unwrap();
    let mut seqs = Vec::new();
    while !sim.is_done() {
        let (m, r, _) = sim.sample();
        assert_eq!(sim.sample().0, m);
        assert_eq!(m.seq, sim.step_index());
        let o = c.step(&m, &r);
        seqs.push((m.seq, o.i_hat));
        sim.apply(o.tau);
    }
    // Slip estimates arriving late are still attributed to their step.
    for (q, i) in seqs {
        sim.record_slip_estimate(q, i);
    }
    let b = sim.summary("fwnn-smo", 0.0);
    let ta = sim_a.torques();
    let tb = sim.torques();
    assert_eq!(ta.len(), tb.len());
    assert!(ta
        .iter()
        .zip(&tb)
        .all(|(x, y)| x[0].to_bits() == y[0].to_bits() && x[1].to_bits() == y[1].to_bits()));
    assert_eq!(a.max_abs, b.max_abs);
    assert_eq!(a.slip, b.slip);
    assert_eq!(sim.steps_total(), 20_000);
}

#[test]
fn csv_round_trips_torque() {
    let s = Scenario::from_toml_str("duration_s = 0.2", None).unwrap();
    let (_, sim) = run_closed_loop(&s, ControllerKind::FwnnSmo);
    let path = std::env::temp_dir().join(format!("wmr-sim-test-{}.csv", std::process::id()));
    sim.write_csv(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let _ = std::fs::remove_file(&path);
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let il = head.iter().position(|h| *h == "tau_l").unwrap();
    let ir = head.iter().position(|h| *h == "tau_r").unwrap();
    let tq = sim.torques();
    let mut n = 0;
    for (k, l) in lines.enumerate() {
        let f: Vec<&str> = l.split(',').collect();
        assert_eq!(f[il].parse::<f64>().unwrap().to_bits(), tq[k][0].to_bits());
        assert_eq!(f[ir].parse::<f64>().unwrap().to_bits(), tq[k][1].to_bits());
        n += 1;
    }
    assert_eq!(n, 200);
}

#[test]
fn references_are_self_consistent() {
    use wmr_sim::scenario::Reference;
    let refs = [
        Reference::default(),
        Reference::Arc {
            x0: 0.0,
            y0: 0.0,
            theta0: 0.0,
            v: 0.2,
            w: 0.35,
        },
        Reference::FigureEight {
            cx: 0.0,
            cy: 0.0,
            amplitude: 1.0,
            omega: 0.5,
        },
    ];
    let h = 1e-6;
    for r in refs {
        for k in 0..50 {
            let t = 0.37 * k as f64;
            let (a, p, m) = (r.at(t), r.at(t + h), r.at(t - h));
            let d = |i: usize| (p[i] - m[i]) / (2.0 * h);
            // ẋ = v cos θ, ẏ = v sin θ, θ̇ = w, v̇, ẇ.
            assert!((d(0) - a[3] * a[2].cos()).abs() < 1e-6, "{r:?} t {t}");
            assert!((d(1) - a[3] * a[2].sin()).abs() < 1e-6);
            let dth = wmr_control::kinematic::wrap_angle(p[2] - m[2]) / (2.0 * h);
            assert!((dth - a[4]).abs() < 1e-5);
            assert!((d(3) - a[5]).abs() < 1e-5);
            assert!((d(4) - a[6]).abs() < 1e-5, "ẇ {} vs {}", d(4), a[6]);
        }
    }
}
