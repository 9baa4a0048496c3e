//! Sliding-mode slip observer with the sine saturation (paper eq 13–27, corrected).
//!
//! Heading kinematics: θ̇ = 2v/l − 2r η_l/l = −2v/l + 2r η_r/l, η_k = (1 − i_k) ω_k (eq 13 with the
//! right-wheel sign fixed; eq 14 defines rates, not angles). Two virtual headings:
//! θ̂₁' = 2v/l + ν₁, θ̂₂' = −2v/l + ν₂, s_j = θ − θ̂_j, ν_j = L_j sat(s_j, Δ_j) + L s_j (eq 15).
//! Then ṡ₁ = −2r η_l/l − ν₁ and ṡ₂ = 2r η_r/l − ν₂, so on the sliding surface the equivalent
//! injections give ĝ_l = −(l/2r) ν₁ ≈ η_l and ĝ_r = +(l/2r) ν₂ ≈ η_r.
//!
//! Changed from the paper: the paper forms î_k = 1 − ĝ_k/ω_k (eq 18) and feeds the control law
//! η̂ = (1 − î)ω; with î clipped to [0, i_max] a braking skid (η > ω, true slip negative) was
//! read as no slip, and when ω crossed zero î jumped to i_max and the loop drove the wheel
//! backwards (measured on MuJoCo: −385 rad/s with the ground moving forward). Here the law gets
//! the observer's own ground-speed estimate η̂ = ĝ (identical to (1 − î)ω wherever the old î
//! was not clipped), and the slip is reported with both signs by `wmr_model::slip_ratio`
//! (1 − ĝ/ω under traction, ω/ĝ − 1 in a skid), bounded by ±i_max, held while both |ω_k| and
//! |ĝ_k| are too small for a ratio.
//!
//! Sliding condition (eq 24/27): L_j > (2r/l)|η_j|. Gains are scheduled with a low-passed
//! bound ω̄_j ≥ |η_j|: the larger of the encoder speed (ω ≥ η under traction) and the
//! ground-speed bound (|v| + b|θ̇|)/r (η > ω in a skid): L_j = L₀ + κ (2r/l) ω̄_j. The boundary
//! layer scales with it, Δ_j = π L_j/(2 k_layer), so that the in-layer linear gain
//! L_j π/(2Δ_j) = k_layer [1/s] is the same at every speed (a fixed Δ would make the discrete
//! observer unstable at high speed and sluggish at low speed).
//!
//! Discrete time (not in the paper): inside the layer the observer is the first-order loop
//! ṡ = −(k_layer + L) s + (the heading rate it has not explained), integrated over the measured
//! interval dt. Forward Euler makes that loop oscillate for (k_layer + L)·dt > 1 and diverge
//! above 2 — at 200 Hz with the 1 kHz gains. Both linear gains are therefore scheduled from dt
//! by the exact discretisation (`crate::discrete`): K_d = (1 − e^{−K dt})/dt with
//! K = k_layer + L, each gain scaled by K_d/K (and Δ with it), so that the step gain K_d·dt
//! stays below 1 at every rate and a lost sample (one interval of 2 dt) is the same step as two
//! of dt. At 1 kHz K_d = 0.82 K; at 100 Hz K_d = 98 s⁻¹.

use crate::discrete::effective_rate;
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use std::f64::consts::FRAC_PI_2;
use wmr_model::{eta_of_slip, slip_ratio, RobotParams};
use wmr_params::Params;

/// Sine saturation (eq 19 with λ = π/(2Δ)): sgn(s) for |s| ≥ Δ, sin(π s/(2Δ)) inside.
///
/// The paper's λ = 2/(πΔ) gives sin(2/π) ≈ 0.59 at s = Δ⁻, a jump to 1; λ = π/(2Δ) is continuous
/// with a continuous first derivative (zero slope at ±Δ). Δ ≤ 0 degenerates to sgn.
#[inline]
pub fn sine_sat(s: f64, delta: f64) -> f64 {
    if delta <= 0.0 || s.abs() >= delta {
        if s > 0.0 {
            1.0
        } else if s < 0.0 {
            -1.0
        } else {
            0.0
        }
    } else {
        (FRAC_PI_2 * s / delta).sin()
    }
}

/// The sliding-mode slip observer (eq 15–19, sine saturation): the slip ratio î of each
/// wheel from its encoder speed, the motor torque and the model.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Params)]
#[serde(default, deny_unknown_fields)]
pub struct ObserverConfig {
    /// Linear gain L [1/s] of eq 15.
    #[param(default = 5.0, unit = "1/s", range = "[0, inf)")]
    pub l_lin: f64,
    /// Speed-independent part L₀ of the switching gain [rad/s].
    #[param(default = 1.0, unit = "rad/s", range = "(0, inf)")]
    pub l0: f64,
    /// Margin κ [1] on the sliding condition L_j > (2r/l)|η_j|.
    #[param(default = 1.5, unit = "1", range = "(0, inf)")]
    pub kappa: f64,
    /// In-layer linear gain k_layer = L_j π/(2Δ_j) [1/s] of the continuous observer (scheduled
    /// down with the interval, see the module doc).
    #[param(default = 400.0, unit = "1/s", range = "(0, inf)")]
    pub k_layer: f64,
    /// Time constant of the low-passed |ω_j| used for the schedule [s].
    #[param(default = 0.2, unit = "s", range = "(0, inf)")]
    pub omega_tau_s: f64,
    /// Below this max(|ω_k|, |η̂_k|) [rad/s] î_k is held (flag HELD_*).
    #[param(default = 0.5, unit = "rad/s", range = "[0, inf)")]
    pub omega_min: f64,
    /// Bound of the reported |î| [1].
    #[param(default = 0.95, unit = "1", range = "[0, 1)")]
    pub i_max: f64,
    /// Time constant of the low-pass on the *published* slip estimate [s] (0: none). The
    /// control law always uses the instantaneous î (so η̂ = ĝ has no extra lag).
    #[param(default = 0.01, unit = "s", range = "[0, inf)")]
    pub report_tau_s: f64,
    /// Health guard (not in the paper): when |ĝ_k − η_k| exceeds guard_rel·|η_k| + guard_abs
    /// [rad/s], η_k = (v ∓ b θ̇)/r from the ground-speed and yaw-rate sensors, the observer has
    /// left its sliding surface (a grip transient beyond its gain) and is re-seeded on the
    /// surface of η_k (0: no guard) [1].
    #[param(default = 0.2, unit = "1", range = "[0, inf)")]
    pub guard_rel: f64,
    /// Absolute part of the health guard [rad/s].
    #[param(default = 2.0, unit = "rad/s", range = "[0, inf)")]
    pub guard_abs: f64,
}

/// Output of one observer step, and of the slip stage (without an observer: η̂ = ω, zero
/// slip, `NO_OBSERVER`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ObserverOutput {
    /// Slip estimate î [1], [left, right] (instantaneous, two-signed).
    pub i_hat: Vector2<f64>,
    /// Published slip estimate: î low-passed with `report_tau_s` [1].
    pub i_report: Vector2<f64>,
    /// Ground-referred wheel speed estimate η̂ = ĝ [rad/s] (used by the control law).
    pub eta_hat: Vector2<f64>,
    /// Sliding variables s₁, s₂ [rad].
    pub s: Vector2<f64>,
    /// `crate::flags::slip` bits.
    pub flags: u32,
}

/// Sliding-mode slip observer state.
#[derive(Clone, Copy, Debug, Default)]
pub struct SlipObserver {
    init: bool,
    theta_hat: Vector2<f64>,
    omega_bar: Vector2<f64>,
    i_hat: Vector2<f64>,
    i_report: Vector2<f64>,
    prior: Option<Vector2<f64>>,
    reseed: [Option<f64>; 2],
    /// The virtual headings' rates θ̂̇_j = ±2v/l + ν_j of the last update [rad/s]: integrated
    /// over the interval that has elapsed when the next sample arrives (a lost sample makes
    /// that interval longer, and the prediction must span it).
    rate: Option<Vector2<f64>>,
}

impl SlipObserver {
    /// Fresh observer (initialised on the first update).
    pub fn new() -> Self {
        Self::default()
    }
    /// Forget the dynamic state (and any prior).
    pub fn reset(&mut self) {
        *self = Self::default();
    }
    /// Whether the first update has run.
    pub fn is_initialised(&self) -> bool {
        self.init
    }
    /// Current instantaneous slip estimate î [1] (zero before the first update).
    pub fn slip(&self) -> Vector2<f64> {
        self.i_hat
    }
    /// Slip prior [1] for the first update (warm start after a restart): the observer starts on
    /// the sliding surface that this slip implies instead of the no-slip one, with î = prior.
    /// Bounded by ±i_max at use; ignored once the observer is initialised.
    pub fn set_prior(&mut self, i_hat: Vector2<f64>) {
        if !self.init {
            self.prior = Some(i_hat);
        }
    }
    /// Re-seed wheel `j` at the next update on the sliding surface of ground-referred speed
    /// `eta` [rad/s] (ĝ_j = eta there), keeping its slip estimate continuous.
    pub fn reseed(&mut self, j: usize, eta: f64) {
        if self.init && eta.is_finite() {
            self.reseed[j] = Some(eta);
        }
    }

    /// All state finite.
    pub fn is_finite(&self) -> bool {
        self.theta_hat
            .iter()
            .chain(self.omega_bar.iter())
            .chain(self.i_hat.iter())
            .all(|v| v.is_finite())
    }

    /// The linear gains (k_layer, L) [1/s] used over an interval dt [s]: both scaled by
    /// K_d/K, K = k_layer + L, K_d its exact discretisation.
    pub fn scheduled_gains(cfg: &ObserverConfig, dt: f64) -> (f64, f64) {
        let k = cfg.k_layer + cfg.l_lin;
        let rho = if k > 0.0 {
            effective_rate(k, dt) / k
        } else {
            1.0
        };
        (cfg.k_layer * rho, cfg.l_lin * rho)
    }

    /// Switching gain L_j [rad/s] and layer Δ_j [rad] at the bound ω̄_j with the scheduled
    /// in-layer gain `k_layer` [1/s].
    fn gains(cfg: &ObserverConfig, p: &RobotParams, omega_bar: f64, k_layer: f64) -> (f64, f64) {
        let l = p.track();
        let big_l = cfg.l0 + cfg.kappa * (2.0 * p.r / l) * omega_bar;
        let delta = std::f64::consts::PI * big_l / (2.0 * k_layer.max(1e-9));
        (big_l, delta)
    }

    fn injection(l_lin: f64, big_l: f64, delta: f64, s: f64) -> f64 {
        big_l * sine_sat(s, delta) + l_lin * s
    }

    /// s such that the injection equals `nu` (monotone; bisection), for a bump-free start.
    fn inverse_injection(l_lin: f64, big_l: f64, delta: f64, nu: f64) -> f64 {
        let (mut lo, mut hi) = (-1.0e3, 1.0e3);
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            if Self::injection(l_lin, big_l, delta, mid) < nu {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    /// One step: heading θ [rad], ground speed v [m/s], yaw rate w [rad/s], encoder speeds
    /// ω [rad/s], the interval dt [s] elapsed since the last update (the virtual headings are
    /// predicted over it) and the base's sample period [s] the gains are scheduled from (it
    /// is the interval the injection computed now acts over).
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        cfg: &ObserverConfig,
        p: &RobotParams,
        theta: f64,
        v: f64,
        w: f64,
        omega: Vector2<f64>,
        dt: f64,
        period: f64,
    ) -> ObserverOutput {
        let l = p.track();
        let g = l / (2.0 * p.r);
        // Predict the virtual headings to this sample over the elapsed interval.
        if let Some(rate) = self.rate {
            self.theta_hat += rate * dt;
        }
        // |η_k| ≤ (|v| + b|θ̇|)/r whatever the slip.
        let ground_bound = (v.abs() + p.b * w.abs()) / p.r;
        let bound = |k: usize| omega[k].abs().max(ground_bound);
        let (k_layer, l_lin) = Self::scheduled_gains(cfg, period);
        if !self.init {
            // Start on the sliding surface assuming no slip: ν₁ = −(2r/l)ω_l, ν₂ = (2r/l)ω_r;
            // with a prior î, on the one it implies: ĝ = η(ω, î) instead of ω.
            self.omega_bar = Vector2::new(bound(0), bound(1));
            let prior = self
                .prior
                .take()
                .map(|p| p.map(|v| v.clamp(-cfg.i_max, cfg.i_max)));
            let g0 = match prior {
                Some(p) => Vector2::new(eta_of_slip(omega[0], p[0]), eta_of_slip(omega[1], p[1])),
                None => omega,
            };
            for j in 0..2 {
                let (big_l, delta) = Self::gains(cfg, p, self.omega_bar[j], k_layer);
                let nu = if j == 0 { -g0[0] / g } else { g0[1] / g };
                let s = Self::inverse_injection(l_lin, big_l, delta, nu);
                self.theta_hat[j] = theta - s;
            }
            self.i_hat = prior.unwrap_or_else(Vector2::zeros);
            self.i_report = self.i_hat;
            self.init = true;
        }
        for j in 0..2 {
            if let Some(eta) = self.reseed[j].take() {
                let (big_l, delta) = Self::gains(cfg, p, self.omega_bar[j], k_layer);
                let nu = if j == 0 { -eta / g } else { eta / g };
                self.theta_hat[j] = theta - Self::inverse_injection(l_lin, big_l, delta, nu);
            }
        }
        let alpha = crate::discrete::lowpass_gain(cfg.omega_tau_s, dt);
        let mut out = ObserverOutput::default();
        let mut nu = Vector2::zeros();
        for j in 0..2 {
            self.omega_bar[j] += alpha * (bound(j) - self.omega_bar[j]);
            let (big_l, delta) = Self::gains(cfg, p, self.omega_bar[j], k_layer);
            let s = wmr_model::wrap_angle(theta - self.theta_hat[j]);
            out.s[j] = s;
            nu[j] = Self::injection(l_lin, big_l, delta, s);
        }
        let g_hat = Vector2::new(-g * nu[0], g * nu[1]);
        self.rate = Some(Vector2::new(2.0 * v / l + nu[0], -2.0 * v / l + nu[1]));
        for j in 0..2 {
            if omega[j].abs().max(g_hat[j].abs()) > cfg.omega_min {
                self.i_hat[j] = slip_ratio(omega[j], g_hat[j]).clamp(-cfg.i_max, cfg.i_max);
            } else {
                out.flags |= if j == 0 {
                    crate::flags::slip::HELD_LEFT
                } else {
                    crate::flags::slip::HELD_RIGHT
                };
            }
        }
        out.i_hat = self.i_hat;
        let beta = crate::discrete::lowpass_gain(cfg.report_tau_s, dt);
        self.i_report += (self.i_hat - self.i_report) * beta;
        out.i_report = self.i_report;
        out.eta_hat = g_hat;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn sat_basic() {
        assert_eq!(sine_sat(2.0, 1.0), 1.0);
        assert_eq!(sine_sat(-2.0, 1.0), -1.0);
        assert_eq!(sine_sat(0.0, 1.0), 0.0);
        assert!((sine_sat(0.5, 1.0) - (std::f64::consts::FRAC_PI_4).sin()).abs() < 1e-15);
    }
}
