//! Config parsing, kinds, learned weights, reset, and "never panics, always finite" of `step`.

use proptest::prelude::*;
use wmr_control::flags::slip as slip_flags;
use wmr_control::{
    ConfigError, Controller, ControllerConfig, ControllerKind, FwnnWeights, Learned,
};
use wmr_control::{Measurement, Reference};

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

#[test]
fn toml_round_trip_and_defaults() {
    let d = ControllerConfig::default();
    let text = toml::to_string(&d).unwrap();
    assert_eq!(ControllerConfig::from_toml_str(&text).unwrap(), d);
    assert_eq!(ControllerConfig::from_toml_str("").unwrap(), d);
    let c = ControllerConfig::from_toml_str("kind = \"asmc\"\n[robust]\nchi = 0.5\n").unwrap();
    assert_eq!(c.kind, ControllerKind::Asmc);
    assert_eq!(c.robust.chi, 0.5);
    assert_eq!(c.robust.k, d.robust.k);
    assert!(matches!(
        ControllerConfig::from_toml_str("bogus = 1"),
        Err(ConfigError::Parse(_))
    ));
    assert!(matches!(
        ControllerConfig::from_toml_str("[robust]\nchi = -1.0"),
        Err(ConfigError::Invalid(_))
    ));
    assert!(matches!(
        ControllerConfig::from_toml_str("[fwnn]\nrules = 16"),
        Err(ConfigError::Invalid(_))
    ));
    // The default: the control notes' 1 kHz gain set, with χ = 0.5 and the nominal-model
    // feedforward for floors with compliant tyres (docs/control.md §15), a torque limit always.
    assert_eq!(
        (
            d.robust.chi,
            d.robust.k,
            d.robust.phi_s,
            d.robust.n,
            d.robust.lambda,
            d.robust.model_feedforward,
            d.torque_limit
        ),
        (0.5, 1.0, 0.5, 1.0, 10.0, true, 3.0)
    );
    assert_eq!(
        (d.kinematic.k1, d.kinematic.k2, d.kinematic.k3),
        (50.0, 50.0, 50.0)
    );
    assert_eq!(d.dt, 1e-3);
}

#[test]
fn kind_names() {
    for k in ControllerKind::ALL {
        assert_eq!(k.name().parse::<ControllerKind>().unwrap(), k);
        let j = serde_json::to_string(&k).unwrap();
        assert_eq!(j, format!("\"{}\"", k.name()));
    }
    assert!("paper".parse::<ControllerKind>().is_err());
}

#[test]
fn learned_weights_survive_reset_and_reload() {
    let mut c = Controller::new(&ControllerConfig::default()).unwrap();
    for k in 0..2000 {
        let (s, r) = circle(k);
        c.step(&s, &r);
    }
    let l = c.learned().unwrap();
    let w = l.fwnn.clone().unwrap();
    assert_eq!(w.rules, 5);
    assert!(
        w.w.iter().flatten().any(|v| *v != 0.0),
        "weights should have adapted"
    );
    c.reset();
    assert_eq!(c.learned().unwrap().fwnn.unwrap(), w);
    let mut fresh = Controller::new(&ControllerConfig::default()).unwrap();
    fresh.load_learned(&l).unwrap();
    assert_eq!(fresh.learned().unwrap().fwnn.unwrap(), w);
    // Shape checks.
    let with = |w: FwnnWeights| Learned {
        fwnn: Some(w),
        ..l.clone()
    };
    let mut bad = w.clone();
    bad.rules = 3;
    assert!(matches!(
        fresh.load_learned(&with(bad)),
        Err(ConfigError::Shape(_))
    ));
    let mut bad = w.clone();
    bad.a[0].pop();
    assert!(fresh.load_learned(&with(bad)).is_err());
    let mut bad = w.clone();
    bad.w[0][0] = f64::NAN;
    assert!(fresh.load_learned(&with(bad)).is_err());
    let mut bad = l.clone();
    bad.e_i = Some([f64::NAN, 0.0]);
    assert!(fresh.load_learned(&bad).is_err());
    let mut asmc = Controller::new(&ControllerConfig {
        kind: ControllerKind::Asmc,
        ..Default::default()
    })
    .unwrap();
    // ASMC checkpoints its adaptive gains, and refuses an FWNN checkpoint.
    let k = asmc.learned().unwrap();
    assert!(k.fwnn.is_none() && k.asmc_k_hat.is_some());
    assert!(asmc.load_learned(&l).is_err());
    assert!(fresh.load_learned(&k).is_err());
    let (s, r) = circle(0);
    assert_ne!(asmc.step(&s, &r).slip_flags & slip_flags::NO_OBSERVER, 0);
}

#[test]
fn deterministic() {
    let run = || {
        let mut c = Controller::new(&ControllerConfig::default()).unwrap();
        (0..500)
            .map(|k| {
                let (s, r) = circle(k);
                c.step(&s, &r).tau
            })
            .collect::<Vec<_>>()
    };
    let a = run();
    let b = run();
    assert!(a
        .iter()
        .zip(&b)
        .all(|(x, y)| x[0].to_bits() == y[0].to_bits() && x[1].to_bits() == y[1].to_bits()));
}

#[test]
fn non_finite_state_resets() {
    let mut c = Controller::new(&ControllerConfig::default()).unwrap();
    let (s, mut r) = circle(0);
    r.x_r = f64::INFINITY;
    let o = c.step(&s, &r);
    assert!(o.numerical_fault);
    assert_eq!(o.tau, [0.0, 0.0]);
    let (s, r) = circle(1);
    let o = c.step(&s, &r);
    assert!(!o.numerical_fault && o.tau.iter().all(|v| v.is_finite()));
}

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        -100.0f64..100.0,
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        -1e300f64..1e300
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    #[test]
    fn step_never_panics(kind in 0usize..3, vals in prop::collection::vec(any_f64(), 60), valid in prop::collection::vec(0u32..32, 6), lim in 0.5f64..20.0) {
        let cfg = ControllerConfig { kind: ControllerKind::ALL[kind], torque_limit: lim, ..Default::default() };
        let mut c = Controller::new(&cfg).unwrap();
        for k in 0..6usize {
            let v = &vals[k * 10..k * 10 + 10];
            let s = Measurement { t_ns: k as u64 * 1_000_000, omega_l: v[0], omega_r: v[1], yaw_rate: v[2], x: v[3], y: v[4], theta: v[5], v: v[6], valid: valid[k], ..Default::default() };
            let r = Reference { t_ns: k as u64 * 1_000_000, x_r: v[7], y_r: v[8], theta_r: v[9], v_r: 1.0, w_r: 1.0, ..Default::default() };
            let o = c.step(&s, &r);
            prop_assert!(o.tau.iter().all(|t| t.is_finite()));
            prop_assert!(o.tau.iter().all(|t| t.abs() <= lim));
        }
    }
}
