//! The dynamic loop's law stage: FWNN + H∞ (`crate::fwnn`, `crate::robust`) or ASMC
//! (`crate::asmc`), one of a controller's two independent choices. Static dispatch: the
//! FWNN variant is large (fixed-size storage for 15 rules) on purpose, since boxing it would
//! put the network behind a heap pointer for no gain.

use crate::asmc::Asmc;
use crate::config::{ControllerConfig, LawKind};
use crate::dynamic_loop::{NominalModel, SurfaceState};
use crate::fwnn::{Fwnn, FwnnEval};
use crate::kinematic::KinematicOutput;
use crate::robust::hinf_torque;
use nalgebra::Vector2;

/// What the law asks for at one step.
#[derive(Clone, Copy, Debug)]
pub struct LawOutput {
    /// The law's torque, before traction control and the limit [N·m].
    pub tau: Vector2<f64>,
    /// The learned (FWNN û) or model (ASMC) feedforward [N·m].
    pub u_hat: Vector2<f64>,
    /// The FWNN's evaluation at this step, for its adaptation (None for ASMC).
    pub eval: Option<FwnnEval>,
}

/// The law and its learned state.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug)]
pub enum Law {
    /// FWNN feedforward + H∞ robust law.
    Hinf(Fwnn),
    /// Adaptive sliding-mode control.
    Asmc(Asmc),
}

impl Law {
    /// A fresh law of `cfg`'s kind.
    pub fn new(cfg: &ControllerConfig) -> Self {
        match cfg.kind.law() {
            LawKind::FwnnHinf => Law::Hinf(Fwnn::new(&cfg.fwnn)),
            LawKind::Asmc => Law::Asmc(Asmc::new(&cfg.asmc)),
        }
    }

    /// After a controller reset: ASMC's gains start again; the network keeps what it learned
    /// unless that went non-finite.
    pub fn reset(&mut self, cfg: &ControllerConfig) {
        match self {
            Law::Hinf(f) => {
                if !f.is_finite() {
                    *f = Fwnn::new(&cfg.fwnn);
                }
            }
            Law::Asmc(a) => *a = Asmc::new(&cfg.asmc),
        }
    }

    /// True if the learned state is finite.
    pub fn is_finite(&self) -> bool {
        match self {
            Law::Hinf(f) => f.is_finite(),
            Law::Asmc(a) => a.is_finite(),
        }
    }

    /// The law's torque on surface `x`, with the model terms and the slope bound `g_max`
    /// [N·m/(rad/s)] (`crate::dynamic_loop::slope_bound`).
    pub fn command(
        &self,
        cfg: &ControllerConfig,
        kin: &KinematicOutput,
        x: &SurfaceState,
        model: &NominalModel,
        g_max: f64,
    ) -> LawOutput {
        match self {
            Law::Hinf(f) => {
                let ev = f.eval(&f.input(x.e_i, x.e, kin.eta_d, kin.eta_d_dot));
                let u_hat = if cfg.fwnn.enabled {
                    f.output(&ev)
                } else {
                    Vector2::zeros()
                };
                LawOutput {
                    tau: hinf_torque(&cfg.robust, u_hat, x, model, g_max),
                    u_hat,
                    eval: Some(ev),
                }
            }
            Law::Asmc(a) => {
                let k_hat = a.k_hat.x.max(a.k_hat.y);
                let slope =
                    cfg.asmc.k_d + k_hat * std::f64::consts::FRAC_PI_2 / cfg.asmc.phi + model.slope;
                let kappa = (g_max / slope.max(1e-12)).min(1.0);
                let u_model = model.ff + model.on_e * kappa;
                LawOutput {
                    tau: u_model + a.feedback(&cfg.asmc, x.s, kappa),
                    u_hat: u_model,
                    eval: None,
                }
            }
        }
    }

    /// One adaptation step on surface value `s` [rad/s] over `dt` [s] (the FWNN only when
    /// enabled).
    pub fn adapt(&mut self, cfg: &ControllerConfig, out: &LawOutput, s: Vector2<f64>, dt: f64) {
        match self {
            Law::Hinf(f) => {
                if let (true, Some(ev)) = (cfg.fwnn.enabled, &out.eval) {
                    f.adapt(&cfg.fwnn, ev, s, dt);
                }
            }
            Law::Asmc(a) => a.adapt(&cfg.asmc, s, dt),
        }
    }
}
