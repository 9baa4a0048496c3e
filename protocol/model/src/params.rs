//! Robot parameters and the wheel-space model matrices M̄, C̄ of the paper's section V (eq 63).
//!
//! Wheel order is always `[left, right]`. The wheel-space state is the ground-referred wheel
//! speed η = (1 − i) ω [rad/s]. The corrected model (see `docs/control.md`):
//!
//! M̄ η̇ + C̄(θ̇) η + τ_d = τ, M̄ = [[M1, M2], [M2, M1]],
//! M1 = r²(m b² + I)/(4b²) + I_w, M2 = r²(m b² − I)/(4b²),
//! C̄ = c θ̇ [[0, −1], [1, 0]], c = m_c d r²/(2b) (the paper prints r²/(2b²): not a torque).

use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};
use wmr_params::Params;

/// Physical parameters of the differential-drive robot the controller assumes (the paper's
/// robot by default; `wmr-calibrate` measures a real one).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Params)]
#[serde(default, deny_unknown_fields)]
pub struct RobotParams {
    /// Wheel radius r [m].
    #[param(default = 0.05, unit = "m", range = "(0, inf)")]
    pub r: f64,
    /// Half track b [m] (track width l = 2b).
    #[param(default = 0.15, unit = "m", range = "(0, inf)")]
    pub b: f64,
    /// Distance d of the centre of mass ahead of the axle [m].
    #[param(default = 0.3, unit = "m", range = "(-inf, inf)")]
    pub d: f64,
    /// Platform mass m_c [kg].
    #[param(default = 10.0, unit = "kg", range = "(0, inf)")]
    pub m_c: f64,
    /// Mass of one wheel with its motor m_o [kg].
    #[param(default = 1.0, unit = "kg", range = "[0, inf)")]
    pub m_o: f64,
    /// Platform inertia about the vertical axis I_c [kg·m²].
    #[param(default = 4.625, unit = "kg·m²", range = "[0, inf)")]
    pub i_c: f64,
    /// Wheel + motor inertia about the wheel axle I_w [kg·m²].
    #[param(default = 0.0016, unit = "kg·m²", range = "(0, inf)")]
    pub i_w: f64,
    /// Wheel + motor inertia about a wheel diameter I_m [kg·m²].
    #[param(default = 0.0004, unit = "kg·m²", range = "[0, inf)")]
    pub i_m: f64,
}

impl RobotParams {
    /// Total mass m = m_c + 2 m_o [kg].
    pub fn mass(&self) -> f64 {
        self.m_c + 2.0 * self.m_o
    }
    /// Total yaw inertia I = m_c d² + 2 m_o b² + I_c + 2 I_m [kg·m²].
    pub fn inertia(&self) -> f64 {
        self.m_c * self.d * self.d + 2.0 * self.m_o * self.b * self.b + self.i_c + 2.0 * self.i_m
    }
    /// Track width l = 2b [m].
    pub fn track(&self) -> f64 {
        2.0 * self.b
    }
    /// Wheel-space inertia matrix M̄ [kg·m²].
    pub fn m_bar(&self) -> Matrix2<f64> {
        let k = self.r * self.r / (4.0 * self.b * self.b);
        let mb2 = self.mass() * self.b * self.b;
        let i = self.inertia();
        let m1 = k * (mb2 + i) + self.i_w;
        let m2 = k * (mb2 - i);
        Matrix2::new(m1, m2, m2, m1)
    }
    /// Coriolis coefficient c = m_c d r²/(2b) [kg·m²], so that C̄ = c θ̇ [[0, −1], [1, 0]].
    pub fn c_coef(&self) -> f64 {
        self.m_c * self.d * self.r * self.r / (2.0 * self.b)
    }
    /// C̄(θ̇) [kg·m²/s] for yaw rate θ̇ [rad/s].
    pub fn c_bar(&self, theta_dot: f64) -> Matrix2<f64> {
        let c = self.c_coef() * theta_dot;
        Matrix2::new(0.0, -c, c, 0.0)
    }
    /// Body speeds (v [m/s], θ̇ [rad/s]) of ground-referred wheel speeds η [rad/s].
    pub fn body_speeds(&self, eta: &Vector2<f64>) -> (f64, f64) {
        (
            self.r * (eta.x + eta.y) / 2.0,
            self.r * (eta.y - eta.x) / (2.0 * self.b),
        )
    }
    /// Wheel speeds η [rad/s] of body speeds v [m/s], w [rad/s] (eq 34 with the missing 1/r).
    pub fn wheel_speeds(&self, v: f64, w: f64) -> Vector2<f64> {
        Vector2::new((v - self.b * w) / self.r, (v + self.b * w) / self.r)
    }
    /// True if every parameter is inside its declared range and the wheel-space inertia M̄ is
    /// positive definite (a robot that can be accelerated).
    pub fn is_valid(&self) -> bool {
        self.check_ranges("").is_ok()
            && self.m_bar().determinant() > 0.0
            && self.m_bar()[(0, 0)] > 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn paper_numbers() {
        let p = RobotParams::default();
        assert!((p.mass() - 12.0).abs() < 1e-12);
        assert!((p.inertia() - 5.5708).abs() < 1e-12);
        let m = p.m_bar();
        assert!((m[(0, 0)] - 0.163844).abs() < 1e-5);
        assert!((m[(0, 1)] + 0.147244).abs() < 1e-5);
        assert!((p.c_coef() - 0.025).abs() < 1e-12);
        let lmin = m[(0, 0)] + m[(0, 1)];
        assert!((lmin - 0.0166).abs() < 1e-4);
    }
}
