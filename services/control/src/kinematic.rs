//! Kinematic auxiliary controller (paper eq 29–33) and the wheel conversion (eq 34).
//!
//! Tracking error in the robot frame (eq 28, defined once in `wmr_model::kinematics`), Δ = reference − actual:
//! x_e = cos θ Δx + sin θ Δy [m], y_e = −sin θ Δx + cos θ Δy [m], θ_e = wrap(θ_r − θ) [rad].
//! Its derivative (eq 29, corrected): ẋ_e = θ̇ y_e − v + v_r cos θ_e, ẏ_e = −θ̇ x_e + v_r sin θ_e,
//! θ̇_e = w_r − θ̇. Auxiliary velocity (eq 30, Kanayama):
//! v_c = v_r cos θ_e + k1 x_e [m/s], w_c = w_r + k2 v_r y_e + k3 v_r sin θ_e [rad/s],
//! with V = ½x_e² + ½y_e² + (1 − cos θ_e)/k2 and V̇ = −k1 x_e² − (k3/k2) v_r sin²θ_e (eq 33 lacks
//! the v_r). Wheel conversion (eq 34 lacks the 1/r): η_d = [(v_c − b w_c)/r, (v_c + b w_c)/r].
//! Not in the paper: the corrections k1 x_e and k2 v_r y_e + k3 v_r sin θ_e are bounded by
//! `max_dv`, `max_dw` (with k = 50 a 4 cm lateral error after a skid would ask 2 rad/s of
//! extra yaw rate at once, more than the floor's traction gives).

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use wmr_model::{Reference, RobotParams, TrackingError};
use wmr_params::Params;

/// The kinematic auxiliary controller (eq 30): the body speeds that steer the tracking error
/// to zero.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Params)]
#[serde(default, deny_unknown_fields)]
pub struct KinematicConfig {
    /// k1 [1/s] on the longitudinal error x_e.
    #[param(default = 50.0, unit = "1/s", range = "[0, inf)")]
    pub k1: f64,
    /// k2 [rad/m²]: w_c gain on v_r y_e.
    #[param(default = 50.0, unit = "rad/m²", range = "[0, inf)")]
    pub k2: f64,
    /// k3 [1/m]: w_c gain on v_r sin θ_e.
    #[param(default = 50.0, unit = "1/m", range = "[0, inf)")]
    pub k3: f64,
    /// Bound of the speed correction |k1 x_e| [m/s] (not in the paper; 0: unbounded).
    #[param(default = 1.0, unit = "m/s", range = "[0, inf)")]
    pub max_dv: f64,
    /// Bound of the yaw-rate correction |k2 v_r y_e + k3 v_r sin θ_e| [rad/s] (not in the
    /// paper; 0: unbounded).
    #[param(default = 3.0, unit = "rad/s", range = "[0, inf)")]
    pub max_dw: f64,
}

/// Output of the kinematic loop: desired wheel speeds and their time derivative.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct KinematicOutput {
    /// Commanded body speed v_c [m/s] (after limits).
    pub v_c: f64,
    /// Commanded yaw rate w_c [rad/s] (after limits).
    pub w_c: f64,
    /// Desired ground-referred wheel speeds η_d [rad/s].
    pub eta_d: Vector2<f64>,
    /// Time derivative η̇_d [rad/s²], analytic from eq 29 (zero while a limit is active).
    pub eta_d_dot: Vector2<f64>,
    /// True if the speed limit clipped the command.
    pub limited: bool,
}

/// Eq 30 + eq 34 with analytic derivative, given errors and the current body speeds v [m/s],
/// w [rad/s]. `speed_limit` [m/s] bounds |v_c| and every wheel's ground speed |r η_d|.
pub fn auxiliary(
    k: &KinematicConfig,
    p: &RobotParams,
    err: TrackingError,
    v: f64,
    w: f64,
    r: &Reference,
    speed_limit: Option<f64>,
) -> KinematicOutput {
    let TrackingError {
        x_e,
        y_e,
        theta_e: th_e,
    } = err;
    let (s, c) = th_e.sin_cos();
    // Corrections, bounded so that a large error (after a skid) does not ask for more
    // acceleration than a floor can give; a bounded correction contributes no derivative.
    let bound = |x: f64, m: f64| if m > 0.0 { x.clamp(-m, m) } else { x };
    let dv = k.k1 * x_e;
    let dw = k.k2 * r.v_r * y_e + k.k3 * r.v_r * s;
    let (dv_b, dw_b) = (bound(dv, k.max_dv), bound(dw, k.max_dw));
    let v_c = r.v_r * c + dv_b;
    let w_c = r.w_r + dw_b;
    // Error dynamics (eq 29, corrected).
    let xe_dot = w * y_e - v + r.v_r * c;
    let ye_dot = -w * x_e + r.v_r * s;
    let the_dot = r.w_r - w;
    let dv_dot = if dv_b == dv { k.k1 * xe_dot } else { 0.0 };
    let dw_dot = if dw_b == dw {
        k.k2 * (r.v_r_dot * y_e + r.v_r * ye_dot) + k.k3 * (r.v_r_dot * s + r.v_r * c * the_dot)
    } else {
        0.0
    };
    let vc_dot = r.v_r_dot * c - r.v_r * s * the_dot + dv_dot;
    let wc_dot = r.w_r_dot + dw_dot;
    let mut eta_d = p.wheel_speeds(v_c, w_c);
    let mut eta_d_dot = p.wheel_speeds(vc_dot, wc_dot);
    let mut out_v = v_c;
    let mut out_w = w_c;
    let mut limited = false;
    if let Some(vmax) = speed_limit {
        // Scale uniformly (keeps the commanded curvature) so that |v_c| ≤ vmax and |r η_d| ≤ vmax.
        let peak = (p.r * eta_d.x.abs())
            .max(p.r * eta_d.y.abs())
            .max(v_c.abs());
        if peak > vmax && vmax > 0.0 {
            let k = vmax / peak;
            eta_d *= k;
            out_v *= k;
            out_w *= k;
            eta_d_dot = Vector2::zeros();
            limited = true;
        }
    }
    KinematicOutput {
        v_c: out_v,
        w_c: out_w,
        eta_d,
        eta_d_dot,
        limited,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wmr_model::tracking_error;
    #[test]
    fn derivative_matches_finite_difference() {
        // Integrate the true pose for a small step and compare η_d change with η̇_d.
        let k = KinematicConfig::default();
        let p = RobotParams::default();
        let (v, w) = (0.9, 1.2);
        let mk = |t: f64| Reference {
            x_r: t.cos(),
            y_r: t.sin(),
            theta_r: t + std::f64::consts::FRAC_PI_2,
            v_r: 1.0,
            w_r: 1.0,
            ..Default::default()
        };
        let pose = |t: f64| {
            let th = 1.5 + w * t;
            (
                0.95 + (v / w) * (th.sin() - 1.5f64.sin()),
                0.02 - (v / w) * (th.cos() - 1.5f64.cos()),
                th,
            )
        };
        let h = 1e-6;
        let at = |t: f64| {
            let (x, y, th) = pose(t);
            let r = mk(t);
            auxiliary(&k, &p, tracking_error(x, y, th, &r), v, w, &r, None)
        };
        let a = at(0.3);
        let d = (at(0.3 + h).eta_d - at(0.3 - h).eta_d) / (2.0 * h);
        assert!(
            (d - a.eta_d_dot).norm() < 1e-4 * (1.0 + d.norm()),
            "{d} vs {}",
            a.eta_d_dot
        );
    }
}

/// The kinematic stage's result: the errors reported and the loop's command.
#[derive(Clone, Copy, Debug)]
pub struct Tracking {
    /// The tracking error of the estimated heading (reported).
    pub err: TrackingError,
    /// The error the loop acts on, of the velocity direction θ + β.
    pub err_ctl: TrackingError,
    /// The loop's command.
    pub kin: KinematicOutput,
}

/// The kinematic stage: the loop on the velocity direction θ + β, with β the side-slip angle
/// from v̂_lat (bounded by `max_side_slip` [rad]), so that a robot creeping sideways in a turn
/// steers its path, not its heading, onto the reference `r`. The error derivatives in η̇_d
/// take the smoothed yaw rate (gyro noise there is multiplied by M̄ in the feedforward, see
/// `EstimatorConfig::rate_tau_s`); the speed stays raw (its lag, not its noise, mattered: a
/// smoothed v̂ in a braking skid biased ẋ_e and tripled the slip-estimate error on the wet
/// line).
pub fn track(
    k: &KinematicConfig,
    p: &RobotParams,
    st: &crate::estimator::EstState,
    r: &Reference,
    max_side_slip: f64,
    speed_limit: Option<f64>,
) -> Tracking {
    let v_min = 0.05;
    let beta = (st.v_lat * st.v / (st.v * st.v + v_min * v_min))
        .atan()
        .clamp(-max_side_slip, max_side_slip);
    let err = wmr_model::tracking_error(st.x, st.y, st.theta, r);
    let err_ctl = wmr_model::tracking_error(st.x, st.y, st.theta + beta, r);
    let kin = auxiliary(k, p, err_ctl, st.v, st.w_smooth, r, speed_limit);
    Tracking { err, err_ctl, kin }
}
