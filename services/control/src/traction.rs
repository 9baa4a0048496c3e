//! Traction control (TCS / ABS practice, not in the paper): keep each wheel's slip inside the
//! tyre's usable range by limiting its torque, whatever the control law asks.
//!
//! Past the tyre's peak slip (|i| ≈ 0.1–0.2 on hard floors) more slip gives less force, and a
//! wheel that has lost grip decouples from the chassis: torque then only spins the wheel's own
//! inertia I_w. So per wheel k, with η̂_k = (v̂ ∓ b θ̇)/r the ground-referred wheel speed from
//! the ground-speed and yaw-rate sensors (not the slip observer's, so that traction control
//! does not depend on the observer's health) and i_p = `peak_slip`, the
//! encoder speed ω_k is kept in the window that |i| ≤ i_p allows, widened by `omega_margin` so
//! that a robot at rest can start:
//! ω_hi = max(η̂/(1 − i_p), η̂(1 − i_p)) + m, ω_lo = min(η̂/(1 − i_p), η̂(1 − i_p)) − m [rad/s].
//! Outside the window a wheel-speed loop on the wheel's own inertia takes over (select-low /
//! select-high against the law's torque):
//! τ ≤ T̂ + (I_w/T_w)(ω_hi − ω) when ω > ω_hi, τ ≥ T̂ + (I_w/T_w)(ω_lo − ω) when ω < ω_lo,
//! where T̂_k = r F̂_x,k [N·m] is the ground's reaction torque on the wheel from a disturbance
//! observer on the wheel's own dynamics, T̂ = lowpass(τ_applied − I_w ω̇, `dob_tau_s`): the
//! torque the floor takes, so that the limited wheel keeps delivering what the floor can give
//! instead of being cut to zero. T_w = `wheel_tau_s` sets the wheel-speed loop's bandwidth;
//! over a sample interval dt it acts with the exact discretisation of that first-order loop
//! (step gain 1 − e^{−dt/T_w} < 1, `crate::discrete`), so it is stable at any rate, and the
//! disturbance observer's low-pass likewise.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use wmr_params::Params;

/// Traction control (docs/traction-model.md): each wheel's slip kept within ±peak_slip (widened
/// by omega_margin) by a wheel-speed loop of time constant wheel_tau_s on a ground-torque
/// observer (dob_tau_s).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Params)]
#[serde(default, deny_unknown_fields)]
pub struct TractionConfig {
    /// Limit the wheels' slip (false: the law's torque passes unchanged).
    #[param(default = true)]
    pub enabled: bool,
    /// Largest |slip| the wheels are allowed, just below the tyre's force peak [1] (the magic
    /// formula with B = 10, C = 1.9 peaks at |i| = tan(π/(2C))/B ≈ 0.109).
    #[param(default = 0.08, unit = "1", range = "(0, 1)")]
    pub peak_slip: f64,
    /// Widening of the allowed wheel-speed window [rad/s] (lets a robot start from rest).
    #[param(default = 0.5, unit = "rad/s", range = "[0, inf)")]
    pub omega_margin: f64,
    /// Time constant T_w of the wheel-speed loop that holds a wheel at the window's edge [s].
    #[param(default = 0.01, unit = "s", range = "(0, inf)")]
    pub wheel_tau_s: f64,
    /// Time constant of the ground-torque disturbance observer's low-pass [s].
    #[param(default = 0.01, unit = "s", range = "(0, inf)")]
    pub dob_tau_s: f64,
}

/// What traction control did to one step's torque.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TractionOutput {
    /// Torque after the limit [N·m].
    pub tau: Vector2<f64>,
    /// The limit bound on [left, right] (the law asked for more slip than allowed).
    pub limited: [bool; 2],
    /// Ground reaction torque estimate T̂ [N·m].
    pub t_hat: Vector2<f64>,
}

/// Traction-control state: the wheel disturbance observer.
#[derive(Clone, Copy, Debug, Default)]
pub struct TractionControl {
    t_hat: Vector2<f64>,
    last: Option<(Vector2<f64>, Vector2<f64>)>,
}

/// The wheel-speed window [ω_lo, ω_hi] [rad/s] that |slip| ≤ `peak` allows at ground-referred
/// speed `eta` [rad/s], widened by `margin`.
pub fn omega_window(eta: f64, peak: f64, margin: f64) -> (f64, f64) {
    let a = eta / (1.0 - peak);
    let b = eta * (1.0 - peak);
    (a.min(b) - margin, a.max(b) + margin)
}

impl TractionControl {
    /// Fresh state.
    pub fn new() -> Self {
        Self::default()
    }

    /// Forget the observer state.
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// All state finite.
    pub fn is_finite(&self) -> bool {
        self.t_hat.iter().all(|v| v.is_finite())
    }

    /// Record the torque commanded for the period that starts now [N·m].
    pub fn applied(&mut self, omega: Vector2<f64>, tau: Vector2<f64>) {
        self.last = Some((omega, tau));
    }

    /// Update the disturbance observer with the new encoder speeds `omega` [rad/s] after `dt`
    /// [s] (the elapsed interval; `period` [s], the base's sample period, sets the wheel-speed
    /// loop's step) (with `measured` the torque the base reports it applied over that period, if it
    /// does, else the last command), then limit the law's torque `tau` [N·m] given the
    /// ground-referred speeds `eta` [rad/s]. `i_w` is the wheel's own inertia [kg·m²].
    #[allow(clippy::too_many_arguments)]
    pub fn limit(
        &mut self,
        cfg: &TractionConfig,
        i_w: f64,
        tau: Vector2<f64>,
        omega: Vector2<f64>,
        eta: Vector2<f64>,
        measured: Option<Vector2<f64>>,
        dt: f64,
        period: f64,
    ) -> TractionOutput {
        if let Some((omega0, cmd0)) = self.last {
            let tau0 = measured.unwrap_or(cmd0);
            let a = crate::discrete::lowpass_gain(cfg.dob_tau_s, dt);
            for k in 0..2 {
                let t_meas = tau0[k] - i_w * (omega[k] - omega0[k]) / dt;
                self.t_hat[k] += a * (t_meas - self.t_hat[k]);
            }
        }
        let mut out = TractionOutput {
            tau,
            limited: [false; 2],
            t_hat: self.t_hat,
        };
        if !cfg.enabled {
            return out;
        }
        // τ − T̂ = k_w (ω* − ω) moves ω by k_w·dt/I_w of the gap in one step: the exact step.
        let k_w = i_w * crate::discrete::effective_rate(1.0 / cfg.wheel_tau_s, period);
        for k in 0..2 {
            let (lo, hi) = omega_window(eta[k], cfg.peak_slip, cfg.omega_margin);
            if omega[k] > hi {
                let cap = self.t_hat[k] + k_w * (hi - omega[k]);
                if tau[k] > cap {
                    out.tau[k] = cap;
                    out.limited[k] = true;
                }
            } else if omega[k] < lo {
                let floor = self.t_hat[k] + k_w * (lo - omega[k]);
                if tau[k] < floor {
                    out.tau[k] = floor;
                    out.limited[k] = true;
                }
            }
        }
        out
    }
}

/// The floor cannot deliver the path's longitudinal acceleration: traction control holds both
/// wheels (`held`) while they push the same way (`push`: the torques [N·m] or the wheel-speed
/// set-points [rad/s]), the reference ahead (x_e > 0 [m]): then the reference is slowed. (One
/// wheel held is a yaw demand: slowing the path does little for it, and the catch-up then asks
/// for more.)
pub fn floor_cannot_follow(held: [bool; 2], push: Vector2<f64>, x_e: f64) -> bool {
    held[0] && held[1] && push[0] * push[1] > 0.0 && x_e > 0.0
}

/// Slip flags per wheel: `TRACTION_*` where traction control held it, `SPIN_*` where the
/// encoder speed ω [rad/s] is over 1.5 × the ground-referred speed η̂ + 5 rad/s.
pub fn wheel_flags(held: [bool; 2], omega: Vector2<f64>, eta_ground: Vector2<f64>) -> u32 {
    use crate::flags::slip as slip_flags;
    let mut flags = 0;
    for k in 0..2 {
        let (traction, spin) = if k == 0 {
            (slip_flags::TRACTION_LEFT, slip_flags::SPIN_LEFT)
        } else {
            (slip_flags::TRACTION_RIGHT, slip_flags::SPIN_RIGHT)
        };
        if held[k] {
            flags |= traction;
        }
        if omega[k].abs() > 1.5 * eta_ground[k].abs() + 5.0 {
            flags |= spin;
        }
    }
    flags
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_has_both_signs() {
        let (lo, hi) = omega_window(20.0, 0.2, 1.0);
        assert!((hi - 26.0).abs() < 1e-12 && (lo - 15.0).abs() < 1e-12);
        let (lo, hi) = omega_window(-20.0, 0.2, 1.0);
        assert!((lo + 26.0).abs() < 1e-12 && (hi + 15.0).abs() < 1e-12);
    }

    /// A free wheel (no ground force) under a large law torque is held at the window's edge
    /// instead of spinning up: the loop on I_w is stable.
    #[test]
    fn holds_a_free_wheel_at_the_edge() {
        let cfg = TractionConfig::default();
        let (i_w, dt) = (0.0016, 1e-3);
        let mut tc = TractionControl::new();
        let eta = Vector2::new(10.0, 10.0);
        let mut omega = eta;
        for _ in 0..2000 {
            let out = tc.limit(&cfg, i_w, Vector2::new(5.0, -5.0), omega, eta, None, dt, dt);
            tc.applied(omega, out.tau);
            omega += out.tau * (dt / i_w);
        }
        let (lo, hi) = omega_window(10.0, cfg.peak_slip, cfg.omega_margin);
        assert!((omega.x - hi).abs() < 0.05, "{}", omega.x);
        assert!((omega.y - lo).abs() < 0.05, "{}", omega.y);
    }
}
