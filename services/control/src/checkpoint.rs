//! Checkpoints of a controller: what a restart warm-starts from ([`Learned`]), how it is taken
//! from a running controller's stages and restored into a new one's (`Controller::learned`,
//! `Controller::load_learned` call these), and the priors applied at the first step after a
//! restore.

use crate::actuator::SoftStart;
use crate::config::{ConfigError, ControllerConfig};
use crate::dynamic_loop::Surface;
use crate::fwnn::{Fwnn, MAX_RULES, N_IN};
use crate::law::Law;
use crate::slip_stage::SlipStage;
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// Learned FWNN parameters, enough to restore a network.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct FwnnWeights {
    /// Rule count n.
    pub rules: usize,
    /// Input count m (8).
    pub inputs: usize,
    /// Ŵ, one [left, right] row per rule [N·m].
    pub w: Vec<[f64; 2]>,
    /// â, n rows of m.
    pub a: Vec<Vec<f64>>,
    /// b̂, n rows of m.
    pub b: Vec<Vec<f64>>,
    /// Per-input scale (m values).
    pub input_scale: Vec<f64>,
}

/// What a restarted controller warm-starts from (the service checkpoints it).
///
/// Slow, learned state is restored unconditionally: the FWNN parameters and the ASMC adaptive
/// gains. Two slowly varying *states* are restored as priors for the first step, only when the
/// checkpoint is at most `warm_start_max_age_s` of sample time older than that step (and not
/// from the future, e.g. a restarted robot clock): the slip estimate (the observer starts on
/// the sliding surface it implies instead of the no-slip one) and, from a checkpoint younger
/// than 1/Λ, the integral e_I (the torque offset it carries: C̄η_d, τ_d, and the point the
/// FWNN learned its weights at, since e_I is an FWNN input). Fast states (observer headings θ̂, estimator pose, last sample time) are never
/// restored. The JSON of the FWNN part is flattened, so a checkpoint holding only FWNN weights
/// (the earlier format) still loads.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct Learned {
    /// FWNN parameters (None for ASMC).
    #[serde(flatten, default)]
    pub fwnn: Option<FwnnWeights>,
    /// ASMC adaptive gains K̂ [N·m] (None for the FWNN controllers).
    #[serde(default)]
    pub asmc_k_hat: Option<[f64; 2]>,
    /// Observer slip estimate î [1] at the checkpoint (None without observer or before the
    /// first step).
    #[serde(default)]
    pub slip: Option<[f64; 2]>,
    /// Integral state e_I [rad] at the checkpoint (None before the first step).
    #[serde(default)]
    pub e_i: Option<[f64; 2]>,
    /// `t_ns` of the last sample stepped before the checkpoint (dates `slip` and `e_i`).
    #[serde(default)]
    pub t_ns: Option<u64>,
}

/// Warm-start priors waiting for the first step after `load_learned`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct WarmPrior {
    t_ns: u64,
    slip: Option<Vector2<f64>>,
    e_i: Option<Vector2<f64>>,
}

/// The checkpoint of a controller's `law`, slip estimate `slip` [1], integral state `e_i`
/// [rad] and last sample time `t_ns` (the last three None before its first step).
pub(crate) fn take(
    law: &Law,
    slip: Option<Vector2<f64>>,
    e_i: Option<Vector2<f64>>,
    t_ns: Option<u64>,
) -> Learned {
    let (fwnn, asmc_k_hat) = match law {
        Law::Hinf(f) => (Some(weights(f)), None),
        Law::Asmc(a) => (None, Some(vec2(a.k_hat))),
    };
    Learned {
        fwnn,
        asmc_k_hat,
        slip: slip.map(vec2),
        e_i: e_i.map(vec2),
        t_ns,
    }
}

fn weights(f: &Fwnn) -> FwnnWeights {
    FwnnWeights {
        rules: f.n,
        inputs: N_IN,
        w: (0..f.n).map(|j| [f.w[(j, 0)], f.w[(j, 1)]]).collect(),
        a: (0..f.n)
            .map(|j| (0..N_IN).map(|i| f.a[(j, i)]).collect())
            .collect(),
        b: (0..f.n)
            .map(|j| (0..N_IN).map(|i| f.b[(j, i)]).collect())
            .collect(),
        input_scale: f.scale.iter().copied().collect(),
    }
}

/// Restore the learned parameters of `l` into `law` (already checked by
/// `crate::learned_bounds::check_learned`); an error names what does not fit and changes
/// nothing.
pub(crate) fn restore_law(
    law: &mut Law,
    l: &Learned,
    cfg: &ControllerConfig,
) -> Result<(), ConfigError> {
    let kind = cfg.kind;
    match law {
        Law::Hinf(f) => {
            let Some(wts) = &l.fwnn else {
                return Err(ConfigError::Shape(format!(
                    "checkpoint has no FWNN weights for controller {kind}"
                )));
            };
            *f = checked_fwnn(f, wts)?;
        }
        Law::Asmc(a) => {
            let Some(k) = l.asmc_k_hat else {
                return Err(ConfigError::Shape(format!(
                    "checkpoint has no ASMC gains for controller {kind}"
                )));
            };
            let k_max = cfg.asmc.k_max;
            a.k_hat = Vector2::new(k[0].clamp(0.0, k_max), k[1].clamp(0.0, k_max));
        }
    }
    Ok(())
}

fn checked_fwnn(f: &Fwnn, wts: &FwnnWeights) -> Result<Fwnn, ConfigError> {
    let n = f.n;
    if wts.rules != n || wts.inputs != N_IN || n > MAX_RULES {
        return Err(ConfigError::Shape(format!(
            "expected {n} rules × {N_IN} inputs, got {} × {}",
            wts.rules, wts.inputs
        )));
    }
    let rows_ok = |m: &Vec<Vec<f64>>| {
        m.len() == n
            && m.iter()
                .all(|r| r.len() == N_IN && r.iter().all(|v| v.is_finite()))
    };
    if wts.w.len() != n
        || !wts.w.iter().flatten().all(|v| v.is_finite())
        || !rows_ok(&wts.a)
        || !rows_ok(&wts.b)
        || wts.input_scale.len() != N_IN
        || !wts.input_scale.iter().all(|v| v.is_finite() && *v > 0.0)
    {
        return Err(ConfigError::Shape(
            "row lengths, non-finite or non-positive scale".into(),
        ));
    }
    let mut g = *f;
    for j in 0..n {
        g.w[(j, 0)] = wts.w[j][0];
        g.w[(j, 1)] = wts.w[j][1];
        for i in 0..N_IN {
            g.a[(j, i)] = wts.a[j][i];
            g.b[(j, i)] = wts.b[j][i];
        }
    }
    for i in 0..N_IN {
        g.scale[i] = wts.input_scale[i];
    }
    Ok(g)
}

impl WarmPrior {
    /// The priors of checkpoint `l` for a controller that has not stepped since it was built
    /// or reset (`fresh`); None when there are none or warm starts are off.
    pub(crate) fn of(l: &Learned, cfg: &ControllerConfig, fresh: bool) -> Option<Self> {
        let e_max = cfg.robust.e_i_max;
        match l.t_ns {
            Some(t_ns) if fresh && cfg.warm_start_max_age_s > 0.0 => Some(WarmPrior {
                t_ns,
                slip: l
                    .slip
                    .filter(|_| cfg.kind.has_observer())
                    .map(|p| Vector2::new(p[0], p[1])),
                e_i: l
                    .e_i
                    .map(|p| Vector2::new(p[0], p[1]).map(|v| v.clamp(-e_max, e_max))),
            }),
            _ => None,
        }
    }

    /// Apply the priors at the first step after the restore, at sample time `t_ns`, if the
    /// checkpoint is at most `warm_start_max_age_s` older; drop them otherwise.
    pub(crate) fn apply(
        self,
        cfg: &ControllerConfig,
        t_ns: u64,
        surface: &mut Surface,
        soft_start: &mut SoftStart,
        slip: &mut SlipStage,
    ) {
        if t_ns < self.t_ns {
            return;
        }
        let age_s = (t_ns - self.t_ns) as f64 * 1e-9;
        if age_s > cfg.warm_start_max_age_s {
            return;
        }
        // e_I carries a time-varying offset (disturbance, operating point); once the checkpoint
        // is older than the integrator's own settling time 1/Λ a cold e_I re-converges as fast
        // as a stale one would be corrected, so it is only restored from a fresher checkpoint.
        let lam = cfg.robust.lambda;
        if let Some(e_i) = self.e_i.filter(|_| lam <= 0.0 || age_s * lam <= 1.0) {
            surface.set_e_i(e_i);
        }
        if self.slip.is_some() || self.e_i.is_some() {
            // Restored state: the restart is not a cold start, so no soft start either (it
            // would only delay the torque the priors already make right).
            let ramp_ns = (cfg.soft_start_s * 1e9) as u64;
            soft_start.started_at(t_ns.saturating_sub(ramp_ns));
        }
        if let Some(p) = self.slip {
            slip.set_prior(p, cfg.observer.i_max);
        }
    }
}

fn vec2(a: Vector2<f64>) -> [f64; 2] {
    [a.x, a.y]
}
