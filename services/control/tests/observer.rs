//! The sliding-mode slip observer recovers the slip at every speed because its gains are
//! scheduled with the wheel speed (sliding condition L_j > (2r/l)|η_j|, eq 24/27); with a fixed
//! gain sized for low speed it loses sliding at high speed.

use nalgebra::Vector2;
use wmr_control::observer::{ObserverConfig, SlipObserver};
use wmr_control::RobotParams;

/// Drive the observer with exact signals: wheel ground speeds η(t), slip i, 1 kHz.
/// Returns max |î − i| over the last half of the run (both wheels).
fn run(cfg: &ObserverConfig, eta: impl Fn(f64) -> [f64; 2], slip: [f64; 2], secs: f64) -> f64 {
    let p = RobotParams::default();
    let mut o = SlipObserver::new();
    let dt = 1e-3;
    let mut theta = 0.3;
    let mut worst: f64 = 0.0;
    let n = (secs / dt) as usize;
    for k in 0..n {
        let t = k as f64 * dt;
        let e = eta(t);
        let (v, w) = p.body_speeds(&Vector2::new(e[0], e[1]));
        let omega = Vector2::new(e[0] / (1.0 - slip[0]), e[1] / (1.0 - slip[1]));
        let out = o.update(cfg, &p, theta, v, w, omega, dt, dt);
        if k > n / 2 {
            worst = worst
                .max((out.i_hat[0] - slip[0]).abs())
                .max((out.i_hat[1] - slip[1]).abs());
        }
        // Exact heading: integrate θ̇ = w with the mid-point speed.
        let e2 = eta(t + dt);
        let (_, w2) = p.body_speeds(&Vector2::new(e2[0], e2[1]));
        theta += 0.5 * dt * (w + w2);
    }
    worst
}

#[test]
fn converges_at_every_speed() {
    let cfg = ObserverConfig::default();
    for speed in [2.0, 5.0, 17.0, 40.0, 80.0] {
        for slip in [[0.0, 0.0], [0.3, 0.2], [0.05, 0.6]] {
            let err = run(&cfg, |_| [speed, 1.3 * speed], slip, 1.0);
            assert!(err < 2e-4, "speed {speed} slip {slip:?}: err {err}");
        }
    }
    // Accelerating from 1 to 41 rad/s within 2 s: the low-passed schedule keeps up.
    let err = run(
        &cfg,
        |t| [1.0 + 20.0 * t.min(2.0), 1.0 + 18.0 * t.min(2.0)],
        [0.3, 0.2],
        4.0,
    );
    assert!(err < 1e-3, "ramp: {err}");
}

#[test]
fn fixed_gain_loses_sliding_at_high_speed() {
    // L fixed at 3 rad/s holds sliding only for |η| < 3·l/(2r) = 9 rad/s.
    let fixed = ObserverConfig {
        l0: 3.0,
        kappa: 1e-12,
        ..Default::default()
    };
    assert!(run(&fixed, |_| [5.0, 6.0], [0.3, 0.2], 1.0) < 2e-4);
    assert!(run(&fixed, |_| [40.0, 45.0], [0.3, 0.2], 1.0) > 0.05);
}
