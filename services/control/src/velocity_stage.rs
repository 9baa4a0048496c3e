//! Output mode `velocity`: the stage that takes the kinematic loop's η_d to wheel-speed
//! set-points for a base that closes its own wheel-speed loop (`crate::velocity_output` has
//! the laws): slip compensation (only where slip is kinematic, traction control off), the
//! traction window, then the rate limit. No dynamic loop, no torque.
//!
//! Why no compensation with traction control on: on a tyre the slip is what the wheel speed
//! makes, î = 1 − η̂/ω, and ω_d = η_d ω/η̂ feeds ω back with unit slope; on the dry-floor circle
//! the braking inner wheel ran away into a skid (3.3 m off, against 4.9 mm uncompensated).
//! There the traction window takes its place.

use crate::config::ControllerConfig;
use crate::velocity_output::{
    self, RateLimiter, SlipFilter, VelocityLaw, WheelSpeeds, LIMITED_LEFT, LIMITED_RIGHT,
};
use nalgebra::Vector2;
use wmr_model::Reference;

/// The velocity stage's state: the rate limit's last command and the compensation's slip
/// filter.
#[derive(Clone, Copy, Debug, Default)]
pub struct VelocityStage {
    rate: RateLimiter,
    slip_lp: SlipFilter,
}

/// What the velocity stage commands.
#[derive(Clone, Copy, Debug)]
pub struct VelocityCommand {
    /// The set-points and the wheels a cap changed.
    pub cmd: WheelSpeeds,
    /// The wheels the traction window held [left, right].
    pub held: [bool; 2],
}

impl VelocityStage {
    /// Forget the last command and the filtered slip (a controller reset).
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// The set-points for η_d [rad/s]: `i_inst` is the observer's instantaneous slip [1],
    /// `eta_ground` [rad/s] the sensors' ground-referred wheel speeds, `omega` [rad/s] the
    /// encoders', `r_given` the reference as given (the open-loop law's twist), `dt` [s].
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        cfg: &ControllerConfig,
        eta_d: Vector2<f64>,
        i_inst: Vector2<f64>,
        eta_ground: Vector2<f64>,
        omega: Vector2<f64>,
        r_given: &Reference,
        dt: f64,
    ) -> VelocityCommand {
        let v = &cfg.velocity;
        let i_comp = if cfg.traction.enabled {
            Vector2::zeros()
        } else {
            self.slip_lp.step(v.slip_tau_s, v.slip_jump, i_inst, dt)
        };
        let mut cmd = match v.law {
            VelocityLaw::Compensated => velocity_output::compensate(v, eta_d, i_comp),
            VelocityLaw::OpenLoop => {
                velocity_output::open_loop(v, r_given.v_r, r_given.w_r, cfg.robot.r, cfg.robot.b)
            }
        };
        // The set-point inside the window the tyre's peak slip allows (as torque mode's
        // traction control).
        let held = if cfg.traction.enabled {
            velocity_output::traction_window(
                &mut cmd,
                eta_ground,
                cfg.traction.peak_slip,
                cfg.traction.omega_margin,
            )
        } else {
            0
        };
        VelocityCommand {
            cmd: self.rate.step(v, cmd, omega, dt),
            held: [held & LIMITED_LEFT != 0, held & LIMITED_RIGHT != 0],
        }
    }
}
