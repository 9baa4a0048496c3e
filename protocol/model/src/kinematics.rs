//! Kinematics shared by every system: angle wrap and the tracking error in the robot frame.
//!
//! The one definition of the tracking error (paper eq 28), Δ = reference − actual, expressed
//! in the robot frame of the actual pose:
//! x_e = cos θ Δx + sin θ Δy [m] (ahead positive), y_e = −sin θ Δx + cos θ Δy [m] (left
//! positive), θ_e = wrap(θ_r − θ) [rad] (counter-clockwise positive, in (−π, π]).

use crate::signals::Reference;

/// Wrap an angle to (−π, π] [rad].
pub fn wrap_angle(a: f64) -> f64 {
    let tau = 2.0 * std::f64::consts::PI;
    let mut w = a - tau * (a / tau).round();
    if w <= -std::f64::consts::PI {
        w += tau;
    } else if w > std::f64::consts::PI {
        w -= tau;
    }
    w
}

/// Tracking error of a pose against a reference, in the robot frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TrackingError {
    /// Longitudinal error x_e [m] (reference ahead of the robot: positive).
    pub x_e: f64,
    /// Lateral error y_e [m] (reference to the robot's left: positive).
    pub y_e: f64,
    /// Heading error θ_e = wrap(θ_r − θ) [rad].
    pub theta_e: f64,
}

/// Tracking error (paper eq 28) of pose (x [m], y [m], θ [rad]) against the reference `r`.
pub fn tracking_error(x: f64, y: f64, theta: f64, r: &Reference) -> TrackingError {
    let dx = r.x_r - x;
    let dy = r.y_r - y;
    let (s, c) = theta.sin_cos();
    TrackingError {
        x_e: c * dx + s * dy,
        y_e: -s * dx + c * dy,
        theta_e: wrap_angle(r.theta_r - theta),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap() {
        use std::f64::consts::PI;
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!(wrap_angle(0.1) == 0.1);
    }

    #[test]
    fn error_in_robot_frame() {
        // Robot at the origin facing +y; reference 1 m ahead of it (at y = 1) and 0.5 m to
        // its left (x = −0.5).
        let r = Reference {
            x_r: -0.5,
            y_r: 1.0,
            theta_r: std::f64::consts::FRAC_PI_2 + 0.1,
            ..Reference::default()
        };
        let e = tracking_error(0.0, 0.0, std::f64::consts::FRAC_PI_2, &r);
        assert!((e.x_e - 1.0).abs() < 1e-12);
        assert!((e.y_e - 0.5).abs() < 1e-12);
        assert!((e.theta_e - 0.1).abs() < 1e-12);
    }
}
