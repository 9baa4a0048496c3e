//! What the base takes as its command (`[plant.base]`, or the robot file's `[base]`): wheel
//! torques, or wheel speeds tracked by the base's own inner wheel-speed PI loop, as on most
//! ROS 2 bases (a motor driver in velocity mode under `diff_drive_controller`).
//!
//! - `kind = "torque"` (default): the command is the wheel torque τ [N·m], as before;
//! - `kind = "velocity"`: the command is the encoder wheel speed set-point ω_d [rad/s], held
//!   over the period; the base's loop (a motor driver's, faster than the sample rate: it runs
//!   `loop_hz`, n = loop_hz · dt sub-steps per period) computes at every sub-step of length
//!   h = dt/n, on its own encoder speed ω [rad/s] (noise-free: the driver's encoder),
//!
//!   e = ω_d − ω,   τ = clamp(K_p e + I, ±τ_max),   I ← I + K_i e h (not while saturated
//!   in the direction of e: conditional-integration anti-windup),
//!
//!   with K_p = J ω_b and K_i = J ω_b²/4 (ω_b = 2π `bandwidth_hz` [rad/s], J = `inertia`
//!   [kg·m²]: on inertia J the loop's poles are a double pole at −ω_b/2, critically damped).
//!   The trace and the torque report record the period's mean applied τ;
//!   `[plant.actuator] torque_limit` still clips every sub-step's τ after the loop.
//!
//! J defaults to the diagonal element M̄₁₁ of the wheel-space inertia (what one wheel drives
//! when the other holds its speed: a drive tuned per wheel). Its discrete stability is
//! checked (`validate`): K_p h on the robot's smallest inertia λ_min(M̄) (both wheels driving
//! alike) below 1, and in the traction model, where a wheel on ice is left with its own I_w,
//! K_p h / I_w below 2.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use wmr_model::RobotParams;

/// The command a base takes.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum BaseKind {
    /// Wheel torques τ [N·m].
    #[default]
    Torque,
    /// Encoder wheel speeds ω_d [rad/s], tracked by the base's PI loop.
    Velocity,
}

/// `[plant.base]`: the base's command and its wheel-speed loop.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct BaseSpec {
    /// Which command the base takes.
    pub kind: BaseKind,
    /// Bandwidth f_b of the wheel-speed loop [Hz] (ω_b = 2π f_b = K_p / J).
    pub bandwidth_hz: f64,
    /// Torque limit τ_max of the wheel-speed loop [N·m].
    pub torque_limit: f64,
    /// Inertia J [kg·m²] the loop is tuned for (absent: M̄₁₁ of the robot).
    pub inertia: Option<f64>,
    /// Rate of the loop [Hz]: a whole multiple of the sample rate 1/dt.
    pub loop_hz: f64,
}

impl Default for BaseSpec {
    fn default() -> Self {
        Self {
            kind: BaseKind::Torque,
            bandwidth_hz: 40.0,
            torque_limit: 3.0,
            inertia: None,
            loop_hz: 20_000.0,
        }
    }
}

impl BaseSpec {
    /// The loop's inertia J [kg·m²] for robot `p`.
    pub fn inertia_of(&self, p: &RobotParams) -> f64 {
        self.inertia.unwrap_or_else(|| p.m_bar()[(0, 0)])
    }

    /// Loop sub-steps per period of `dt` [s] (at least 1).
    pub fn substeps(&self, dt: f64) -> u32 {
        ((self.loop_hz * dt).round() as u32).max(1)
    }

    /// The loop's gains (K_p [N·m/(rad/s)], K_i [N·m/rad]) for robot `p`.
    pub fn gains(&self, p: &RobotParams) -> (f64, f64) {
        let j = self.inertia_of(p);
        let wb = std::f64::consts::TAU * self.bandwidth_hz;
        (j * wb, j * wb * wb / 4.0)
    }

    /// Check every value (`dt` [s]: the plant's period; `free_wheel`: the plant model lets a
    /// wheel spin free of the ground, the traction model). Refused: a loop rate that is not a
    /// whole multiple of the sample rate; a step gain K_p h / λ_min(M̄) ≥ 1; with a free
    /// wheel, K_p h / I_w ≥ 2 (it would diverge on ice).
    pub fn validate(&self, p: &RobotParams, dt: f64, free_wheel: bool) -> Result<(), String> {
        if !(self.bandwidth_hz.is_finite() && self.bandwidth_hz > 0.0) {
            return Err(format!(
                "base.bandwidth_hz must be > 0 Hz, got {}",
                self.bandwidth_hz
            ));
        }
        if !(self.torque_limit.is_finite() && self.torque_limit > 0.0) {
            return Err(format!(
                "base.torque_limit must be > 0 N·m, got {}",
                self.torque_limit
            ));
        }
        if let Some(j) = self.inertia {
            if !(j.is_finite() && j > 0.0) {
                return Err(format!("base.inertia must be > 0 kg·m², got {j}"));
            }
        }
        let n = self.loop_hz * dt;
        if !(self.loop_hz.is_finite() && n >= 0.999 && (n - n.round()).abs() < 1e-6) {
            return Err(format!(
                "base.loop_hz must be a whole multiple of the sample rate {} Hz, got {}",
                1.0 / dt,
                self.loop_hz
            ));
        }
        if self.kind == BaseKind::Velocity {
            let (kp, _) = self.gains(p);
            let h = dt / f64::from(self.substeps(dt));
            let chassis = kp * h / p.m_bar().symmetric_eigenvalues().min();
            if chassis >= 1.0 {
                return Err(format!(
                    "base: wheel-speed loop K_p = {kp:.3} N·m/(rad/s) is {chassis:.2} per loop \
                     step on λ_min(M̄): lower base.bandwidth_hz or raise base.loop_hz"
                ));
            }
            let free = kp * h / p.i_w;
            if free_wheel && free >= 2.0 {
                return Err(format!(
                    "base: wheel-speed loop K_p = {kp:.3} N·m/(rad/s) is {free:.2} per loop step \
                     on a free wheel (I_w = {} kg·m²): unstable on ice, lower base.bandwidth_hz \
                     or base.inertia, or raise base.loop_hz",
                    p.i_w
                ));
            }
        }
        Ok(())
    }
}

/// The base's wheel-speed PI loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpeedLoop {
    kp: f64,
    ki: f64,
    tau_max: f64,
    integral: Vector2<f64>,
}

impl SpeedLoop {
    /// The loop of a validated spec for robot `p`, integrator at zero.
    pub fn new(spec: &BaseSpec, p: &RobotParams) -> Self {
        let (kp, ki) = spec.gains(p);
        Self {
            kp,
            ki,
            tau_max: spec.torque_limit,
            integral: Vector2::zeros(),
        }
    }

    /// Integrator I [N·m] as if the loop had been holding torque `tau` (a base already
    /// rolling at the start of a run holds the torque that keeps it rolling).
    pub fn preload(&mut self, tau: [f64; 2]) {
        let m = self.tau_max;
        self.integral = Vector2::new(tau[0].clamp(-m, m), tau[1].clamp(-m, m));
    }

    /// The torque [N·m] for set-points ω_d and encoder speeds ω [rad/s] over a loop step of
    /// `dt` [s] (non-finite set-points count as 0).
    pub fn torque(&mut self, omega_d: [f64; 2], omega: [f64; 2], dt: f64) -> [f64; 2] {
        let mut tau = [0.0; 2];
        for k in 0..2 {
            let target = if omega_d[k].is_finite() {
                omega_d[k]
            } else {
                0.0
            };
            let e = target - omega[k];
            let raw = self.kp * e + self.integral[k];
            tau[k] = raw.clamp(-self.tau_max, self.tau_max);
            let wound = raw != tau[k] && raw * e > 0.0;
            if !wound {
                self.integral[k] =
                    (self.integral[k] + self.ki * e * dt).clamp(-self.tau_max, self.tau_max);
            }
        }
        tau
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn velocity() -> BaseSpec {
        BaseSpec {
            kind: BaseKind::Velocity,
            ..BaseSpec::default()
        }
    }

    #[test]
    fn gains_follow_the_bandwidth_on_the_translational_inertia() {
        let p = RobotParams::default();
        let (kp, ki) = velocity().gains(&p);
        let j = p.m_bar()[(0, 0)];
        let wb = std::f64::consts::TAU * velocity().bandwidth_hz;
        assert!((kp - j * wb).abs() < 1e-12 && (ki - j * wb * wb / 4.0).abs() < 1e-9);
        assert!(velocity().validate(&p, 1e-3, true).is_ok());
        // 200 Hz would be 2.1 per loop step on a free wheel: refused on a traction floor.
        let fast = BaseSpec {
            bandwidth_hz: 200.0,
            ..velocity()
        };
        assert!(fast.validate(&p, 1e-3, true).is_err());
        assert!(fast.validate(&p, 1e-3, false).is_ok());
        // A loop rate that is not a multiple of the sample rate.
        let odd = BaseSpec {
            loop_hz: 1500.0,
            ..velocity()
        };
        assert!(odd.validate(&p, 1e-3, false).is_err());
    }

    #[test]
    fn the_loop_drives_a_free_inertia_to_its_set_point_within_the_torque_limit() {
        let p = RobotParams::default();
        let spec = velocity();
        let j = spec.inertia_of(&p);
        let mut pi = SpeedLoop::new(&spec, &p);
        let mut w = [0.0, 0.0];
        let dt = 1e-4;
        let mut max_tau: f64 = 0.0;
        for _ in 0..20000 {
            let tau = pi.torque([20.0, -10.0], w, dt);
            max_tau = max_tau.max(tau[0].abs()).max(tau[1].abs());
            for k in 0..2 {
                w[k] += tau[k] / j * dt;
            }
        }
        assert!(max_tau <= spec.torque_limit);
        assert!(
            (w[0] - 20.0).abs() < 0.05 && (w[1] + 10.0).abs() < 0.05,
            "{w:?}"
        );
    }

    #[test]
    fn the_integrator_does_not_wind_up_while_saturated() {
        let p = RobotParams::default();
        let spec = BaseSpec {
            torque_limit: 0.1,
            ..velocity()
        };
        let mut pi = SpeedLoop::new(&spec, &p);
        // A wheel held at rest (a stalled motor) for 5 s against a set-point of 50 rad/s.
        for _ in 0..5000 {
            assert_eq!(pi.torque([50.0, 0.0], [0.0, 0.0], 1e-3)[0], 0.1);
        }
        // Released at the set-point: the integrator did not grow past its limit.
        assert!(pi.integral.x <= 0.1);
        let tau = pi.torque([50.0, 0.0], [50.0, 0.0], 1e-3);
        assert!(tau[0] <= 0.1 && tau[1] == 0.0);
    }
}
