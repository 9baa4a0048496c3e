//! The plant's actuators (`[plant.actuator]`): the torque limit the motors clip at, and
//! whether the base tells the controller what it actually applied.
//!
//! - `torque_limit` [N·m]: every commanded torque is clipped to |τ_k| ≤ torque_limit before
//!   it acts (absent: no limit);
//! - `report_torque`: the measurement of period k carries the torque actually applied over
//!   period k − 1 (after the clipping; [0, 0] at k = 0) in `tau_meas_l/r` with the
//!   `MEASURED_TORQUE` valid bit set, as a base that reads its motor currents does;
//!   `torque_sigma` [N·m] adds Gaussian noise to that report. With a `torque_limit` and
//!   `report_torque = false` the controller is not told that its torque was clipped.
//!
//! The report's noise comes from ChaCha8 stream 3 of the scenario `seed`, independent of the
//! sensor noise (stream 0) and of the link (streams 1, 2); it is drawn only when
//! `torque_sigma` > 0.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use wmr_model::{measured, Measurement};

/// ChaCha stream of the torque report's noise.
const TORQUE_STREAM: u64 = 3;

/// Actuator limits of the plant and its torque report.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct Actuator {
    /// Per-wheel torque saturation |τ| ≤ torque_limit [N·m]; none if absent.
    pub torque_limit: Option<f64>,
    /// Report the torque applied over the previous period (after clipping) in the
    /// measurement's `tau_meas_l/r` (default false: not reported).
    pub report_torque: bool,
    /// Gaussian noise σ of the torque report [N·m] (default 0).
    pub torque_sigma: f64,
}

impl Actuator {
    /// Check every value.
    pub fn validate(&self) -> Result<(), String> {
        if let Some(t) = self.torque_limit {
            if !(t.is_finite() && t > 0.0) {
                return Err(format!("actuator.torque_limit must be > 0 N·m, got {t}"));
            }
        }
        if !(self.torque_sigma.is_finite() && self.torque_sigma >= 0.0) {
            return Err(format!(
                "actuator.torque_sigma must be finite and ≥ 0 N·m, got {}",
                self.torque_sigma
            ));
        }
        if self.torque_sigma > 0.0 && !self.report_torque {
            return Err("actuator.torque_sigma needs actuator.report_torque = true".into());
        }
        Ok(())
    }
}

/// The base's reading of the torque it applied.
#[derive(Clone, Debug)]
pub struct TorqueReport {
    spec: Actuator,
    rng: ChaCha8Rng,
}

impl TorqueReport {
    /// The report of a validated actuator spec; its RNG stream derives from `seed`.
    pub fn new(spec: Actuator, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(TORQUE_STREAM);
        Self { spec, rng }
    }

    /// Writes the torque applied over the previous period `applied` [N·m] into `m` (with
    /// its valid bit) when the base reports it; leaves `m` alone otherwise.
    pub fn fill(&mut self, applied: [f64; 2], m: &mut Measurement) {
        if !self.spec.report_torque {
            return;
        }
        let sigma = self.spec.torque_sigma;
        let mut noisy = |x: f64| {
            if sigma > 0.0 {
                let n: f64 = StandardNormal.sample(&mut self.rng);
                x + sigma * n
            } else {
                x
            }
        };
        m.tau_meas_l = noisy(applied[0]);
        m.tau_meas_r = noisy(applied[1]);
        m.valid |= measured::MEASURED_TORQUE;
    }
}
