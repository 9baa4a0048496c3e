//! `wmr-calibrate`: the calibration drive on simulated plants whose wheels are not the
//! controller's model, the estimator on noisy synthetic kinematics, the refusals, and the
//! binary end to end.
//!
//! Tolerances are ~2× the largest error measured over 20 sensor-noise seeds
//! (`cargo test --release -p wmr-loop --test calibrate -- --ignored --nocapture` prints the
//! table; `docs/calibration.md` has the numbers): lab sensors, scheduled-slip plant, scales
//! 0.049 % (tolerance 0.1 %), bias 0.18 mm/s (tolerance 0.5 mm/s).

use std::path::Path;
use std::process::Command;
use wmr_control::calibration::{CalibrationConfig, CalibrationError, Calibrator};
use wmr_control::Measurement;
use wmr_loop::calibrate::{
    calibrate_scenario, calibration_config, CalibrateError, CalibrationDrive,
};
use wmr_loop::Scenario;
use wmr_model::measured;

/// Lab sensors (σ: pose 1 mm, heading 1 mrad, encoder 0.05 rad/s, 1 kHz) with a ground-speed
/// sensor biased by +10 mm/s (σ 5 mm/s, 1 kHz), and `extra` plant tables.
fn scenario(extra: &str, seed: u64) -> Scenario {
    let text = format!(
        "name = \"calibration-test\"\n[plant]\nseed = {seed}\n{extra}\n\
         [plant.sensors]\nprofile = \"lab\"\n\
         [plant.sensors.ground_speed]\nrate_hz = 1000.0\nsigma = 0.005\nbias = 0.01\n"
    );
    Scenario::from_toml_str(&text, None).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

fn calibrate(s: &Scenario) -> wmr_control::Calibration {
    let (c, run) = calibrate_scenario(s, &CalibrationDrive::default(), calibration_config(s))
        .unwrap_or_else(|e| panic!("{}: {e}", s.name));
    assert!(run.max_position_error_m < 0.02, "tracked gently");
    c
}

/// Each scale within `tol` of the truth and within 4 of its standard errors; the bias within
/// 0.5 mm/s of +10 mm/s.
fn check(c: &wmr_control::Calibration, truth: [f64; 2], tol: f64) {
    for (e, t) in c.encoder_scale.iter().zip(truth) {
        let err = (e.value - t).abs();
        assert!(err < tol, "scale {} vs {t}: {c}", e.value);
        assert!(err < 4.0 * e.se, "error {err} vs se {}: {c}", e.se);
        assert!(e.se < 1e-3, "{c}");
    }
    let b = c.ground_speed_bias.expect("ground speed measured");
    assert!((b.value - 0.01).abs() < 5e-4, "{c}");
    assert!(b.se < 5e-4, "{c}");
}

/// The plant's wheel radius 5 % above the controller's r = 0.05 m, set as the plant robot's r.
#[test]
fn wheels_five_percent_large_by_the_plant_radius() {
    let s = scenario("[plant.robot]\nr = 0.0525", 1);
    assert_eq!(s.controller_config(Default::default()).robot.r, 0.05);
    check(&calibrate(&s), [1.05, 1.05], 1e-3);
}

/// The same through the plant's wheel fault `[plant.wheels] radius_scale`, and unequal
/// wheels: left 0.0515 m, right 0.049 m (s = 1.03, 0.98).
#[test]
fn wheels_by_radius_scale_equal_and_unequal() {
    let s = scenario("[plant.wheels]\nradius_scale = [1.05, 1.05]", 1);
    check(&calibrate(&s), [1.05, 1.05], 1e-3);
    let s = scenario("[plant.wheels]\nradius_scale = [1.03, 0.98]", 2);
    let c = calibrate(&s);
    check(&c, [1.03, 0.98], 1e-3);
    let beta = c.half_track_scale.unwrap();
    assert!((beta.value - 1.0).abs() < 4.0 * beta.se, "{c}");
}

/// On the traction model's dry floor (slip emerges from the tyres; the paper robot's yaw
/// inertia makes the tyres slip while w ramps, which the steadiness filter leaves out) the
/// scales still come out within 0.25 % (measured: 0.084 % worst over 20 seeds); steady turning
/// shows as an effective half track ≈ 1 % wide.
#[test]
fn traction_model_on_a_dry_floor() {
    let s = Scenario::from_toml_str(
        "[plant]\nseed = 1\n[plant.floor]\nmu = 0.8\n[plant.disturbance]\namplitude = [0.0, 0.0]\n\
         [plant.sensors]\nprofile = \"lab\"\n[plant.wheels]\nradius_scale = [1.03, 0.98]\n",
        None,
    )
    .unwrap();
    let (c, _) = calibrate_scenario(&s, &CalibrationDrive::default(), calibration_config(&s))
        .unwrap_or_else(|e| panic!("{e}"));
    assert!((c.encoder_scale[0].value - 1.03).abs() < 2.5e-3, "{c}");
    assert!((c.encoder_scale[1].value - 0.98).abs() < 2.5e-3, "{c}");
    let beta = c.half_track_scale.unwrap().value;
    assert!((1.005..1.02).contains(&beta), "{c}");
    assert!(c.ground_speed_bias.unwrap().value.abs() < 5e-4, "{c}");
}

/// A 64-bit mixer (SplitMix64) and Box–Muller: Gaussian noise without a dependency.
struct Noise(u64);

impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn gauss(&mut self, sigma: f64) -> f64 {
        let u = self.uniform().max(1e-300);
        sigma * (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * self.uniform()).cos()
    }
}

/// Exact kinematics of the calibration drive (its reference path) on wheels of radii s_k r,
/// plus lab noise: the pure estimator recovers unequal wheels and the bias.
#[test]
fn unequal_wheels_from_noisy_synthetic_kinematics() {
    let (r, b, scale, bias) = (0.05, 0.15, [1.03, 0.98], 0.01);
    let d = CalibrationDrive::default();
    let n = ((d.duration_s() + d.settle_s) * 1e3) as usize;
    let refs = d.references([0.0, 0.0, 0.3], 1_000_000, n);
    let mut errs = Vec::new();
    for seed in 1..=5u64 {
        let mut g = Noise(seed);
        let mut cal = Calibrator::new(CalibrationConfig::default());
        for p in &refs {
            let (vl, vr) = (p.v_r - b * p.w_r, p.v_r + b * p.w_r);
            cal.push(&Measurement {
                t_ns: p.t_ns,
                omega_l: vl / (scale[0] * r) + g.gauss(0.05),
                omega_r: vr / (scale[1] * r) + g.gauss(0.05),
                x: p.x_r + g.gauss(0.001),
                y: p.y_r + g.gauss(0.001),
                theta: p.theta_r + g.gauss(0.001),
                v: p.v_r + bias + g.gauss(0.005),
                yaw_rate: p.w_r + g.gauss(0.01),
                valid: measured::ENCODERS
                    | measured::POSITION
                    | measured::HEADING
                    | measured::GROUND_SPEED
                    | measured::YAW_RATE,
                ..Measurement::default()
            });
        }
        let c = cal
            .estimate()
            .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        for (e, t) in c.encoder_scale.iter().zip(scale) {
            assert!((e.value - t).abs() < 1e-3, "seed {seed}: {c}");
            errs.push(e.value - t);
        }
        assert!(
            (c.ground_speed_bias.unwrap().value - bias).abs() < 5e-4,
            "{c}"
        );
    }
    // Not all on one side: the estimate is unbiased.
    assert!(
        errs.iter().any(|e| *e > 0.0) && errs.iter().any(|e| *e < 0.0),
        "{errs:?}"
    );
}

/// A drive without turning cannot separate the wheels without trusting the nominal b: refused.
#[test]
fn a_drive_without_turning_is_refused() {
    let s = scenario("[plant.robot]\nr = 0.0525", 1);
    let straight = CalibrationDrive {
        w: 0.0,
        ..CalibrationDrive::default()
    };
    let e = calibrate_scenario(&s, &straight, calibration_config(&s)).unwrap_err();
    assert!(
        matches!(
            e,
            CalibrateError::Fit(CalibrationError::TooLittleTurning { .. })
        ),
        "{e}"
    );
    assert!(e.to_string().contains("too little turning"), "{e}");
}

/// A wheel that slips during the drive (left 10 % for 2 s) is refused, as is a drive that
/// never moves (speed so low that every window is at rest).
#[test]
fn slip_during_the_drive_is_refused() {
    let s = scenario(
        "[[plant.slip.left]]\nfrom_s = 3.0\nto_s = 5.0\nvalue = 0.1\n[controller.traction]\nenabled = false",
        1,
    );
    let e =
        calibrate_scenario(&s, &CalibrationDrive::default(), calibration_config(&s)).unwrap_err();
    assert!(
        matches!(e, CalibrateError::Fit(CalibrationError::Slipped { .. })),
        "{e}"
    );
    let crawl = CalibrationDrive {
        v: 0.01,
        ..CalibrationDrive::default()
    };
    let s = scenario("", 1);
    let e = calibrate_scenario(&s, &crawl, calibration_config(&s)).unwrap_err();
    assert!(matches!(e, CalibrateError::Fit(_)), "{e}");
}

fn run_bin(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_wmr-calibrate"))
        .args(args)
        .output()
        .expect("run wmr-calibrate");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `wmr-calibrate --scenario FILE --out FILE` writes a fragment with exactly the two keys,
/// which the controller's config accepts; a refused drive exits 1, bad arguments 2.
#[test]
fn the_binary_writes_a_fragment_the_controller_accepts() {
    let dir = wmr_loop::procs::scratch_dir("calibrate");
    let scen = dir.join("wheels.toml");
    std::fs::write(
        &scen,
        "[plant]\nseed = 4\n[plant.robot]\nr = 0.0525\n[plant.sensors]\nprofile = \"lab\"\n\
         [plant.sensors.ground_speed]\nrate_hz = 1000.0\nsigma = 0.005\nbias = 0.01\n",
    )
    .unwrap();
    let out = dir.join("calibration.toml");
    let (code, stdout, stderr) = run_bin(&[
        "--scenario",
        scen.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    assert!(
        stdout.contains("encoder_scale") && stdout.contains("±"),
        "{stdout}"
    );
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.starts_with("# written by wmr-calibrate "), "{text}");
    let doc: toml::Table = toml::from_str(&text).unwrap();
    assert_eq!(doc.len(), 1, "only [controller]: {text}");
    let ctl = doc["controller"].as_table().unwrap();
    assert_eq!(ctl.len(), 2, "{text}");
    let s: Vec<f64> = ctl["encoder_scale"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_float().unwrap())
        .collect();
    assert_eq!(s.len(), 2);
    assert!(s.iter().all(|v| (v - 1.05).abs() < 1e-3), "{text}");
    let est = ctl["estimator"].as_table().unwrap();
    assert_eq!(est.len(), 1, "{text}");
    let bias = est["ground_speed_bias"].as_float().unwrap();
    assert!((bias - 0.01).abs() < 5e-4, "{text}");
    // The fragment's [controller] table as overrides of the controller's config.
    let overrides = toml::to_string(ctl).unwrap();
    let sc = Scenario::load(&scen)
        .unwrap()
        .with_controller_overrides(&overrides)
        .unwrap_or_else(|e| panic!("{e}\n{overrides}"));
    let cfg = sc.controller_config(Default::default());
    assert_eq!(cfg.encoder_scale.to_vec(), s);
    assert_eq!(cfg.estimator.ground_speed_bias, bias);

    // --merge-into: the service's default config, and the scenario itself, with the keys set
    // (a fragment cannot be appended to a file that has a [controller] table).
    let default = wmr_loop::procs::workspace_root().join("services/controller/config/default.toml");
    let merged = dir.join("service.toml");
    let (code, stdout, stderr) = run_bin(&[
        "--scenario",
        scen.to_str().unwrap(),
        "--merge-into",
        default.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let text = std::fs::read_to_string(&merged).unwrap();
    assert!(text.starts_with("# written by wmr-calibrate "), "{text}");
    let doc: toml::Table = toml::from_str(&text).unwrap();
    let orig: toml::Table = toml::from_str(&std::fs::read_to_string(&default).unwrap()).unwrap();
    assert_eq!(doc["service"], orig["service"]);
    assert_eq!(doc["limits"], orig["limits"]);
    let ctl = doc["controller"].as_table().unwrap();
    assert_eq!(ctl["torque_limit"], orig["controller"]["torque_limit"]);
    assert_eq!(ctl["encoder_scale"].as_array().unwrap().len(), 2);
    assert!(ctl["estimator"]["ground_speed_bias"].as_float().is_some());
    let merged_scen = dir.join("wheels-calibrated.toml");
    let (code, _, stderr) = run_bin(&[
        "--scenario",
        scen.to_str().unwrap(),
        "--merge-into",
        scen.to_str().unwrap(),
        "--out",
        merged_scen.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let cfg = Scenario::load(&merged_scen)
        .unwrap()
        .controller_config(Default::default());
    assert!(
        cfg.encoder_scale.iter().all(|v| (v - 1.05).abs() < 1e-3),
        "{cfg:?}"
    );
    assert!((cfg.estimator.ground_speed_bias - 0.01).abs() < 5e-4);

    // Refused: a straight drive (exit 1, the reason on stderr, no fragment written).
    let out2 = dir.join("straight.toml");
    let (code, _, stderr) = run_bin(&[
        "--scenario",
        scen.to_str().unwrap(),
        "--w",
        "0",
        "--out",
        out2.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("too little turning"), "{stderr}");
    assert!(!Path::new(&out2).exists());
    // Bad arguments: exit 2.
    assert_eq!(run_bin(&["--scenario", "/nonexistent.toml"]).0, 2);
    assert_eq!(
        run_bin(&["--scenario", scen.to_str().unwrap(), "--v", "-1"]).0,
        2
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The workspace binary `name` next to this test's executable, if it was built.
fn built(name: &str) -> Option<std::path::PathBuf> {
    let exe = std::env::current_exe().ok()?;
    let dir = exe.parent()?.parent()?;
    let p = dir.join(name);
    p.exists().then_some(p)
}

/// Mode B: `wmr-calibrate --robot r1` against the controller service and the simulated base
/// (`wmr-plant`, lockstep) over Zenoh on loopback: the tool publishes the drive as the planner
/// would and fits the samples it hears. Needs `wmr-controller` and `wmr-plant` built
/// (`cargo build --release -p wmr-controller -p wmr-plant`); skipped with a message if not,
/// and failed in CI (env `CI` set: `scripts/test.sh` builds them first).
#[test]
fn live_calibration_over_zenoh() {
    use std::time::Duration;
    use wmr_loop::procs::{
        finish_plant, free_endpoint, scratch_dir, service_config, start_controller, start_plant,
        Proc,
    };
    if built("wmr-controller").is_none() || built("wmr-plant").is_none() {
        let msg = "build wmr-controller and wmr-plant (release) for the live test";
        assert!(std::env::var_os("CI").is_none(), "{msg}");
        eprintln!("skipped: {msg}");
        return;
    }
    let dir = scratch_dir("calibrate-live");
    let file = dir.join("live.toml");
    std::fs::write(
        &file,
        "name = \"calibrate-live\"\n[plant]\nduration_s = 12.0\nseed = 5\n\
         [plant.initial]\nx = 0.0\ny = 0.0\ntheta = 0.0\nv = 0.0\nw = 0.0\n\
         [plant.robot]\nr = 0.0525\n[plant.sensors]\nprofile = \"lab\"\n\
         [plant.sensors.ground_speed]\nrate_hz = 1000.0\nsigma = 0.005\nbias = 0.01\n",
    )
    .unwrap();
    let sc = Scenario::load(&file).unwrap();
    let config = service_config(&dir, &sc, "fwnn-smo", "robots = [\"r1\"]");
    let ep = free_endpoint();
    let ctrl = start_controller(&ep, &["--config", config.to_str().unwrap()], "error");
    let rec = wmr_loop::remote::WireRecorder::connect(&ep, "r1");
    assert!(rec.wait_alive(
        &wmr_protocol::keys::controllers_alive("r1"),
        Duration::from_secs(20)
    ));
    let out = dir.join("calibration.toml");
    let cal = Proc::spawn(
        "wmr-calibrate",
        Command::new(env!("CARGO_BIN_EXE_wmr-calibrate"))
            .args(["--robot", "r1", "--zenoh-connect", &ep, "--out"])
            .arg(&out)
            .env("RUST_LOG", "error")
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::inherit()),
    );
    // The tool declares the planner's token once it listens: then the base may start.
    assert!(
        rec.wait_alive(
            &wmr_protocol::keys::planner_alive("r1"),
            Duration::from_secs(20)
        ),
        "wmr-calibrate did not come up"
    );
    let plant = start_plant(&ep, &["--scenario", file.to_str().unwrap()]);
    let run = finish_plant(plant, Duration::from_secs(120));
    let (status, stdout) = cal.output(Duration::from_secs(60));
    assert!(run.success(), "plant: {:?}", run.status);
    assert!(status.is_some_and(|s| s.success()), "{stdout}");
    assert!(stdout.contains("controller r = 0.05 m"), "{stdout}");
    let doc: toml::Table = toml::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let ctl = doc["controller"].as_table().unwrap();
    for v in ctl["encoder_scale"].as_array().unwrap() {
        assert!((v.as_float().unwrap() - 1.05).abs() < 1e-3, "{stdout}");
    }
    let bias = ctl["estimator"]["ground_speed_bias"].as_float().unwrap();
    assert!((bias - 0.01).abs() < 5e-4, "{stdout}");
    assert!(ctrl.stop(Duration::from_secs(10)).is_some());
    let _ = std::fs::remove_dir_all(&dir);
}

/// The accuracy table of `docs/calibration.md`: 20 noise seeds per plant, error RMS and
/// worst case of the scales and the bias, and the mean reported standard error.
#[test]
#[ignore = "measurement: run with --ignored --nocapture"]
fn accuracy_over_seeds() {
    let plants: [(&str, &str, [f64; 2], f64); 5] = [
        (
            "r = 0.0525 (scheduled)",
            "[plant.robot]\nr = 0.0525",
            [1.05; 2],
            0.01,
        ),
        (
            "radius_scale 1.05 (scheduled)",
            "[plant.wheels]\nradius_scale = [1.05, 1.05]",
            [1.05; 2],
            0.01,
        ),
        (
            "radius_scale 1.03/0.98 (scheduled)",
            "[plant.wheels]\nradius_scale = [1.03, 0.98]",
            [1.03, 0.98],
            0.01,
        ),
        (
            "radius_scale 1.03/0.98 (traction, μ 0.8)",
            "[plant.wheels]\nradius_scale = [1.03, 0.98]\n[plant.floor]\nmu = 0.8\n\
             [plant.disturbance]\namplitude = [0.0, 0.0]",
            [1.03, 0.98],
            0.01,
        ),
        (
            "r = 0.0525, pose at 50 Hz (scheduled)",
            "[plant.robot]\nr = 0.0525\n[plant.sensors.position]\nrate_hz = 50.0\nsigma = 0.001\n\
             [plant.sensors.heading]\nrate_hz = 50.0\nsigma = 0.001",
            [1.05; 2],
            0.01,
        ),
    ];
    println!(
        "| plant | scale error mean | RMS | worst | mean se | bias error mean [mm/s] | RMS | worst | mean se |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for (name, extra, truth, bias) in plants {
        let (mut es, mut eb, mut ses, mut seb) = (Vec::new(), Vec::new(), 0.0, 0.0);
        for seed in 1..=20 {
            let s = scenario(extra, seed);
            let (c, _) =
                calibrate_scenario(&s, &CalibrationDrive::default(), calibration_config(&s))
                    .unwrap_or_else(|e| panic!("{name} seed {seed}: {e}"));
            for (e, t) in c.encoder_scale.iter().zip(truth) {
                es.push(e.value - t);
                ses += e.se / 40.0;
            }
            let b = c.ground_speed_bias.unwrap();
            eb.push(b.value - bias);
            seb += b.se / 20.0;
        }
        let rms = |v: &[f64]| (v.iter().map(|e| e * e).sum::<f64>() / v.len() as f64).sqrt();
        let worst = |v: &[f64]| v.iter().map(|e| e.abs()).fold(0.0, f64::max);
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        println!(
            "| {name} | {:+.4} % | {:.3} % | {:.3} % | {:.3} % | {:+.3} | {:.3} | {:.3} | {:.3} |",
            100.0 * mean(&es),
            100.0 * rms(&es),
            100.0 * worst(&es),
            100.0 * ses,
            1e3 * mean(&eb),
            1e3 * rms(&eb),
            1e3 * worst(&eb),
            1e3 * seb
        );
    }
}
