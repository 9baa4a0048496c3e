//! Fuzzy wavelet neural network (TSK fuzzy + Mexican-hat wavelet, paper eq 38–43) with its
//! adaptation laws (eq 52), using the block structure of the Jacobians.
//!
//! Input x ∈ ℝ^m, m = 8: x = [e_I, e, η_d, η̇_d] (two wheels each), each group divided by its
//! `input_scale` so every channel is of order one. For rule j (n rules, n ≤ [`MAX_RULES`]):
//! z_ji = a_ji (x_i − b_ji), μ_j = exp(−Σ_i z_ji²) (eq 38–39; the paper's "ē" is e),
//! P_j = Π_i (1 − z_ji²) (eq 39 wavelet), φ_j = μ_j P_j, û = Ŵᵀ φ ∈ ℝ² [N·m] (eq 43),
//! Ŵ ∈ ℝ^{n×2}, â, b̂ ∈ ℝ^{n×m} (the paper writes ℝ^{Nm}). Without the defuzzification denominator
//! of eq 40, φ_j depends only on row j of â, b̂, so A = ∂φ/∂â and B = ∂φ/∂b̂ are block diagonal:
//! A_ji = −2 z_ji μ_j (P_j + P_j^(−i)) (x_i − b_ji), B_ji = +2 z_ji μ_j (P_j + P_j^(−i)) a_ji,
//! P_j^(−i) = Π_{k≠i}(1 − z_jk²) (prefix/suffix products, no division). A step is O(n·m).
//! Adaptation (eq 52): Ŵ' = Γ_w (φ − A·â − B·b̂) sᵀ − σ Ŵ, â_ji' = γ_a A_ji (Ŵ s)_j,
//! b̂_ji' = γ_b B_ji (Ŵ s)_j, with (A·â)_j = Σ_i A_ji â_ji; parameters are clipped to boxes
//! (projection) and the caller freezes adaptation while the torque saturates.

use nalgebra::{SMatrix, SVector, Vector2};
use serde::{Deserialize, Serialize};
use wmr_params::Params;

/// Largest supported rule count (storage is fixed-size, no heap).
pub const MAX_RULES: usize = 15;
/// Number of inputs m.
pub const N_IN: usize = 8;

/// The fuzzy wavelet neural network (eq 38–43, 52): structure, initialisation and online
/// adaptation gains of the feedforward that learns the model's error.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Params)]
#[serde(default, deny_unknown_fields)]
pub struct FwnnConfig {
    /// Use the FWNN at all (false: û ≡ 0, for the ablation).
    #[param(default = true)]
    pub enabled: bool,
    /// Rule count n, 1..=15.
    #[param(default = 5, unit = "1", range = "[1, 15]")]
    pub rules: usize,
    /// Γ_w [N·m/(rad/s)/s]: learning rate of Ŵ.
    #[param(default = 20.0, unit = "N·m/(rad/s)/s", range = "[0, inf)")]
    pub gamma_w: f64,
    /// γ_a: learning rate of the dilations â.
    #[param(default = 0.5, unit = "1", range = "[0, inf)")]
    pub gamma_a: f64,
    /// γ_b: learning rate of the centres b̂.
    #[param(default = 0.5, unit = "1", range = "[0, inf)")]
    pub gamma_b: f64,
    /// Box bound |Ŵ_jk| ≤ w_max [N·m].
    #[param(default = 5.0, unit = "N·m", range = "(0, inf)")]
    pub w_max: f64,
    /// Box bound a_min ≤ â_ji ≤ a_max [1].
    #[param(default = 0.1, unit = "1", range = "[0, inf)")]
    pub a_min: f64,
    /// Box bound a_min ≤ â_ji ≤ a_max [1].
    #[param(default = 3.0, unit = "1", range = "(0, inf)")]
    pub a_max: f64,
    /// Box bound |b̂_ji| ≤ b_max [1] (scaled input units).
    #[param(default = 3.0, unit = "1", range = "(0, inf)")]
    pub b_max: f64,
    /// σ-modification leakage on Ŵ [1/s] (0 = the paper's law).
    #[param(default = 0.0, unit = "1/s", range = "[0, inf)")]
    pub leakage: f64,
    /// Scales of the input groups [e_I [rad], e [rad/s], η_d [rad/s], η̇_d [rad/s²]].
    #[param(default = [0.01, 0.1, 20.0, 10.0], unit = "rad, rad/s, rad/s, rad/s²", range = "(0, inf)")]
    pub input_scale: [f64; 4],
    /// Initial dilation â [1].
    #[param(default = 0.7, unit = "1", range = "(0, inf)")]
    pub a0: f64,
    /// Initial centres: rules spread evenly over ±spread on the η_d channels [1].
    #[param(default = 1.5, unit = "1", range = "[0, inf)")]
    pub spread: f64,
}

impl FwnnConfig {
    /// What the declared ranges cannot say: the dilation box is not empty (a_min ≤ a_max).
    pub fn check_relations(&self) -> Result<(), String> {
        if self.a_min > self.a_max {
            return Err(format!(
                "fwnn.a_min = {} must be at most fwnn.a_max = {}",
                self.a_min, self.a_max
            ));
        }
        Ok(())
    }
}

/// Fixed-size per-step evaluation: φ and the non-zero blocks of A, B.
#[derive(Clone, Copy, Debug)]
pub struct FwnnEval {
    /// Rule activations φ_j (rows ≥ n are zero).
    pub phi: SVector<f64, MAX_RULES>,
    /// A_ji = ∂φ_j/∂a_ji.
    pub jac_a: SMatrix<f64, MAX_RULES, N_IN>,
    /// B_ji = ∂φ_j/∂b_ji.
    pub jac_b: SMatrix<f64, MAX_RULES, N_IN>,
}

/// The network: Ŵ, â, b̂ and the input scaling.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fwnn {
    /// Active rule count n.
    pub n: usize,
    /// Ŵ (rows ≥ n unused) [N·m].
    pub w: SMatrix<f64, MAX_RULES, 2>,
    /// â (rows ≥ n unused).
    pub a: SMatrix<f64, MAX_RULES, N_IN>,
    /// b̂ (rows ≥ n unused), scaled input units.
    pub b: SMatrix<f64, MAX_RULES, N_IN>,
    /// Per-channel input scale (divide by it).
    pub scale: SVector<f64, N_IN>,
}

impl Fwnn {
    /// Initial network of a config (Ŵ = 0).
    pub fn new(cfg: &FwnnConfig) -> Self {
        let n = cfg.rules.clamp(1, MAX_RULES);
        let mut a = SMatrix::<f64, MAX_RULES, N_IN>::zeros();
        let mut b = SMatrix::<f64, MAX_RULES, N_IN>::zeros();
        for j in 0..n {
            let c = if n == 1 {
                0.0
            } else {
                cfg.spread * (2.0 * j as f64 / (n - 1) as f64 - 1.0)
            };
            for i in 0..N_IN {
                a[(j, i)] = cfg.a0;
            }
            b[(j, 4)] = c;
            b[(j, 5)] = c;
        }
        let s = cfg.input_scale;
        let scale = SVector::<f64, N_IN>::from_column_slice(&[
            s[0], s[0], s[1], s[1], s[2], s[2], s[3], s[3],
        ]);
        Self {
            n,
            w: SMatrix::zeros(),
            a,
            b,
            scale,
        }
    }

    /// Scaled input vector x from e_I [rad], e [rad/s], η_d [rad/s], η̇_d [rad/s²].
    pub fn input(
        &self,
        e_i: Vector2<f64>,
        e: Vector2<f64>,
        eta_d: Vector2<f64>,
        eta_d_dot: Vector2<f64>,
    ) -> SVector<f64, N_IN> {
        let raw = [
            e_i.x,
            e_i.y,
            e.x,
            e.y,
            eta_d.x,
            eta_d.y,
            eta_d_dot.x,
            eta_d_dot.y,
        ];
        let mut x = SVector::<f64, N_IN>::zeros();
        for i in 0..N_IN {
            x[i] = raw[i] / self.scale[i];
        }
        x
    }

    /// φ(x) and its Jacobians (block structure, prefix/suffix products).
    pub fn eval(&self, x: &SVector<f64, N_IN>) -> FwnnEval {
        let mut out = FwnnEval {
            phi: SVector::zeros(),
            jac_a: SMatrix::zeros(),
            jac_b: SMatrix::zeros(),
        };
        for j in 0..self.n {
            let mut z = [0.0; N_IN];
            let mut q = [0.0; N_IN]; // 1 − z²
            let mut sum_z2 = 0.0;
            for i in 0..N_IN {
                z[i] = self.a[(j, i)] * (x[i] - self.b[(j, i)]);
                q[i] = 1.0 - z[i] * z[i];
                sum_z2 += z[i] * z[i];
            }
            let mu = (-sum_z2).exp();
            // prefix[i] = Π_{k<i} q_k, suffix[i] = Π_{k>i} q_k.
            let mut prefix = [1.0; N_IN];
            for i in 1..N_IN {
                prefix[i] = prefix[i - 1] * q[i - 1];
            }
            let p_all = prefix[N_IN - 1] * q[N_IN - 1];
            let mut suffix = 1.0;
            out.phi[j] = mu * p_all;
            for i in (0..N_IN).rev() {
                let p_minus = prefix[i] * suffix;
                let d_dz = -2.0 * z[i] * mu * (p_all + p_minus);
                out.jac_a[(j, i)] = d_dz * (x[i] - self.b[(j, i)]);
                out.jac_b[(j, i)] = -d_dz * self.a[(j, i)];
                suffix *= q[i];
            }
        }
        out
    }

    /// û = Ŵᵀ φ [N·m].
    pub fn output(&self, ev: &FwnnEval) -> Vector2<f64> {
        let mut u = Vector2::zeros();
        for j in 0..self.n {
            u.x += self.w[(j, 0)] * ev.phi[j];
            u.y += self.w[(j, 1)] * ev.phi[j];
        }
        u
    }

    /// One Euler step of the adaptation laws (eq 52) with sliding variable s [rad/s], then
    /// projection onto the parameter boxes.
    pub fn adapt(&mut self, cfg: &FwnnConfig, ev: &FwnnEval, s: Vector2<f64>, dt: f64) {
        for j in 0..self.n {
            let ws = self.w[(j, 0)] * s.x + self.w[(j, 1)] * s.y;
            let mut aa = 0.0;
            let mut bb = 0.0;
            for i in 0..N_IN {
                aa += ev.jac_a[(j, i)] * self.a[(j, i)];
                bb += ev.jac_b[(j, i)] * self.b[(j, i)];
            }
            let reg = ev.phi[j] - aa - bb;
            for k in 0..2 {
                let dw = cfg.gamma_w * reg * s[k] - cfg.leakage * self.w[(j, k)];
                self.w[(j, k)] = (self.w[(j, k)] + dt * dw).clamp(-cfg.w_max, cfg.w_max);
            }
            for i in 0..N_IN {
                let da = cfg.gamma_a * ev.jac_a[(j, i)] * ws;
                let db = cfg.gamma_b * ev.jac_b[(j, i)] * ws;
                self.a[(j, i)] = (self.a[(j, i)] + dt * da).clamp(cfg.a_min, cfg.a_max);
                self.b[(j, i)] = (self.b[(j, i)] + dt * db).clamp(-cfg.b_max, cfg.b_max);
            }
        }
    }

    /// All parameters finite.
    pub fn is_finite(&self) -> bool {
        self.w
            .iter()
            .chain(self.a.iter())
            .chain(self.b.iter())
            .all(|v| v.is_finite())
    }
}
