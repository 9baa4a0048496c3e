//! The dynamic loop's sliding surface and the terms every law shares (`crate::robust` has the
//! derivation): the velocity error e = η_d − η̂ [rad/s], its integral e_I [rad] with the
//! anti-windup clamp and conditional integration, the surface s = e + Λe_I [rad/s], the
//! nominal model u = M̄(η̇_d + Λe) + C̄(η_d + Λe_I) [N·m] and the bound on the feedback's slope
//! that keeps the sampled loop stable.

use crate::config::ControllerConfig;
use crate::flags::saturation;
use crate::kinematic::KinematicOutput;
use crate::observer::SlipObserver;
use crate::robust::RobustConfig;
use nalgebra::{Matrix2, Vector2};
use wmr_model::RobotParams;

/// The surface at one step, before the anti-windup decides what e_I keeps.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceState {
    /// e = η_d − η̂ [rad/s].
    pub e: Vector2<f64>,
    /// e_I before this step [rad].
    pub e_i_prev: Vector2<f64>,
    /// e_I integrated over this step and clamped to ±`e_i_max` [rad].
    pub e_i: Vector2<f64>,
    /// s = e + Λe_I [rad/s].
    pub s: Vector2<f64>,
}

/// The integral state e_I [rad].
#[derive(Clone, Copy, Debug, Default)]
pub struct Surface {
    e_i: Vector2<f64>,
}

impl Surface {
    /// e_I [rad].
    pub fn e_i(&self) -> Vector2<f64> {
        self.e_i
    }

    /// Set e_I [rad] (a warm start).
    pub fn set_e_i(&mut self, e_i: Vector2<f64>) {
        self.e_i = e_i;
    }

    /// True if finite.
    pub fn is_finite(&self) -> bool {
        self.e_i.iter().all(|v| v.is_finite())
    }

    /// The surface for error `e` [rad/s] over `dt` [s]; e_I is not stored until [`commit`].
    ///
    /// [`commit`]: Surface::commit
    pub fn advance(&self, rb: &RobustConfig, e: Vector2<f64>, dt: f64) -> SurfaceState {
        let e_i = (self.e_i + e * dt).map(|v| v.clamp(-rb.e_i_max, rb.e_i_max));
        SurfaceState {
            e,
            e_i_prev: self.e_i,
            e_i,
            s: e + e_i * rb.lambda,
        }
    }

    /// Store e_I, conditionally integrated: a wheel keeps its previous e_I where its torque
    /// saturated (`sat`, `crate::flags::saturation` bits) in the direction e pushes it
    /// (`tau_raw` [N·m] before the limit), or where traction control held it.
    pub fn commit(&mut self, x: &SurfaceState, sat: u32, tau_raw: Vector2<f64>, held: [bool; 2]) {
        let mut e_i = x.e_i;
        for k in 0..2 {
            let bit = if k == 0 {
                saturation::LEFT
            } else {
                saturation::RIGHT
            };
            if (sat & bit != 0 && tau_raw[k] * x.e[k] > 0.0) || held[k] {
                e_i[k] = x.e_i_prev[k];
            }
        }
        self.e_i = e_i;
    }
}

/// The nominal model's terms at one step.
#[derive(Clone, Copy, Debug)]
pub struct NominalModel {
    /// M̄η̇_d + C̄(η_d + Λe_I) [N·m]: the feedforward.
    pub ff: Vector2<f64>,
    /// M̄Λe [N·m]: a feedback too (slope M̄Λ on e), bounded with the law's.
    pub on_e: Vector2<f64>,
    /// That slope, M̄₁₁Λ [N·m/(rad/s)].
    pub slope: f64,
}

impl NominalModel {
    /// The model terms for the kinematic loop's η_d, η̇_d, the surface and yaw rate `w`
    /// [rad/s].
    pub fn at(
        m_bar: &Matrix2<f64>,
        p: &RobotParams,
        lambda: f64,
        w: f64,
        kin: &KinematicOutput,
        x: &SurfaceState,
    ) -> Self {
        Self {
            ff: m_bar * kin.eta_d_dot + p.c_bar(w) * (kin.eta_d + x.e_i * lambda),
            on_e: m_bar * (x.e * lambda),
            slope: m_bar[(0, 0)] * lambda,
        }
    }
}

/// The largest slope G [N·m/(rad/s)] the feedback on s may have at the base's `period` [s]:
/// G·period/I ≤ `loop_gain_max`, with I the inertia the loop acts on — a wheel that may have
/// lost grip, I_w, for the encoder-fed loop; the chassis, `lambda_min` = λ_min(M̄) [kg·m²], for
/// the observer-fed one, whose crossover G/λ_min also stays `observer_loop_ratio` below the
/// observer's layer (`docs/control.md`).
pub fn slope_bound(cfg: &ControllerConfig, observer: bool, lambda_min: f64, period: f64) -> f64 {
    let inertia = if observer { lambda_min } else { cfg.robot.i_w };
    let mut g_max = cfg.loop_gain_max * inertia / period;
    if observer && cfg.observer_loop_ratio > 0.0 {
        let (k_layer, _) = SlipObserver::scheduled_gains(&cfg.observer, period);
        g_max = g_max.min(inertia * k_layer / cfg.observer_loop_ratio);
    }
    g_max
}
