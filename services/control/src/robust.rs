//! H∞ robust control law (paper eq 51, corrected) on the dynamic loop (eq 35–37, corrected).
//!
//! The printed surface s = ė + Λe with e a velocity error contains the acceleration, which τ
//! sets directly (an algebraic loop). Consistent form: e = η_d − η̂ [rad/s], e_I = ∫e dt [rad],
//! s = e + Λ e_I [rad/s]. Then M̄ ṡ = −C̄ s − τ + u(x) + τ_d with
//! u = M̄(η̇_d + Λ e) + C̄(η_d + Λ e_I) (the FWNN's target), and the law
//! τ = û + K sat(s, φ_s) + N e_I + s/(2χ²) [N·m] (eq 51: Ŵᵀû is Ŵᵀφ̂ = û; χ > 0, not χ < 0;
//! the continuous sine saturation replaces sgn so that K does not chatter by ±K).
//!
//! Sampling: with a zero-order hold at T_s the translational mode (eigenvalue λ_min(M̄) ≈ 0.0166
//! kg·m²) of the loop s/(2χ²) has the discrete pole 1 − T_s/(2χ² λ_min), so it needs
//! T_s/(2χ² λ_min) < 2, i.e. χ > √(T_s/(4 λ_min)) ≈ 0.123 at 1 kHz. The paper's χ = 0.01 needs
//! T_s < 6.6 µs. Anti-windup: e_I is not integrated on a wheel whose torque saturates in the
//! direction the error would push it, and |e_I| ≤ `e_i_max`.

use crate::dynamic_loop::{NominalModel, SurfaceState};
use crate::observer::sine_sat;
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use wmr_params::Params;

/// The H∞ robust law and the sliding surface s = e + Λ e_I (eq 36, 51).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Params)]
#[serde(default, deny_unknown_fields)]
pub struct RobustConfig {
    /// Attenuation level χ [√(rad/s / N·m)·…]: gain 1/(2χ²) [N·m/(rad/s)] on s.
    #[param(default = 0.5, unit = "√(rad/s/N·m)", range = "(0, inf)")]
    pub chi: f64,
    /// Switching gain K [N·m].
    #[param(default = 1.0, unit = "N·m", range = "[0, inf)")]
    pub k: f64,
    /// Boundary layer φ_s of sat(s, φ_s) [rad/s].
    #[param(default = 0.5, unit = "rad/s", range = "(0, inf)")]
    pub phi_s: f64,
    /// Integral gain N [N·m/rad] on e_I.
    #[param(default = 1.0, unit = "N·m/rad", range = "[0, inf)")]
    pub n: f64,
    /// Surface slope Λ [1/s].
    #[param(default = 10.0, unit = "1/s", range = "[0, inf)")]
    pub lambda: f64,
    /// Anti-windup clamp |e_I| ≤ e_i_max [rad].
    #[param(default = 5.0, unit = "rad", range = "(0, inf)")]
    pub e_i_max: f64,
    /// Add the nominal-model term M̄(η̇_d + Λe) + C̄(η_d + Λe_I) (not in the paper; ablation).
    #[param(default = true)]
    pub model_feedforward: bool,
}

/// The minimum χ for which s/(2χ²) is stable at period `ts` [s] on inertia `lambda_min`.
pub fn chi_min(ts: f64, lambda_min: f64) -> f64 {
    (ts / (4.0 * lambda_min)).sqrt()
}

/// The H∞ law τ = û + g s + N e_I + K sat(s, φ) [+ the nominal model] [N·m] for the FWNN's
/// output `u_hat` [N·m], with its slope on s — g₀ = 1/(2χ²) plus the sine saturation's
/// Kπ/(2φ_s) plus the model's on e — kept at `g_max` [N·m/(rad/s)] or below: above it g and
/// the model's slope shrink by the same factor κ and the boundary layer widens to φ_s/κ
/// (K's amplitude is kept).
pub fn hinf_torque(
    rb: &RobustConfig,
    u_hat: Vector2<f64>,
    x: &SurfaceState,
    model: &NominalModel,
    g_max: f64,
) -> Vector2<f64> {
    let g0 = 1.0 / (2.0 * rb.chi * rb.chi);
    let ff = if rb.model_feedforward { 1.0 } else { 0.0 };
    let slope = g0 + rb.k * std::f64::consts::FRAC_PI_2 / rb.phi_s + ff * model.slope;
    let kappa = (g_max / slope).min(1.0);
    let (g, phi) = (g0 * kappa, rb.phi_s / kappa);
    let mut tau = u_hat + x.s * g + x.e_i * rb.n;
    tau.x += rb.k * sine_sat(x.s.x, phi);
    tau.y += rb.k * sine_sat(x.s.y, phi);
    if rb.model_feedforward {
        tau += model.ff + model.on_e * kappa;
    }
    tau
}
