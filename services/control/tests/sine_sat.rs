//! The sine saturation sat(s, Δ) = sgn(s) for |s| ≥ Δ, sin(π s/(2Δ)) inside, is continuous at
//! ±Δ (the paper's λ = 2/(πΔ) is not), odd, monotone and bounded by 1.

use wmr_control::observer::sine_sat;

#[test]
fn continuous_at_boundary() {
    for delta in [1e-4, 0.01, 0.5, 3.0] {
        for eps in [1e-6, 1e-9, 1e-12] {
            let e = eps * delta;
            for sign in [1.0, -1.0] {
                let inside = sine_sat(sign * (delta - e), delta);
                let outside = sine_sat(sign * (delta + e), delta);
                let at = sine_sat(sign * delta, delta);
                assert!(
                    (inside - outside).abs() < 1e-6,
                    "jump at {}Δ: {inside} vs {outside}",
                    sign
                );
                assert_eq!(at, sign);
            }
        }
        // The paper's λ = 2/(πΔ) would jump from sin(2/π) ≈ 0.594 to 1.
        let paper_inside = (2.0 / (std::f64::consts::PI * delta) * (delta * (1.0 - 1e-12))).sin();
        assert!((1.0 - paper_inside) > 0.4);
    }
}

#[test]
fn odd_monotone_bounded() {
    let delta = 0.3;
    let mut prev = -1.0;
    for k in -1000..=1000 {
        let s = k as f64 * 1e-3;
        let v = sine_sat(s, delta);
        assert!(v >= prev - 1e-15 && v.abs() <= 1.0);
        assert!((v + sine_sat(-s, delta)).abs() < 1e-15);
        prev = v;
    }
}
