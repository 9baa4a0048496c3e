//! The plant's own wheels (`[plant.wheels]`): a per-wheel effective rolling radius
//! r·s_k that differs from the nominal r the controller's model uses (worn or inflated tyres,
//! a wrong radius in the robot file, a load-dependent rolling radius).
//!
//! `radius_scale = [s_l, s_r]` (default [1, 1]). Physically, wheel k spinning at ω_k with
//! slip i_k moves its centre over the ground at v_k = r s_k ω_k (1 − i_k), and the ground
//! force a wheel torque τ_k produces is F_k = τ_k/(r s_k).
//!
//! **Scheduled-slip model** (state η_k = v_k/r, referred to the nominal r; [`crate::plant`]):
//!
//! - the encoder reads ω_k = η_k/(s_k (1 − i_k)) (from v_k = r s_k ω_k (1 − i_k));
//! - the η dynamics see the torque τ_k/s_k: the wheel-space model is the Lagrangian of the
//!   ground motion in the coordinates η = v/r, whose generalised force is the virtual work
//!   F_k δx_k/δ(η_k-coordinate) = F_k r = τ_k/s_k. The disturbance τ_d is a torque at the
//!   wheel too (as in the traction model), so the model integrates M̄ η̇ + C̄ η = (τ − τ_d)/s.
//!   The approximation: M̄ holds the wheels' spin inertia I_w as if ω = η (already so for the
//!   slip, which the model ignores there); with a scale the spin energy is I_w η²/(2 s²),
//!   so the wheel-inertia term is off by the factor 1/s² − 1 (∓10 % at s = 1 ± 5 %), on a
//!   term that is small: I_w is about 1 % of M̄'s diagonal for the paper's robot (0.0016 of
//!   0.164 kg·m²), so M̄ is off by about 0.1 %. It is left at I_w.
//!
//! **Traction model**: the wheel's rolling radius is r s_k: its tyre slip is
//! (r s_k ω_k − v_k)/V and its wheel equation I_w ω̇_k = τ_k − τ_d,k − r s_k F_x,k − c_b ω_k.
//!
//! **True slip** (in [`crate::Truth`] and the trace) is the slip relative to the *true*
//! radius r s_k: the schedule's i_k in the scheduled model, `slip_ratio`(ω_k, v_k/(r s_k)) in
//! the traction model. A pure radius error therefore shows as zero true slip, while the
//! controller, which reads ω and assumes r, sees the apparent slip 1 − v_k/(r ω_k) =
//! 1 − s_k (1 − i_k) (−5 % at s = 1.05 without slip: the ground moves faster than r ω). The
//! trace's η stays v_k/r (nominal r), so it differs from ω by the factor s_k even without
//! slip.

use serde::{Deserialize, Serialize};

/// The `[plant.wheels]` table.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct WheelSpec {
    /// Effective rolling radius of [left, right] over the robot's nominal r [1]
    /// (default [1, 1]; [1.05, 1.05]: wheels 5 % larger than the controller's model).
    pub radius_scale: [f64; 2],
}

impl Default for WheelSpec {
    fn default() -> Self {
        Self {
            radius_scale: [1.0, 1.0],
        }
    }
}

impl WheelSpec {
    /// Check every value: each scale in [0.5, 2].
    pub fn validate(&self) -> Result<(), String> {
        for (side, s) in ["left", "right"].iter().zip(self.radius_scale) {
            if !(s.is_finite() && (0.5..=2.0).contains(&s)) {
                return Err(format!(
                    "wheels.radius_scale ({side}) must be in [0.5, 2], got {s}"
                ));
            }
        }
        Ok(())
    }

    /// Encoder speeds ω [rad/s] of the scheduled model from η [rad/s] and slip i [1]:
    /// ω_k = η_k/(s_k (1 − i_k)).
    pub fn encoder(&self, eta: [f64; 2], slip: [f64; 2]) -> [f64; 2] {
        let s = self.radius_scale;
        [
            eta[0] / (s[0] * (1.0 - slip[0])),
            eta[1] / (s[1] * (1.0 - slip[1])),
        ]
    }

    /// A wheel torque [N·m] as it acts on the scheduled model's η dynamics: τ_k/s_k.
    pub fn on_eta(&self, tau: [f64; 2]) -> [f64; 2] {
        [tau[0] / self.radius_scale[0], tau[1] / self.radius_scale[1]]
    }
}
