//! The last stages before the torque leaves: the soft start (the torque ramps in over
//! `soft_start_s` after a start or reset) and the per-wheel limit |τ_k| ≤ `torque_limit`, which
//! also reads a base's own clipping from its measured torque.

use crate::flags::saturation;
use nalgebra::Vector2;
use wmr_model::{measured, Measurement};

/// A measured torque this far short of the command [N·m] ...
const BASE_CLIP_ABS: f64 = 0.02;
/// ... plus this fraction of the command [1] means the base clipped it.
const BASE_CLIP_REL: f64 = 0.02;

/// The soft start's state: the sample time it started at.
#[derive(Clone, Copy, Debug, Default)]
pub struct SoftStart {
    /// Sample time of the first step since construction or reset (a warm start sets it one
    /// ramp back) [ns].
    start_t_ns: Option<u64>,
}

impl SoftStart {
    /// Start the ramp at `t_ns` unless it has started.
    pub fn start(&mut self, t_ns: u64) {
        self.start_t_ns.get_or_insert(t_ns);
    }

    /// Start it at `t_ns` (a warm start sets it one ramp back: no ramp).
    pub fn started_at(&mut self, t_ns: u64) {
        self.start_t_ns = Some(t_ns);
    }

    /// Forget the start: the next step ramps in again.
    pub fn reset(&mut self) {
        self.start_t_ns = None;
    }

    /// The torque factor in [0, 1] at `t_ns` for a ramp of `soft_start_s` [s] (0: none).
    pub fn ramp(&self, soft_start_s: f64, t_ns: u64) -> f64 {
        let start = self.start_t_ns.unwrap_or(t_ns);
        if soft_start_s > 0.0 {
            ((t_ns.saturating_sub(start)) as f64 * 1e-9 / soft_start_s).min(1.0)
        } else {
            1.0
        }
    }
}

/// The measured torque of a sample, when it carries a finite one [N·m].
pub fn measured_torque(m: &Measurement) -> Option<Vector2<f64>> {
    (m.valid & measured::MEASURED_TORQUE != 0
        && m.tau_meas_l.is_finite()
        && m.tau_meas_r.is_finite())
    .then(|| Vector2::new(m.tau_meas_l, m.tau_meas_r))
}

/// The limit stage's state: the last command, to compare with the measured torque.
#[derive(Clone, Copy, Debug, Default)]
pub struct TorqueLimit {
    last_cmd: Option<Vector2<f64>>,
}

impl TorqueLimit {
    /// Forget the last command.
    pub fn reset(&mut self) {
        self.last_cmd = None;
    }

    /// `tau_raw` [N·m] clamped to ±`limit`, with the `crate::flags::saturation` bits of the
    /// wheels the limit — or the base, by applying less than the last command in its
    /// direction (`tau_meas`) — saturated. Remembers the result as the last command.
    pub fn apply(
        &mut self,
        limit: f64,
        tau_raw: Vector2<f64>,
        tau_meas: Option<Vector2<f64>>,
    ) -> (Vector2<f64>, u32) {
        let bit = |k: usize| {
            if k == 0 {
                saturation::LEFT
            } else {
                saturation::RIGHT
            }
        };
        let mut tau = tau_raw;
        let mut sat = 0u32;
        for k in 0..2 {
            if tau_raw[k].abs() > limit {
                tau[k] = tau_raw[k].clamp(-limit, limit);
                sat |= bit(k);
            }
        }
        if let (Some(m), Some(c)) = (tau_meas, self.last_cmd) {
            for k in 0..2 {
                let short = c[k].abs() - m[k].abs();
                if c[k] * m[k] >= 0.0 && short > BASE_CLIP_ABS + BASE_CLIP_REL * c[k].abs() {
                    sat |= bit(k);
                }
            }
        }
        self.last_cmd = Some(tau);
        (tau, sat)
    }
}
