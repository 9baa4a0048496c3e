//! The slip stage of the pipeline: the ground-referred wheel speed η̂ the dynamic loop acts
//! on, from the sliding-mode observer (`smo`, paper eq 15–19, `crate::observer`) or, without
//! one (`none`), the encoder speed itself (η̂ = ω, î = 0).
//!
//! With the observer the stage also guards it (a η̂ further than `guard_rel`·|η| + `guard_abs`
//! from the ground-speed sensors' η is replaced by that η and the observer reseeded there)
//! and keeps the ratio η̂/ω per wheel that the estimator propagates encoder speeds with.

use crate::config::ObserverKind;
use crate::estimator::EstState;
use crate::flags::slip as slip_flags;
use crate::observer::{ObserverConfig, ObserverOutput, SlipObserver};
use nalgebra::Vector2;
use wmr_model::RobotParams;

/// The slip stage's state.
#[derive(Clone, Copy, Debug)]
pub struct SlipStage {
    /// The observer (`None` for observer kind `none`).
    observer: Option<SlipObserver>,
    /// η̂/ω per wheel, the estimator's encoder propagation ratio [1].
    ratio: Vector2<f64>,
}

impl SlipStage {
    /// A stage of the given kind, at no slip.
    pub fn new(kind: ObserverKind) -> Self {
        Self {
            observer: (kind == ObserverKind::Smo).then(SlipObserver::new),
            ratio: Vector2::new(1.0, 1.0),
        }
    }

    /// True with an observer.
    pub fn has_observer(&self) -> bool {
        self.observer.is_some()
    }

    /// Back to no slip (the observer uninitialised).
    pub fn reset(&mut self) {
        if let Some(o) = &mut self.observer {
            o.reset();
        }
        self.ratio = Vector2::new(1.0, 1.0);
    }

    /// The estimator's encoder propagation ratio η̂/ω [1].
    pub fn ratio(&self) -> Vector2<f64> {
        self.ratio
    }

    /// The observer's slip estimate, once it has stepped (None without observer).
    pub fn slip(&self) -> Option<Vector2<f64>> {
        self.observer
            .as_ref()
            .filter(|o| o.is_initialised())
            .map(|o| o.slip())
    }

    /// Start the observer on the surface of slip `prior` [1] (clamped to ±`i_max`).
    pub fn set_prior(&mut self, prior: Vector2<f64>, i_max: f64) {
        if let Some(o) = &mut self.observer {
            o.set_prior(prior);
            self.ratio = prior.map(|v| wmr_model::eta_of_slip(1.0, v.clamp(-i_max, i_max)));
        }
    }

    /// True if the state is finite.
    pub fn is_finite(&self) -> bool {
        self.observer.as_ref().is_none_or(|o| o.is_finite())
    }

    /// One step: `eta_ground` [rad/s] is η from the ground-speed and yaw-rate sensors, `dt`
    /// the step's interval and `period` the base's [s].
    pub fn step(
        &mut self,
        cfg: &ObserverConfig,
        p: &RobotParams,
        st: &EstState,
        eta_ground: Vector2<f64>,
        dt: f64,
        period: f64,
    ) -> ObserverOutput {
        let Some(obs) = &mut self.observer else {
            return ObserverOutput {
                eta_hat: st.omega,
                i_report: Vector2::zeros(),
                i_hat: Vector2::zeros(),
                s: Vector2::zeros(),
                flags: slip_flags::NO_OBSERVER,
            };
        };
        let mut o = obs.update(cfg, p, st.theta, st.v, st.w, st.omega, dt, period);
        for k in 0..2 {
            let off = (o.eta_hat[k] - eta_ground[k]).abs();
            if cfg.guard_rel > 0.0 && off > cfg.guard_rel * eta_ground[k].abs() + cfg.guard_abs {
                o.eta_hat[k] = eta_ground[k];
                obs.reseed(k, eta_ground[k]);
            }
        }
        for k in 0..2 {
            if st.omega[k].abs() > cfg.omega_min {
                self.ratio[k] = (o.eta_hat[k] / st.omega[k]).clamp(0.0, 2.0);
            }
        }
        o
    }
}
