//! Discrete-time gains scheduled from the measured sample interval.
//!
//! Every first-order law of the controller has the continuous form ẋ = k (u − x) [k in 1/s].
//! Integrated with forward Euler over a sample interval dt the step is x += k·dt (u − x): exact
//! only for k·dt ≪ 1, oscillating for k·dt > 1 and unstable for k·dt > 2 — which is what a
//! 100 Hz base (dt = 10 ms) or a burst of lost samples does to a gain tuned at 1 kHz. The
//! exact (zero-order-hold) discretisation of the same law is x += (1 − e^{−k dt}) (u − x): the
//! same response at every rate, never above 1, so no gain scheduled with it can make a loop
//! oscillate or diverge by itself, whatever the interval (see `docs/control.md` §16).

/// Step gain 1 − e^{−k·dt} [1] of the first-order law ẋ = k (u − x) over an interval dt [s]
/// (k [1/s] ≤ 0 or dt ≤ 0: 0). In (0, 1); ≈ k·dt for k·dt ≪ 1.
#[inline]
pub fn step_gain(k: f64, dt: f64) -> f64 {
    if k > 0.0 && dt > 0.0 {
        -(-k * dt).exp_m1()
    } else {
        0.0
    }
}

/// The rate k_d = (1 − e^{−k·dt})/dt [1/s] that, used in a forward-Euler step of length dt,
/// gives the exact step [`step_gain`]: k_d → k for k·dt → 0 and k_d·dt < 1 always.
#[inline]
pub fn effective_rate(k: f64, dt: f64) -> f64 {
    if dt > 0.0 {
        step_gain(k, dt) / dt
    } else {
        k.max(0.0)
    }
}

/// Step gain of a first-order low-pass with time constant τ [s] over dt [s] (τ ≤ 0: 1, no
/// filtering).
#[inline]
pub fn lowpass_gain(tau_s: f64, dt: f64) -> f64 {
    if tau_s > 0.0 {
        step_gain(1.0 / tau_s, dt)
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_steps_match_euler() {
        let g = step_gain(5.0, 1e-3);
        assert!((g - 5e-3).abs() < 2e-5);
        assert!((effective_rate(400.0, 1e-6) - 400.0).abs() < 0.1);
    }

    #[test]
    fn large_steps_stay_below_one() {
        for dt in [1e-3, 5e-3, 1e-2, 0.1, 10.0] {
            let g = step_gain(405.0, dt);
            assert!(g > 0.0 && g < 1.0 + 1e-15, "{dt}: {g}");
            assert!(effective_rate(405.0, dt) * dt <= 1.0);
        }
        assert_eq!(step_gain(0.0, 1e-3), 0.0);
        assert_eq!(lowpass_gain(0.0, 1e-3), 1.0);
    }

    #[test]
    fn two_half_steps_equal_one_step() {
        // Exactness: the discretisation composes, so a lost sample (one 2 ms step instead of two
        // 1 ms steps) gives the same filter state.
        let (k, u) = (50.0, 1.0);
        let g1 = step_gain(k, 1e-3);
        let x2 = {
            let x = g1 * u;
            x + g1 * (u - x)
        };
        let x1 = step_gain(k, 2e-3) * u;
        assert!((x1 - x2).abs() < 1e-15);
    }
}
