//! Reference time scaling (not in the paper): when the floor cannot deliver what the
//! reference asks, slow the reference along its path instead of letting it run away, then
//! catch up when grip returns.
//!
//! The controller tracks the reference at path time t − d instead of t; the delay d [s] grows
//! while the progress rate σ [1] is below 1 and shrinks while it is above: ḋ = 1 − σ. σ falls
//! at `slow_rate` [1/s] (down to 0) while traction control limits both wheels pushing the same
//! way and the reference is ahead of the robot (x_e > 0: the floor cannot give the path's
//! acceleration), and otherwise rises at
//! `recover_rate` [1/s] up to 1 + `catch_up`·√min(1, d/`catch_up_span_s`), so that a delay is
//! caught up at up to (1 + catch_up)× the path's speed, and in finite time (ḋ ∝ −√d near the
//! end) with σ back at exactly 1.
//! The scaled reference is the stored one at t − d with its speeds scaled, v = σ v_r,
//! w = σ w_r, and its accelerations σ² v̇_r + σ̇ v_r (chain rule). d ≤ `max_delay_s`, and never
//! beyond the oldest stored reference. [`ReferenceHistory`] stores the references of the last
//! steps (fixed capacity, allocated once).

use serde::{Deserialize, Serialize};
use wmr_model::{wrap_angle, Reference};
use wmr_params::Params;

/// Reference time scaling while traction control limits: the reference's progress rate σ
/// falls at slow_rate, recovers at recover_rate and catches up at up to (1 + catch_up)×, the
/// delay never beyond max_delay_s.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Params)]
#[serde(default, deny_unknown_fields)]
pub struct TimeScaleConfig {
    /// Slow the reference when traction control limits (false: track the reference as given).
    #[param(default = true)]
    pub enabled: bool,
    /// Rate at which σ falls while limited [1/s].
    #[param(default = 4.0, unit = "1/s", range = "(0, inf)")]
    pub slow_rate: f64,
    /// Rate at which σ rises otherwise [1/s].
    #[param(default = 0.5, unit = "1/s", range = "(0, inf)")]
    pub recover_rate: f64,
    /// Largest σ − 1 while catching up [1].
    #[param(default = 0.3, unit = "1", range = "[0, inf)")]
    pub catch_up: f64,
    /// Delay below which the catch-up rate is reduced (∝ √d) [s].
    #[param(default = 0.2, unit = "s", range = "(0, inf)")]
    pub catch_up_span_s: f64,
    /// Largest delay [s].
    #[param(default = 3.0, unit = "s", range = "[0, inf)")]
    pub max_delay_s: f64,
}

/// Capacity of [`ReferenceHistory`] (4.1 s at 1 kHz).
pub const HISTORY_LEN: usize = 4096;

/// The references of the last [`HISTORY_LEN`] steps, oldest first.
#[derive(Clone, Debug)]
pub struct ReferenceHistory {
    buf: Box<[Reference]>,
    head: usize,
    len: usize,
}

impl Default for ReferenceHistory {
    fn default() -> Self {
        Self {
            buf: vec![Reference::default(); HISTORY_LEN].into_boxed_slice(),
            head: 0,
            len: 0,
        }
    }
}

impl ReferenceHistory {
    /// Forget every reference.
    pub fn clear(&mut self) {
        self.head = 0;
        self.len = 0;
    }

    fn get(&self, i: usize) -> &Reference {
        &self.buf[(self.head + i) % HISTORY_LEN]
    }

    /// Store the reference of this step. A reference older than the newest stored one (a
    /// restarted reference clock) clears the history first.
    pub fn push(&mut self, r: &Reference) {
        if self.len > 0 && r.t_ns < self.get(self.len - 1).t_ns {
            self.clear();
        }
        if self.len > 0 && r.t_ns == self.get(self.len - 1).t_ns {
            let i = (self.head + self.len - 1) % HISTORY_LEN;
            self.buf[i] = *r;
            return;
        }
        let i = (self.head + self.len) % HISTORY_LEN;
        self.buf[i] = *r;
        if self.len < HISTORY_LEN {
            self.len += 1;
        } else {
            self.head = (self.head + 1) % HISTORY_LEN;
        }
    }

    /// Time span stored [s] (newest − oldest).
    pub fn span_s(&self) -> f64 {
        if self.len < 2 {
            0.0
        } else {
            (self.get(self.len - 1).t_ns - self.get(0).t_ns) as f64 * 1e-9
        }
    }

    /// The stored reference at `t_ns`, linearly interpolated (heading through the shorter
    /// arc), clamped to the stored span. None when empty.
    pub fn at(&self, t_ns: u64) -> Option<Reference> {
        if self.len == 0 {
            return None;
        }
        let first = self.get(0);
        if t_ns <= first.t_ns {
            return Some(*first);
        }
        let last = self.get(self.len - 1);
        if t_ns >= last.t_ns {
            return Some(*last);
        }
        // Binary search for the last entry with t ≤ t_ns.
        let (mut lo, mut hi) = (0usize, self.len - 1);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if self.get(mid).t_ns <= t_ns {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let (a, b) = (self.get(lo), self.get(hi));
        let f = (t_ns - a.t_ns) as f64 / (b.t_ns - a.t_ns) as f64;
        let mix = |p: f64, q: f64| p + f * (q - p);
        Some(Reference {
            t_ns,
            x_r: mix(a.x_r, b.x_r),
            y_r: mix(a.y_r, b.y_r),
            theta_r: a.theta_r + f * wrap_angle(b.theta_r - a.theta_r),
            v_r: mix(a.v_r, b.v_r),
            w_r: mix(a.w_r, b.w_r),
            v_r_dot: mix(a.v_r_dot, b.v_r_dot),
            w_r_dot: mix(a.w_r_dot, b.w_r_dot),
        })
    }
}

/// Time-scaling state.
#[derive(Clone, Debug)]
pub struct TimeScaler {
    sigma: f64,
    delay_s: f64,
    history: ReferenceHistory,
}

impl Default for TimeScaler {
    fn default() -> Self {
        Self {
            sigma: 1.0,
            delay_s: 0.0,
            history: ReferenceHistory::default(),
        }
    }
}

impl TimeScaler {
    /// Forget the delay and the stored references.
    pub fn reset(&mut self) {
        self.sigma = 1.0;
        self.delay_s = 0.0;
        self.history.clear();
    }

    /// Current delay d [s].
    pub fn delay_s(&self) -> f64 {
        self.delay_s
    }

    /// Current progress rate σ [1].
    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    /// All state finite.
    pub fn is_finite(&self) -> bool {
        self.sigma.is_finite() && self.delay_s.is_finite()
    }

    /// Store this step's reference and return the one to track, given whether the previous
    /// step was traction-limited with the reference ahead (`slow`), after `dt` [s].
    pub fn step(&mut self, cfg: &TimeScaleConfig, r: &Reference, slow: bool, dt: f64) -> Reference {
        self.history.push(r);
        if !cfg.enabled {
            self.sigma = 1.0;
            self.delay_s = 0.0;
            return *r;
        }
        let sigma0 = self.sigma;
        let sigma_max = 1.0 + cfg.catch_up * (self.delay_s / cfg.catch_up_span_s).min(1.0).sqrt();
        self.sigma = if slow {
            (self.sigma - cfg.slow_rate * dt).max(0.0)
        } else {
            (self.sigma + cfg.recover_rate * dt).min(sigma_max)
        };
        let max_delay = cfg.max_delay_s.min(self.history.span_s());
        self.delay_s = (self.delay_s + (1.0 - self.sigma) * dt).clamp(0.0, max_delay);
        if self.delay_s <= 0.0 && self.sigma > 1.0 {
            self.sigma = 1.0;
        }
        if self.delay_s <= 0.0 {
            return *r;
        }
        let sigma_dot = (self.sigma - sigma0) / dt;
        let t_path = r.t_ns.saturating_sub((self.delay_s * 1e9) as u64);
        let Some(p) = self.history.at(t_path) else {
            return *r;
        };
        let s = self.sigma;
        Reference {
            t_ns: r.t_ns,
            v_r: s * p.v_r,
            w_r: s * p.w_r,
            v_r_dot: s * s * p.v_r_dot + sigma_dot * p.v_r,
            w_r_dot: s * s * p.w_r_dot + sigma_dot * p.w_r,
            ..p
        }
    }
}

/// The reference `r` moved by δ [s] along itself (first order in the pose, the speeds by their
/// derivatives): the reference looked up at a sample's stamp, moved to the instant the sample
/// clock says the sample was taken (a stamp ±100 µs off at 1 m/s is ±0.1 mm of reference,
/// k1·0.1 mm of speed demand, per step).
pub fn shift_reference(r: &Reference, delta_s: f64) -> Reference {
    if delta_s == 0.0 {
        return *r;
    }
    let (sn, cs) = r.theta_r.sin_cos();
    Reference {
        x_r: r.x_r + r.v_r * cs * delta_s,
        y_r: r.y_r + r.v_r * sn * delta_s,
        theta_r: r.theta_r + r.w_r * delta_s,
        v_r: r.v_r + r.v_r_dot * delta_s,
        w_r: r.w_r + r.w_r_dot * delta_s,
        ..*r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(t_ns: u64) -> Reference {
        let t = t_ns as f64 * 1e-9;
        Reference {
            t_ns,
            x_r: t,
            v_r: 1.0,
            ..Default::default()
        }
    }

    #[test]
    fn history_interpolates_and_clamps() {
        let mut h = ReferenceHistory::default();
        for k in 0..10u64 {
            h.push(&line(k * 1_000_000));
        }
        assert!((h.at(2_500_000).unwrap().x_r - 0.0025).abs() < 1e-12);
        assert_eq!(h.at(0).unwrap().x_r, 0.0);
        assert!((h.at(99_000_000).unwrap().x_r - 0.009).abs() < 1e-12);
        h.push(&line(0));
        assert!(h.span_s() == 0.0);
    }

    /// Slowed for 0.5 s, the reference falls behind; released, it catches up and the delay
    /// returns to zero with σ = 1.
    #[test]
    fn slows_then_catches_up() {
        let cfg = TimeScaleConfig {
            enabled: true,
            ..Default::default()
        };
        let mut ts = TimeScaler::default();
        let dt = 1e-3;
        let mut max_delay: f64 = 0.0;
        for k in 0..12000u64 {
            let t_ns = k * 1_000_000;
            let slow = (1000..1500).contains(&k);
            let r = ts.step(&cfg, &line(t_ns), slow, dt);
            max_delay = max_delay.max(ts.delay_s());
            assert!(r.x_r <= t_ns as f64 * 1e-9 + 1e-12);
        }
        // σ: 1 → 0 in 0.25 s (d += 0.125), 0 for 0.25 s (+0.25), 0 → 1 in 2 s (+1.0).
        assert!((max_delay - 1.375).abs() < 0.01, "{max_delay}");
        assert_eq!(ts.delay_s(), 0.0);
        assert_eq!(ts.sigma(), 1.0);
    }
}
