//! Adaptive sliding-mode controller (ASMC), the paper's comparison baseline.
//!
//! Same kinematic loop and surface s = e + Λ e_I as the FWNN controller, no slip observer
//! (η̂ = ω), nominal model feedforward u_nom = M̄(η̇_d + Λe) + C̄(η_d + Λ e_I) and an adaptive
//! switching gain: τ = u_nom + k_d s + K̂ ∘ sat(s, φ) [N·m],
//! K̂_k' = γ |s_k| − σ (K̂_k − K₀), K̂ ∈ [0, K_max] (frozen while the torque saturates).

use crate::observer::sine_sat;
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use wmr_params::Params;

/// Adaptive sliding-mode control: the paper's comparison law (`kind = "asmc"`,
/// `"asmc-smo"`).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Params)]
#[serde(default, deny_unknown_fields)]
pub struct AsmcConfig {
    /// Linear gain k_d on s [N·m/(rad/s)].
    #[param(default = 5.0, unit = "N·m/(rad/s)", range = "[0, inf)")]
    pub k_d: f64,
    /// Initial / rest switching gain K₀ [N·m].
    #[param(default = 0.5, unit = "N·m", range = "[0, inf)")]
    pub k0: f64,
    /// Adaptation rate γ [N·m/rad].
    #[param(default = 20.0, unit = "N·m/rad", range = "[0, inf)")]
    pub gamma: f64,
    /// Upper bound K_max [N·m].
    #[param(default = 5.0, unit = "N·m", range = "[0, inf)")]
    pub k_max: f64,
    /// Leakage σ [1/s].
    #[param(default = 0.5, unit = "1/s", range = "[0, inf)")]
    pub leakage: f64,
    /// Boundary layer φ [rad/s].
    #[param(default = 0.5, unit = "rad/s", range = "(0, inf)")]
    pub phi: f64,
}

/// ASMC adaptive state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Asmc {
    /// Adaptive switching gains K̂ [N·m].
    pub k_hat: Vector2<f64>,
}

impl Asmc {
    /// Initial state.
    pub fn new(cfg: &AsmcConfig) -> Self {
        Self {
            k_hat: Vector2::new(cfg.k0, cfg.k0),
        }
    }
    /// Feedback part κ k_d s + K̂ ∘ sat(s, φ/κ) [N·m]: both slopes on s scaled by κ ∈ (0, 1]
    /// (the controller's discrete-stability bound), K̂'s amplitude kept.
    pub fn feedback(&self, cfg: &AsmcConfig, s: Vector2<f64>, kappa: f64) -> Vector2<f64> {
        let k_d = cfg.k_d * kappa;
        let phi = cfg.phi / kappa;
        Vector2::new(
            k_d * s.x + self.k_hat.x * sine_sat(s.x, phi),
            k_d * s.y + self.k_hat.y * sine_sat(s.y, phi),
        )
    }
    /// One Euler step of the gain adaptation.
    pub fn adapt(&mut self, cfg: &AsmcConfig, s: Vector2<f64>, dt: f64) {
        for k in 0..2 {
            let d = cfg.gamma * s[k].abs() - cfg.leakage * (self.k_hat[k] - cfg.k0);
            self.k_hat[k] = (self.k_hat[k] + dt * d).clamp(0.0, cfg.k_max);
        }
    }
    /// State finite.
    pub fn is_finite(&self) -> bool {
        self.k_hat.iter().all(|v| v.is_finite())
    }
}
