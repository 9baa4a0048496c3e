//! State estimation for noisy, possibly missing sensor signals (not in the paper, which assumes
//! perfect measurements).
//!
//! Complementary filters whose prediction uses the fast, slip-free rate sensors and whose
//! correction uses the slow absolute ones, so they are exact (to O(dt³)) on noise-free data and
//! strongly attenuate pose noise:
//! - heading θ̂: predict with the IMU yaw rate (trapezoid), correct with k_θ (θ_m − θ̂) [1/s];
//! - position p̂: predict with v̂ [cos θ̂, sin θ̂] + v̂_lat [−sin θ̂, cos θ̂] (trapezoid), correct
//!   with k_p (p_m − p̂) [1/s];
//! - lateral (side-slip) velocity v̂_lat [m/s] (not in the paper: the paper's robot has no
//!   lateral slip, real floors creep sideways in turns): integral of the lateral component of
//!   the position innovation, v̂_lat += k_lat dt n̂ᵀ(p_m − p̂) with n̂ = [−sin θ̂, cos θ̂], bounded
//!   by `v_lat_max`. With k_p = 5 s⁻¹ and k_lat = 6 s⁻² the pair has poles at −2 and −3 s⁻¹;
//!   for white pose noise σ at dt the estimate's σ is ≈ σ k_lat √(dt / (2 k_p)) (4e-5 m/s for
//!   the `lab` profile at k_lat = 4; 6e-5 m/s at 6);
//! - ground speed v̂: optional first-order low-pass of the measured v with bandwidth k_v [1/s];
//!   off by default (k_v = 0): v feeds the slip observer, whose η̂ closes the fast (~500 rad/s)
//!   translational velocity loop, and a 200 rad/s low-pass there made that loop oscillate as
//!   soon as the observer's estimate was active (measured: paper-circle-slip went unstable);
//! - encoders ω: passed through (held when missing); between ground-speed samples they
//!   propagate v̂ (with the latest slip estimate), so a slow v sensor is not a staircase;
//!
//! A signal whose validity bit is clear (or that is not finite) is ignored: the filter predicts
//! from the last values. With `enabled = false` the raw measurements are used (held when
//! missing). The noise-equivalent bandwidths were chosen for the `lab` profile
//! (σ_pose 1 mm, σ_θ 1 mrad, σ_v 5 mm/s at 1 kHz): white noise of variance σ² through a
//! first-order filter of gain k·dt keeps a variance ≈ σ² k dt/2. Every correction gain is the
//! exact discretisation 1 − e^{−k dt} over the measured interval (`crate::discrete`).

use crate::discrete::step_gain;
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use wmr_model::wrap_angle;
use wmr_model::{measured as sensor_valid, Measurement};
use wmr_params::Params;

/// State estimation: heading, position and ground speed filtered from the sensors, and the
/// lateral (side-slip) velocity estimate.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Params)]
#[serde(default, deny_unknown_fields)]
pub struct EstimatorConfig {
    /// Use the filters (false: raw measurements).
    #[param(default = true)]
    pub enabled: bool,
    /// Heading correction gain k_θ [1/s].
    #[param(default = 5.0, unit = "1/s", range = "[0, inf)")]
    pub k_theta: f64,
    /// Position correction gain k_p [1/s].
    #[param(default = 5.0, unit = "1/s", range = "[0, inf)")]
    pub k_pos: f64,
    /// Ground-speed low-pass bandwidth k_v [1/s] (0 or k_v·dt ≥ 1: no filtering).
    #[param(default = 0.0, unit = "1/s", range = "[0, inf)")]
    pub k_v: f64,
    /// Lateral-velocity integral gain k_lat [1/s²] (0: no lateral estimate).
    #[param(default = 6.0, unit = "1/s²", range = "[0, inf)")]
    pub k_lat: f64,
    /// Bound of |v̂_lat| [m/s].
    #[param(default = 0.3, unit = "m/s", range = "[0, inf)")]
    pub v_lat_max: f64,
    /// Time constant of the smoothed yaw rate w̄ [s] (0: none). It feeds only the kinematic
    /// loop's error derivatives in η̇_d, whose M̄ η̇_d feedforward otherwise multiplies the
    /// yaw-rate sensor's white noise by k3 v_r M̄/r per step (measured: 0.01 rad/s of gyro noise
    /// was 0.55 of the 0.68 N·m torque chatter on the lab circle).
    #[param(default = 0.02, unit = "s", range = "[0, inf)")]
    pub rate_tau_s: f64,
    /// Bias of the ground-speed sensor, subtracted from every sample [m/s] (`wmr-calibrate`
    /// measures it).
    #[param(default = 0.0, unit = "m/s", range = "[-1, 1]")]
    pub ground_speed_bias: f64,
}

/// Estimated state used by the control law.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EstState {
    /// Position x [m].
    pub x: f64,
    /// Position y [m].
    pub y: f64,
    /// Heading θ [rad] (continuous winding).
    pub theta: f64,
    /// Ground speed v [m/s].
    pub v: f64,
    /// Yaw rate θ̇ [rad/s].
    pub w: f64,
    /// Encoder speeds ω [rad/s].
    pub omega: Vector2<f64>,
    /// Lateral (side-slip) velocity v̂_lat [m/s], robot frame, + left.
    pub v_lat: f64,
    /// θ̇ low-passed with `rate_tau_s` [rad/s] (for derivative feedforwards only).
    pub w_smooth: f64,
}

/// Estimator state.
#[derive(Clone, Copy, Debug, Default)]
pub struct Estimator {
    init_pose: bool,
    enc_seen: bool,
    w_seen: bool,
    st: EstState,
}

fn ok(valid: u32, bit: u32, vals: &[f64]) -> bool {
    valid & bit != 0 && vals.iter().all(|v| v.is_finite())
}

impl Estimator {
    /// Fresh estimator.
    pub fn new() -> Self {
        Self::default()
    }
    /// Forget all state.
    pub fn reset(&mut self) {
        *self = Self::default();
    }
    /// Current estimate.
    pub fn state(&self) -> &EstState {
        &self.st
    }
    /// All state finite.
    pub fn is_finite(&self) -> bool {
        let s = &self.st;
        [
            s.x, s.y, s.theta, s.v, s.w, s.omega.x, s.omega.y, s.v_lat, s.w_smooth,
        ]
        .iter()
        .all(|v| v.is_finite())
    }

    /// Fold in one sample taken `dt` [s] after the previous one. `r` is the wheel radius [m]
    /// and `ratio` the latest estimate of η_k/ω_k [1] (1 without observer): between
    /// ground-speed samples v̂ is propagated with the encoders, v̂ += (r/2) Σ_k ratio_k Δω_k.
    pub fn update(
        &mut self,
        cfg: &EstimatorConfig,
        m: &Measurement,
        dt: f64,
        r: f64,
        ratio: Vector2<f64>,
    ) -> EstState {
        let v = m.valid;
        let prev = self.st;
        let enc_ok = ok(v, sensor_valid::ENCODERS, &[m.omega_l, m.omega_r]);
        if enc_ok {
            self.st.omega = Vector2::new(m.omega_l, m.omega_r);
        }
        let enc_fresh = enc_ok && self.enc_seen;
        self.enc_seen |= enc_ok;
        if ok(v, sensor_valid::YAW_RATE, &[m.yaw_rate]) {
            self.st.w = m.yaw_rate;
        }
        if ok(v, sensor_valid::GROUND_SPEED, &[m.v]) {
            let a = if cfg.enabled && self.init_pose && cfg.k_v > 0.0 {
                step_gain(cfg.k_v, dt)
            } else {
                1.0
            };
            self.st.v += a * (m.v - cfg.ground_speed_bias - self.st.v);
        } else if enc_fresh {
            let d = self.st.omega - prev.omega;
            self.st.v += 0.5 * r * (ratio.x * d.x + ratio.y * d.y);
        }
        if self.w_seen {
            let a = crate::discrete::lowpass_gain(cfg.rate_tau_s, dt);
            self.st.w_smooth += a * (self.st.w - self.st.w_smooth);
        } else {
            self.st.w_smooth = self.st.w;
            self.w_seen = true;
        }
        let pos_ok = ok(v, sensor_valid::POSITION, &[m.x, m.y]);
        let head_ok = ok(v, sensor_valid::HEADING, &[m.theta]);
        if !self.init_pose {
            if pos_ok {
                self.st.x = m.x;
                self.st.y = m.y;
            }
            if head_ok {
                self.st.theta = m.theta;
            }
            self.init_pose = pos_ok && head_ok;
            return self.st;
        }
        // Predict (trapezoid on the rates).
        let theta_pred = prev.theta + 0.5 * dt * (prev.w + self.st.w);
        let (s0, c0) = prev.theta.sin_cos();
        let (s1, c1) = theta_pred.sin_cos();
        let vl = prev.v_lat;
        let x_pred = prev.x + 0.5 * dt * (prev.v * c0 + self.st.v * c1 - vl * (s0 + s1));
        let y_pred = prev.y + 0.5 * dt * (prev.v * s0 + self.st.v * s1 + vl * (c0 + c1));
        let (kt, kp) = if cfg.enabled {
            (step_gain(cfg.k_theta, dt), step_gain(cfg.k_pos, dt))
        } else {
            (1.0, 1.0)
        };
        self.st.theta = if head_ok {
            theta_pred + kt * wrap_angle(m.theta - theta_pred)
        } else {
            theta_pred
        };
        if pos_ok {
            if cfg.enabled && cfg.k_lat > 0.0 {
                let (sn, cs) = self.st.theta.sin_cos();
                let e_n = -sn * (m.x - x_pred) + cs * (m.y - y_pred);
                self.st.v_lat = (vl + cfg.k_lat * dt * e_n).clamp(-cfg.v_lat_max, cfg.v_lat_max);
            }
            self.st.x = x_pred + kp * (m.x - x_pred);
            self.st.y = y_pred + kp * (m.y - y_pred);
        } else {
            self.st.x = x_pred;
            self.st.y = y_pred;
        }
        self.st
    }
}
