//! The FWNN's block Jacobians A = ∂φ/∂â, B = ∂φ/∂b̂ match central finite differences to 1e-7,
//! and φ_j depends only on row j (the block structure the O(n·m) update relies on).

use nalgebra::SVector;
use wmr_control::fwnn::{Fwnn, FwnnConfig, N_IN};

fn perturbed(rules: usize, seed: u64) -> (Fwnn, SVector<f64, N_IN>) {
    let cfg = FwnnConfig {
        rules,
        ..Default::default()
    };
    let mut f = Fwnn::new(&cfg);
    // Deterministic pseudo-random parameters and input (LCG), so rows differ.
    let mut st = seed;
    let mut rnd = || {
        st = st
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((st >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    for j in 0..rules {
        for i in 0..N_IN {
            f.a[(j, i)] = 0.4 + 0.5 * (rnd() + 1.0);
            f.b[(j, i)] = 0.8 * rnd();
        }
    }
    let x = SVector::<f64, N_IN>::from_fn(|_, _| 0.7 * rnd());
    (f, x)
}

#[test]
fn jacobians_match_finite_differences() {
    let h = 1e-6;
    let mut worst: f64 = 0.0;
    for (rules, seed) in [(3, 1u64), (7, 2), (15, 3)] {
        let (f, x) = perturbed(rules, seed);
        let ev = f.eval(&x);
        for j in 0..rules {
            for i in 0..N_IN {
                for which in 0..2 {
                    let mut fp = f;
                    let mut fm = f;
                    if which == 0 {
                        fp.a[(j, i)] += h;
                        fm.a[(j, i)] -= h;
                    } else {
                        fp.b[(j, i)] += h;
                        fm.b[(j, i)] -= h;
                    }
                    let dp = fp.eval(&x).phi;
                    let dm = fm.eval(&x).phi;
                    for jj in 0..rules {
                        let fd = (dp[jj] - dm[jj]) / (2.0 * h);
                        let an = if jj != j {
                            0.0
                        } else if which == 0 {
                            ev.jac_a[(j, i)]
                        } else {
                            ev.jac_b[(j, i)]
                        };
                        let err = (fd - an).abs();
                        worst = worst.max(err);
                        assert!(
                            err < 1e-7,
                            "rules {rules} rule {j} input {i} {}: fd {fd} vs {an}",
                            ["a", "b"][which]
                        );
                    }
                }
            }
        }
        // φ must be non-trivial for the check to mean something.
        assert!(ev.phi.iter().take(rules).any(|p| p.abs() > 1e-3));
    }
    eprintln!("worst |fd − analytic| = {worst:e}");
}
