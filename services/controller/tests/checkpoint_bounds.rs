//! Hostile checkpoints are refused and the controller starts cold.
//!
//! Each case writes a checkpoint file into a checkpoint directory, as the service would find
//! it after a restart, restores it with the service's own `wmr_controller::checkpoint::restore`
//! into a `Controller` of the shipped default configuration, and steps that controller: the
//! restore must report `false`, the network must be the cold one, and every torque must stay
//! within `controller.torque_limit` and every FWNN output within rules × `fwnn.w_max` (the
//! bound of a network inside its box). Before the bounds check, weights of 1e300 were
//! restored and reached the output. A checkpoint written by `save` from a trained controller
//! must still be accepted, bit for bit.

use std::path::{Path, PathBuf};

use wmr_control::{ControlOutput, Controller, ControllerConfig, ControllerKind, Learned};
use wmr_controller::checkpoint;
use wmr_controller::config::ServiceConfig;
use wmr_model::{Measurement, Reference};

fn config() -> ControllerConfig {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/default.toml");
    let text = std::fs::read_to_string(file).unwrap();
    ServiceConfig::from_toml_str(&text).unwrap().controller
}

fn dir(case: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "wmr-checkpoint-bounds-{}-{case}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Sample k of a unit circle at 1 m/s, 1 kHz, the robot 1 mm off it
/// (so the FWNN has an error to learn from).
fn circle(k: u64) -> (Measurement, Reference) {
    let t = k as f64 * 1e-3;
    let s = Measurement {
        t_ns: k * 1_000_000,
        omega_l: 17.0,
        omega_r: 23.0,
        yaw_rate: 1.0,
        x: t.cos() * 1.001,
        y: t.sin(),
        theta: t + std::f64::consts::FRAC_PI_2,
        v: 1.0,
        valid: wmr_model::measured::ALL & !wmr_model::measured::MEASURED_TORQUE,
        ..Default::default()
    };
    let r = Reference {
        t_ns: k * 1_000_000,
        x_r: t.cos(),
        y_r: t.sin(),
        theta_r: t + std::f64::consts::FRAC_PI_2,
        v_r: 1.0,
        w_r: 1.0,
        ..Default::default()
    };
    (s, r)
}

const TRAIN_STEPS: u64 = 3000;

fn trained(cfg: &ControllerConfig) -> Controller {
    let mut c = Controller::new(cfg).unwrap();
    for k in 0..TRAIN_STEPS {
        let (s, r) = circle(k);
        c.step(&s, &r);
    }
    c
}

/// Steps `c` on from the checkpoint's time; returns the largest |τ| and |û| seen.
fn run_on(c: &mut Controller) -> (f64, f64) {
    let mut worst = (0.0f64, 0.0f64);
    for k in TRAIN_STEPS..TRAIN_STEPS + 1000 {
        let (s, r) = circle(k);
        let out: ControlOutput = c.step(&s, &r);
        for v in out.tau.iter().chain(&out.u_hat) {
            assert!(v.is_finite(), "non-finite output {out:?}");
        }
        worst.0 = worst.0.max(out.tau[0].abs()).max(out.tau[1].abs());
        worst.1 = worst.1.max(out.u_hat[0].abs()).max(out.u_hat[1].abs());
    }
    worst
}

#[test]
fn a_trained_checkpoint_written_by_save_round_trips() {
    let cfg = config();
    let c = trained(&cfg);
    let l = c.learned().unwrap();
    let w = l.fwnn.as_ref().unwrap();
    assert!(
        w.w.iter().flatten().any(|v| v.abs() > 1e-6),
        "the weights adapted"
    );
    assert!(l.slip.is_some() && l.e_i.is_some() && l.t_ns.is_some());
    let file = checkpoint::path(&dir("roundtrip"), "r1");
    checkpoint::save(&file, &l).unwrap();
    assert!(!file.with_extension("json.tmp").exists(), "renamed");
    let mut fresh = Controller::new(&cfg).unwrap();
    assert!(checkpoint::restore(&file, &mut fresh), "accepted");
    assert_eq!(fresh.learned().unwrap().fwnn, l.fwnn, "bit for bit");
    let (tau, _) = run_on(&mut fresh);
    assert!(tau <= cfg.torque_limit);
    // ASMC as well.
    let asmc_cfg = ControllerConfig {
        kind: ControllerKind::Asmc,
        ..cfg
    };
    let a = trained(&asmc_cfg).learned().unwrap();
    let file = checkpoint::path(&dir("roundtrip-asmc"), "r1");
    checkpoint::save(&file, &a).unwrap();
    let mut fresh = Controller::new(&asmc_cfg).unwrap();
    assert!(checkpoint::restore(&file, &mut fresh));
    assert_eq!(fresh.learned().unwrap().asmc_k_hat, a.asmc_k_hat);
}

/// A hostile checkpoint: a name, the controller kind it is for, and the file's text.
fn hostile_cases(
    good: &Learned,
    good_asmc: &Learned,
) -> Vec<(&'static str, ControllerKind, String)> {
    let json = |l: &Learned| serde_json::to_string(l).unwrap();
    let edit = |f: &dyn Fn(&mut Learned)| {
        let mut l = good.clone();
        f(&mut l);
        json(&l)
    };
    let fw = ControllerKind::FwnnSmo;
    let text = json(good);
    let w0 = serde_json::to_string(&good.fwnn.as_ref().unwrap().w[0][0]).unwrap();
    vec![
        (
            "weights-1e300",
            fw,
            edit(&|l| {
                for row in &mut l.fwnn.as_mut().unwrap().w {
                    *row = [1e300, -1e300];
                }
            }),
        ),
        (
            "one-weight-just-out",
            fw,
            edit(&|l| l.fwnn.as_mut().unwrap().w[2][1] = 5.01),
        ),
        (
            "dilation-zero",
            fw,
            edit(&|l| l.fwnn.as_mut().unwrap().a[1][0] = 0.0),
        ),
        (
            "centre-1e300",
            fw,
            edit(&|l| l.fwnn.as_mut().unwrap().b[0][4] = 1e300),
        ),
        (
            "scale-subnormal",
            fw,
            edit(&|l| l.fwnn.as_mut().unwrap().input_scale[3] = 1e-310),
        ),
        ("slip-prior-5", fw, edit(&|l| l.slip = Some([5.0, 0.1]))),
        (
            "slip-prior-minus-1",
            fw,
            edit(&|l| l.slip = Some([0.1, -1.0])),
        ),
        ("integral-1e300", fw, edit(&|l| l.e_i = Some([1e300, 0.0]))),
        ("t-ns-max", fw, edit(&|l| l.t_ns = Some(u64::MAX))),
        (
            "wrong-rule-count",
            fw,
            edit(&|l| {
                let f = l.fwnn.as_mut().unwrap();
                f.rules = 6;
                f.w.push([0.0; 2]);
                f.a.push(vec![0.7; 8]);
                f.b.push(vec![0.0; 8]);
            }),
        ),
        (
            "short-row",
            fw,
            edit(&|l| {
                l.fwnn.as_mut().unwrap().b[3].pop();
            }),
        ),
        // JSON has no NaN or infinity: such files do not parse (serde_json writes NaN as null).
        ("nan-literal", fw, text.replacen(&w0, "NaN", 1)),
        ("null-weight", fw, text.replacen(&w0, "null", 1)),
        ("overflowing-literal", fw, text.replacen(&w0, "1e999", 1)),
        ("torn-file", fw, text[..text.len() / 2].to_string()),
        ("asmc-gain-1e300", ControllerKind::Asmc, {
            let mut l = good_asmc.clone();
            l.asmc_k_hat = Some([1e300, 0.5]);
            json(&l)
        }),
        ("asmc-gain-negative", ControllerKind::Asmc, {
            let mut l = good_asmc.clone();
            l.asmc_k_hat = Some([0.5, -0.5]);
            json(&l)
        }),
    ]
}

#[test]
fn hostile_checkpoints_are_refused_and_the_torque_stays_bounded() {
    let cfg = config();
    let good = trained(&cfg).learned().unwrap();
    let asmc_cfg = ControllerConfig {
        kind: ControllerKind::Asmc,
        ..cfg.clone()
    };
    let good_asmc = trained(&asmc_cfg).learned().unwrap();
    let u_max = cfg.fwnn.rules as f64 * cfg.fwnn.w_max;
    for (name, kind, text) in hostile_cases(&good, &good_asmc) {
        let cfg = ControllerConfig {
            kind,
            ..cfg.clone()
        };
        let file = checkpoint::path(&dir(name), "r1");
        std::fs::write(&file, &text).unwrap();
        let mut c = Controller::new(&cfg).unwrap();
        let cold = c.learned().unwrap();
        assert!(!checkpoint::restore(&file, &mut c), "{name}: refused");
        assert_eq!(c.learned().unwrap(), cold, "{name}: still cold");
        let (tau, u_hat) = run_on(&mut c);
        assert!(tau <= cfg.torque_limit, "{name}: |τ| = {tau}");
        assert!(u_hat <= u_max, "{name}: |û| = {u_hat}");
        println!("{name}: refused, max |τ| = {tau:.3} N·m, max |û| = {u_hat:.3} N·m");
    }
}

#[test]
fn load_learned_names_the_field_and_value() {
    let cfg = config();
    let good = trained(&cfg).learned().unwrap();
    let mut c = Controller::new(&cfg).unwrap();
    let mut l = good.clone();
    l.fwnn.as_mut().unwrap().w[3][1] = 1e300;
    let e = c.load_learned(&l).unwrap_err().to_string();
    assert!(e.contains("w[3][1]") && e.contains("1e300"), "{e}");
    let mut l = good.clone();
    l.fwnn.as_mut().unwrap().w[0][0] = f64::NAN;
    let e = c.load_learned(&l).unwrap_err().to_string();
    assert!(e.contains("w[0][0]") && e.contains("NaN"), "{e}");
    let mut l = good;
    l.slip = Some([5.0, 0.0]);
    let e = c.load_learned(&l).unwrap_err().to_string();
    assert!(e.contains("slip[0]") && e.contains("5e0"), "{e}");
}
