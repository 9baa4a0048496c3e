//! Offline calibration of the encoder scales s_l, s_r and the ground-speed sensor's bias from a
//! short drive (pure, no I/O; `wmr-calibrate` drives the robot and writes the result;
//! `docs/calibration.md` has the derivation and the measured accuracy).
//!
//! A real base's wheels are rarely the model's: the effective rolling radius of each wheel
//! differs from the nominal r by a few per cent (tyre wear, load), and a ground-speed sensor
//! has a bias. The controller multiplies each encoder speed by s_k (`[controller]
//! encoder_scale`, s_k = effective radius / nominal r) and subtracts the bias from the ground
//! speed (`[controller.estimator] ground_speed_bias` [m/s]). This module estimates both against
//! an independent measure of ground motion, the localisation pose (x, y, θ).
//!
//! **Windows.** The drive is cut into windows of `window_s` (0.2 s). At each window boundary
//! the pose is averaged over a block (`pose_block_s`, 50 ms: 50 samples at 1 kHz, so 1 mm /
//! 1 mrad of noise drops to 0.14 mm / 0.14 mrad); the encoders are integrated between the
//! blocks' mean times (the exact integral of the linearly interpolated ω: encoders are
//! integrated, the pose is never differentiated); a block's mean lies inside a curved path by
//! R w² var(t)/2, which the chord is corrected for. Windows at rest, and windows whose encoder
//! speed or yaw rate changes faster than `max_accel` / `max_yaw_accel` (a tyre slips in
//! proportion to the force it carries: on the traction model, the encoder heading leads the
//! pose by ~75 ms of yaw rate while w ramps) are left out.
//!
//! **Equations.** Per window i, with A_k = r ∫ ω_k dt [m] (nominal r), d_i the pose
//! displacement projected on the window's mean heading and corrected from chord to arc by
//! (Δθ/2)/sin(Δθ/2) [m], and Δθ_i the heading change [rad]:
//!
//! - distance: d_i = (s_l A_l + s_r A_r)/2;
//! - heading: (−s_l A_l + s_r A_r)/2 − β b Δθ_i = 0, β = b_eff/b the effective half track
//!   over the nominal b (with `fit_half_track`; else β = 1 and b Δθ_i is the right side).
//!
//! These are v = r (s_l ω_l + s_r ω_r)/2 and w = r (s_r ω_r − s_l ω_l)/(2 b_eff) integrated
//! over the window. β absorbs what steady turning does to the yaw kinematics (on the traction
//! model's dry floor, steady arcs turn 1 % less than the encoders say); it is reported, not
//! applied (the controller keeps its `robot.b`).
//!
//! **Fit.** Generalised least squares for (s_l, s_r, β) over the 2N equations. Adjacent windows
//! share a boundary block, so each equation type's error is e_i = n_{i+1} − n_i + ε_i
//! (boundary noise n of variance σ_b², shared; own noise ε of variance σ_o²): covariance
//! 2σ_b² + σ_o² on the diagonal, −σ_b² between joined windows. σ_b², σ_o² come from the
//! residuals' lag-0 and lag-1 moments (ordinary least squares first, then twice GLS). The
//! standard errors are the square roots of the diagonal of (Jᵀ Σ⁻¹ J)⁻¹; over 20 noise seeds
//! they were within 1.3× of the actual errors' RMS.
//!
//! **Separation of the wheels.** The straight part separates them through the heading (both
//! must roll alike); the arcs determine β. Without turning β is undetermined and the wheel
//! difference would rest on the nominal b: such a drive is refused
//! ([`CalibrationError::TooLittleTurning`]).
//!
//! **Bias.** Per window, (∫ ground-speed sensor dt)/T_i − d_i/T_i; the bias is their GLS mean
//! under the same noise model, with its standard error.
//!
//! **Assumption: no slip.** The drive must not slip (dry floor, gentle speeds and
//! accelerations): a wheel that slips turns more than it rolls, and that is indistinguishable
//! from a larger radius if the slip is steady. Slip that varies shows as large residuals and
//! is refused ([`CalibrationError::Slipped`]); steady slip is not detectable here.

use nalgebra::{DMatrix, DVector};
use wmr_model::{measured, wrap_angle, Measurement, RobotParams};

/// Settings of a calibration: the nominal robot and the refusal thresholds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrationConfig {
    /// Nominal wheel radius r the scales refer to (the controller's `robot.r`) [m].
    pub r: f64,
    /// Nominal half track b (the controller's `robot.b`) [m].
    pub b: f64,
    /// Window length [s].
    pub window_s: f64,
    /// Pose averaging block at each window boundary [s] (a boundary with no pose sample in
    /// its block takes the nearest one within a quarter window).
    pub pose_block_s: f64,
    /// Longest gap between encoder (or ground-speed) samples a window may contain [s].
    pub max_encoder_gap_s: f64,
    /// Windows whose mean wheel travel (|A_l| + |A_r|)/2 is below this are at rest and skipped [m].
    pub min_window_travel_m: f64,
    /// Windows whose encoder speed v changes faster than this are left out [m/s²]: tyres
    /// slip in proportion to the force they carry, so only quasi-steady windows are fitted.
    pub max_accel: f64,
    /// Windows whose encoder yaw rate w changes faster than this are left out [rad/s²].
    pub max_yaw_accel: f64,
    /// Fit the effective half track β = b_eff/b as well (else β = 1, the nominal b).
    pub fit_half_track: bool,
    /// Fewest windows accepted.
    pub min_windows: usize,
    /// Least total distance Σ|d_i| accepted [m].
    pub min_distance_m: f64,
    /// Least total turning Σ|Δθ_i| accepted [rad].
    pub min_turn_rad: f64,
    /// Largest RMS residual of the distance equations accepted [m per window].
    pub max_residual_m: f64,
    /// Largest RMS residual of the heading equations accepted [rad per window].
    pub max_residual_rad: f64,
    /// Largest standard error of a scale (and of β) accepted [1].
    pub max_scale_se: f64,
}

impl CalibrationConfig {
    /// The defaults for a controller's nominal robot (its `robot.r`, `robot.b`).
    pub fn for_robot(p: &RobotParams) -> Self {
        CalibrationConfig {
            r: p.r,
            b: p.b,
            ..Self::default()
        }
    }

    fn validate(&self) -> Result<(), CalibrationError> {
        let pos = |x: f64| x.is_finite() && x > 0.0;
        let ok = pos(self.r)
            && pos(self.b)
            && pos(self.window_s)
            && self.pose_block_s.is_finite()
            && self.pose_block_s >= 0.0
            && self.pose_block_s < self.window_s
            && pos(self.max_encoder_gap_s)
            && self.min_window_travel_m.is_finite()
            && self.min_window_travel_m >= 0.0
            && pos(self.max_accel)
            && pos(self.max_yaw_accel)
            && [self.min_distance_m, self.min_turn_rad]
                .iter()
                .all(|x| x.is_finite() && *x >= 0.0)
            && pos(self.max_residual_m)
            && pos(self.max_residual_rad)
            && pos(self.max_scale_se);
        if ok {
            Ok(())
        } else {
            Err(CalibrationError::Config(format!("{self:?}")))
        }
    }
}

impl Default for CalibrationConfig {
    /// The paper robot's r, b; windows 0.2 s, pose blocks 50 ms; windows accelerating faster
    /// than 0.05 m/s² or 0.1 rad/s² left out; refuse below 10 windows, 1 m, 1 rad of turning,
    /// above 2 mm / 2 mrad RMS residual per window or a 0.5 % standard error.
    fn default() -> Self {
        let p = RobotParams::default();
        CalibrationConfig {
            r: p.r,
            b: p.b,
            window_s: 0.2,
            pose_block_s: 0.05,
            max_encoder_gap_s: 0.05,
            min_window_travel_m: 0.005,
            max_accel: 0.05,
            max_yaw_accel: 0.1,
            fit_half_track: true,
            min_windows: 10,
            min_distance_m: 1.0,
            min_turn_rad: 1.0,
            max_residual_m: 0.002,
            max_residual_rad: 0.002,
            max_scale_se: 0.005,
        }
    }
}

/// Why a drive gives no calibration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    /// The settings are not usable.
    #[error("invalid calibration settings: {0}")]
    Config(String),
    /// Too few windows with encoders, pose and motion.
    #[error(
        "too few usable windows: {got}, {unsteady} more left out as unsteady (need {need}; a window needs encoders, pose at both ends, motion and steady speeds)"
    )]
    TooFewWindows {
        /// Steady windows found.
        got: usize,
        /// Windows left out as unsteady.
        unsteady: usize,
        /// Windows needed.
        need: usize,
    },
    /// The drive covered too little distance.
    #[error("too little motion: {distance_m:.3} m driven (need {min_m:.3} m)")]
    TooLittleMotion {
        /// Σ|d_i| [m].
        distance_m: f64,
        /// Threshold [m].
        min_m: f64,
    },
    /// The drive turned too little to separate the wheels without trusting the nominal b.
    #[error(
        "too little turning to separate the wheels: {turn_rad:.3} rad turned in all (need {min_rad:.3} rad; drive arcs left and right)"
    )]
    TooLittleTurning {
        /// Σ|Δθ_i| [rad].
        turn_rad: f64,
        /// Threshold [rad].
        min_rad: f64,
    },
    /// The residuals are too large for a drive without slip.
    #[error(
        "the wheels slipped (or the pose is bad): RMS residual {residual_m:.2e} m / {residual_rad:.2e} rad per window (limits {max_m:.1e} m / {max_rad:.1e} rad); calibrate on a dry floor at gentle speeds"
    )]
    Slipped {
        /// RMS residual of the distance equations [m].
        residual_m: f64,
        /// RMS residual of the heading equations [rad].
        residual_rad: f64,
        /// Limit [m].
        max_m: f64,
        /// Limit [rad].
        max_rad: f64,
    },
    /// The fit is too uncertain (or singular).
    #[error("the fit is too uncertain: {0}")]
    Uncertain(String),
}

/// One window of the drive, as the fit sees it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Window {
    /// Start (mean time of the start block) [s since the first sample].
    pub t0: f64,
    /// End [s since the first sample].
    pub t1: f64,
    /// Nominal-radius wheel travel A_k = r ∫ ω_k dt, [left, right] [m].
    pub travel: [f64; 2],
    /// Pose arc length along the heading d [m].
    pub distance: f64,
    /// Heading change Δθ [rad].
    pub dtheta: f64,
    /// Mean ground-speed sensor reading over the window (its integral over the window / the
    /// window's length) [m/s], if the samples cover the window.
    pub v_sensor: Option<f64>,
    /// Encoder (nominal-radius) acceleration v̇ over the window: second half's mean v minus
    /// the first half's, over half the window [m/s²].
    pub accel: f64,
    /// Encoder yaw acceleration ẇ over the window, likewise [rad/s²].
    pub yaw_accel: f64,
}

/// An estimate with its standard error.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Estimate {
    /// The value.
    pub value: f64,
    /// Its standard error (same unit).
    pub se: f64,
}

/// The result of a calibration.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// Encoder scales [s_l, s_r] = effective radius / nominal r [1].
    pub encoder_scale: [Estimate; 2],
    /// Effective half track over the nominal, β = b_eff/b [1] (None: not fitted). Reported only:
    /// the controller keeps its `robot.b`.
    pub half_track_scale: Option<Estimate>,
    /// Ground-speed sensor bias (reading − true) [m/s] (None: no ground-speed samples).
    pub ground_speed_bias: Option<Estimate>,
    /// Standard deviation of the per-window bias (v_sensor − d/T) [m/s].
    pub bias_spread: f64,
    /// Measurements pushed.
    pub samples: usize,
    /// Windows fitted.
    pub windows: usize,
    /// Windows left out as unsteady (accelerating or changing yaw rate).
    pub unsteady: usize,
    /// Σ|d_i| [m].
    pub distance_m: f64,
    /// Σ|Δθ_i| [rad].
    pub turn_rad: f64,
    /// RMS residual of the distance equations [m per window].
    pub residual_m: f64,
    /// RMS residual of the heading equations [rad per window].
    pub residual_rad: f64,
    /// Largest |residual| of the distance equations [m].
    pub residual_max_m: f64,
}

impl Calibration {
    /// The scales [s_l, s_r] [1].
    pub fn scales(&self) -> [f64; 2] {
        [self.encoder_scale[0].value, self.encoder_scale[1].value]
    }

    /// The TOML fragment for the controller service's config: `[controller] encoder_scale`
    /// and (if estimated) `[controller.estimator] ground_speed_bias`, after a comment line
    /// `# <header>, <N> samples, ...` and comment lines with the uncertainties.
    pub fn fragment(&self, header: &str) -> String {
        let [l, r] = self.encoder_scale;
        let mut s = format!(
            "# {header}, {} samples, {} steady windows ({} unsteady left out) over {:.2} m and {:.2} rad, residual RMS {:.3} mm / {:.3} mrad per window\n",
            self.samples,
            self.windows,
            self.unsteady,
            self.distance_m,
            self.turn_rad,
            self.residual_m * 1e3,
            self.residual_rad * 1e3
        );
        s += &format!(
            "# standard errors: encoder_scale [{:.1e}, {:.1e}]",
            l.se, r.se
        );
        match self.ground_speed_bias {
            Some(b) => s += &format!(", ground_speed_bias {:.1e} m/s", b.se),
            None => s += "; no ground-speed samples: ground_speed_bias not estimated",
        }
        if let Some(b) = self.half_track_scale {
            s += &format!(
                "; effective half track b_eff/b = {:.5} ± {:.1e} (not applied)",
                b.value, b.se
            );
        }
        s += &format!(
            "\n[controller]\nencoder_scale = [{:.6}, {:.6}]\n",
            l.value, r.value
        );
        if let Some(b) = self.ground_speed_bias {
            s += &format!(
                "[controller.estimator]\nground_speed_bias = {:.6}\n",
                b.value
            );
        }
        s
    }
}

impl std::fmt::Display for Calibration {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let [l, r] = self.encoder_scale;
        writeln!(
            f,
            "encoder_scale      s_l = {:.5} ± {:.5}   s_r = {:.5} ± {:.5}   (1 σ)",
            l.value, l.se, r.value, r.se
        )?;
        if let Some(b) = self.half_track_scale {
            writeln!(
                f,
                "half track         b_eff/b = {:.5} ± {:.5}   (reported, not applied)",
                b.value, b.se
            )?;
        }
        match self.ground_speed_bias {
            Some(b) => writeln!(
                f,
                "ground_speed_bias  {:+.5} ± {:.5} m/s   (per-window spread {:.4} m/s)",
                b.value, b.se, self.bias_spread
            )?,
            None => writeln!(
                f,
                "ground_speed_bias  not estimated (no ground-speed samples)"
            )?,
        }
        write!(
            f,
            "fit                {} steady windows ({} unsteady left out) from {} samples, {:.2} m, {:.2} rad turned; residual RMS {:.3} mm (max {:.3} mm) / {:.3} mrad per window",
            self.windows,
            self.unsteady,
            self.samples,
            self.distance_m,
            self.turn_rad,
            self.residual_m * 1e3,
            self.residual_max_m * 1e3,
            self.residual_rad * 1e3
        )
    }
}

/// Pose averaged over a boundary block.
#[derive(Clone, Copy, Debug)]
struct Boundary {
    t: f64,
    x: f64,
    y: f64,
    theta: f64,
    /// Variance of the block's sample times about t [s²].
    var_t: f64,
}

/// A two-channel signal's samples (t [s], value) and their running integral: the exact
/// integral of the linearly interpolated signal (the trapezoid rule between samples).
#[derive(Clone, Debug, Default)]
struct Series {
    s: Vec<(f64, [f64; 2])>,
}

/// The running integral of a [`Series`] at its samples, and the count of gaps longer than
/// the allowed one before each sample.
struct Integral<'a> {
    s: &'a [(f64, [f64; 2])],
    cum: Vec<[f64; 2]>,
    gaps: Vec<usize>,
}

impl Series {
    fn push(&mut self, t: f64, x: [f64; 2]) {
        if self.s.last().is_none_or(|l| t > l.0) {
            self.s.push((t, x));
        }
    }

    fn integral(&self, max_gap: f64) -> Integral<'_> {
        let mut cum = Vec::with_capacity(self.s.len());
        let mut gaps = Vec::with_capacity(self.s.len());
        let (mut acc, mut n) = ([0.0; 2], 0usize);
        if !self.s.is_empty() {
            cum.push(acc);
            gaps.push(0);
        }
        for w in self.s.windows(2) {
            let h = w[1].0 - w[0].0;
            acc[0] += 0.5 * h * (w[0].1[0] + w[1].1[0]);
            acc[1] += 0.5 * h * (w[0].1[1] + w[1].1[1]);
            n += usize::from(h > max_gap);
            cum.push(acc);
            gaps.push(n);
        }
        Integral {
            s: &self.s,
            cum,
            gaps,
        }
    }
}

impl Integral<'_> {
    /// ∫ from the first sample to t, and the gap count before t; None outside the samples.
    fn at(&self, t: f64) -> Option<([f64; 2], usize)> {
        let s = self.s;
        if s.is_empty() || t < s[0].0 || t > s[s.len() - 1].0 {
            return None;
        }
        let i = s.partition_point(|e| e.0 <= t).saturating_sub(1);
        if i + 1 >= s.len() {
            return Some((self.cum[i], self.gaps[i]));
        }
        let ((ta, xa), (tb, xb)) = (s[i], s[i + 1]);
        let tau = t - ta;
        let part = |k: usize| xa[k] * tau + (xb[k] - xa[k]) * tau * tau / (2.0 * (tb - ta));
        Some((
            [self.cum[i][0] + part(0), self.cum[i][1] + part(1)],
            self.gaps[i],
        ))
    }

    /// ∫ over [a, b] if both ends lie in the samples and no long gap lies between.
    fn over(&self, a: f64, b: f64) -> Option<[f64; 2]> {
        let (ia, ga) = self.at(a)?;
        let (ib, gb) = self.at(b)?;
        (ga == gb).then_some([ib[0] - ia[0], ib[1] - ia[1]])
    }
}

/// Collects the samples of a drive and fits the calibration.
#[derive(Clone, Debug)]
pub struct Calibrator {
    cfg: CalibrationConfig,
    t0_ns: Option<u64>,
    samples: usize,
    /// Encoder samples ω_l, ω_r [rad/s].
    enc: Series,
    /// Pose samples (t [s], x, y [m], θ [rad]).
    pose: Vec<(f64, f64, f64, f64)>,
    /// Ground-speed samples v [m/s] (second channel unused).
    speed: Series,
}

impl Calibrator {
    /// An empty calibrator.
    pub fn new(cfg: CalibrationConfig) -> Self {
        Calibrator {
            cfg,
            t0_ns: None,
            samples: 0,
            enc: Series::default(),
            pose: Vec::new(),
            speed: Series::default(),
        }
    }

    /// The settings.
    pub fn config(&self) -> &CalibrationConfig {
        &self.cfg
    }

    /// Measurements pushed so far (all of them, whatever their valid bits).
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Add a measurement. Uses its encoders (ENCODERS), pose (POSITION and HEADING) and ground
    /// speed (GROUND_SPEED) where valid and finite; a signal whose time does not increase over
    /// its previous sample is dropped.
    pub fn push(&mut self, m: &Measurement) {
        self.samples += 1;
        let t0 = *self.t0_ns.get_or_insert(m.t_ns);
        let t = (m.t_ns as i128 - t0 as i128) as f64 * 1e-9;
        let has = |bits: u32| m.valid & bits == bits;
        if has(measured::ENCODERS) && m.omega_l.is_finite() && m.omega_r.is_finite() {
            self.enc.push(t, [m.omega_l, m.omega_r]);
        }
        if has(measured::POSITION | measured::HEADING)
            && [m.x, m.y, m.theta].iter().all(|v| v.is_finite())
            && self.pose.last().is_none_or(|p| t > p.0)
        {
            self.pose.push((t, m.x, m.y, m.theta));
        }
        if has(measured::GROUND_SPEED) && m.v.is_finite() {
            self.speed.push(t, [m.v, 0.0]);
        }
    }

    /// The pose averaged over the block around time t (θ averaged relative to the block's
    /// first sample, so a wrapped heading averages correctly).
    fn boundary(&self, t: f64) -> Option<Boundary> {
        let p = &self.pose;
        let half = 0.5 * self.cfg.pose_block_s;
        let lo = p.partition_point(|s| s.0 < t - half);
        let hi = p.partition_point(|s| s.0 < t + half);
        let block = if hi > lo {
            &p[lo..hi]
        } else {
            // No sample in the block: the nearest within a quarter window.
            let near = [lo.checked_sub(1), (lo < p.len()).then_some(lo)]
                .into_iter()
                .flatten()
                .min_by(|&a, &b| (p[a].0 - t).abs().total_cmp(&(p[b].0 - t).abs()))?;
            if (p[near].0 - t).abs() > 0.25 * self.cfg.window_s {
                return None;
            }
            &p[near..near + 1]
        };
        let n = block.len() as f64;
        let th0 = block[0].3;
        let (mut st, mut sx, mut sy, mut sth) = (0.0, 0.0, 0.0, 0.0);
        for s in block {
            st += s.0;
            sx += s.1;
            sy += s.2;
            sth += wrap_angle(s.3 - th0);
        }
        let t = st / n;
        Some(Boundary {
            t,
            x: sx / n,
            y: sy / n,
            theta: th0 + sth / n,
            var_t: block.iter().map(|s| (s.0 - t).powi(2)).sum::<f64>() / n,
        })
    }

    /// The windows of the drive with encoders, pose at both ends and motion.
    pub fn windows(&self) -> Vec<Window> {
        let c = &self.cfg;
        let (Some(first), Some(last)) = (self.pose.first(), self.pose.last()) else {
            return Vec::new();
        };
        if self.enc.s.len() < 2 || c.validate().is_err() {
            return Vec::new();
        }
        let enc = self.enc.integral(c.max_encoder_gap_s);
        let speed = self.speed.integral(c.max_encoder_gap_s);
        let start = first.0 + 0.5 * c.pose_block_s;
        let n = ((last.0 - start) / c.window_s).floor().max(0.0) as usize;
        let mut out = Vec::with_capacity(n);
        let mut prev = self.boundary(start);
        for j in 1..=n {
            let next = self.boundary(start + j as f64 * c.window_s);
            if let (Some(a), Some(b)) = (prev, next) {
                if let Some(w) = self.window(a, b, &enc, &speed) {
                    out.push(w);
                }
            }
            prev = next;
        }
        out
    }

    fn window(
        &self,
        a: Boundary,
        b: Boundary,
        enc: &Integral<'_>,
        speed: &Integral<'_>,
    ) -> Option<Window> {
        let c = &self.cfg;
        let t = b.t - a.t;
        if t < 0.5 * c.window_s {
            return None;
        }
        let e = enc.over(a.t, b.t)?;
        let travel = [c.r * e[0], c.r * e[1]];
        if 0.5 * (travel[0].abs() + travel[1].abs()) < c.min_window_travel_m {
            return None;
        }
        // Speeds (v, w) of each half of the window from the encoders, nominal r, b.
        let mid = 0.5 * (a.t + b.t);
        let half_speeds = |e: [f64; 2]| {
            let (l, r) = (c.r * e[0] / (0.5 * t), c.r * e[1] / (0.5 * t));
            (0.5 * (l + r), (r - l) / (2.0 * c.b))
        };
        let (v1, w1) = half_speeds(enc.over(a.t, mid)?);
        let (v2, w2) = half_speeds(enc.over(mid, b.t)?);
        let (accel, yaw_accel) = ((v2 - v1) / (0.5 * t), (w2 - w1) / (0.5 * t));
        let dtheta = wrap_angle(b.theta - a.theta);
        let mid = a.theta + 0.5 * dtheta;
        let chord = (b.x - a.x) * mid.cos() + (b.y - a.y) * mid.sin();
        let half = 0.5 * dtheta;
        let arc = if half.abs() > 1e-9 {
            half / half.sin()
        } else {
            1.0
        };
        // A block's mean position lies inside an arc by ε R, ε = w² var(t)/2: the chord
        // between two block means is (1 − ε̄) of the chord between the points.
        let w = dtheta / t;
        let shrink = 1.0 - 0.25 * w * w * (a.var_t + b.var_t);
        Some(Window {
            t0: a.t,
            t1: b.t,
            travel,
            distance: chord * arc / shrink,
            dtheta,
            v_sensor: speed.over(a.t, b.t).map(|v| v[0] / t),
            accel,
            yaw_accel,
        })
    }

    /// Fit the calibration to the samples pushed (see the module doc), or say why not.
    pub fn estimate(&self) -> Result<Calibration, CalibrationError> {
        self.cfg.validate()?;
        fit(&self.cfg, &self.windows(), self.samples)
    }
}

/// The noise of one equation type over the windows: each window's error is the difference
/// of its two boundaries' pose errors (variance `boundary` [unit²] each, shared with the
/// neighbouring window) plus an error of its own (variance `own`).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Noise {
    boundary: f64,
    own: f64,
}

impl Noise {
    /// Method of moments on residuals r (of n windows; `joined[i]`: window i starts where
    /// window i − 1 ends): lag-0 variance 2σ_b² + σ_o², lag-1 covariance −σ_b² over joined
    /// pairs; σ_o² is floored at 1e-4 σ_b² (and both at 1e-300) so Σ stays well conditioned.
    fn of(r: &[f64], joined: &[bool], dof: f64) -> Noise {
        let n = r.len() as f64;
        let g0 = r.iter().map(|x| x * x).sum::<f64>() / n * dof;
        let pairs: Vec<f64> = (1..r.len())
            .filter(|&i| joined[i])
            .map(|i| r[i] * r[i - 1])
            .collect();
        let g1 = if pairs.is_empty() {
            0.0
        } else {
            pairs.iter().sum::<f64>() / pairs.len() as f64 * dof
        };
        let boundary = (-g1).clamp(0.0, 0.5 * g0);
        let own = (g0 - 2.0 * boundary).max(1e-4 * boundary).max(1e-300);
        Noise {
            boundary: boundary.max(1e-300),
            own,
        }
    }

    /// Its covariance over the windows [unit²].
    fn covariance(&self, joined: &[bool]) -> DMatrix<f64> {
        let n = joined.len();
        DMatrix::from_fn(n, n, |i, k| {
            if i == k {
                2.0 * self.boundary + self.own
            } else if (k == i + 1 && joined[k]) || (i == k + 1 && joined[i]) {
                -self.boundary
            } else {
                0.0
            }
        })
    }
}

/// Generalised least squares: minimise (J p − y)ᵀ Σ⁻¹ (J p − y); returns p and its covariance
/// (Jᵀ Σ⁻¹ J)⁻¹, or None if Σ or the normal matrix is not positive definite.
fn gls(
    j: &DMatrix<f64>,
    y: &DVector<f64>,
    sigma: &DMatrix<f64>,
) -> Option<(DVector<f64>, DMatrix<f64>)> {
    // Whiten with Σ = L Lᵀ: L⁻¹ J p ≈ L⁻¹ y has unit, independent errors.
    let l = sigma.clone().cholesky()?.l();
    let jw = l.solve_lower_triangular(j)?;
    let yw = l.solve_lower_triangular(y)?;
    let chol = (jw.transpose() * &jw).cholesky()?;
    let p = chol.solve(&(jw.transpose() * yw));
    let cov = chol.inverse();
    p.iter().all(|v| v.is_finite()).then_some((p, cov))
}

/// Block-diagonal covariance of the two equation types.
fn block(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let (n, m) = (a.nrows(), b.nrows());
    let mut s = DMatrix::zeros(n + m, n + m);
    s.view_mut((0, 0), (n, n)).copy_from(a);
    s.view_mut((n, n), (m, m)).copy_from(b);
    s
}

/// The GLS mean of x under the window noise model (two passes), with its standard error, and
/// the standard deviation of x about it.
fn gls_mean(x: &[f64], joined: &[bool]) -> Option<(Estimate, f64)> {
    let m = x.len();
    if m == 0 {
        return None;
    }
    let j = DMatrix::from_element(m, 1, 1.0);
    let y = DVector::from_column_slice(x);
    let mean = x.iter().sum::<f64>() / m as f64;
    let dof = if m > 1 {
        m as f64 / (m - 1) as f64
    } else {
        1.0
    };
    let dev: Vec<f64> = x.iter().map(|v| v - mean).collect();
    let spread = (dev.iter().map(|d| d * d).sum::<f64>() / m as f64 * dof).sqrt();
    let (p, _) = gls(&j, &y, &Noise::of(&dev, joined, dof).covariance(joined))?;
    let dev: Vec<f64> = x.iter().map(|v| v - p[0]).collect();
    let (p, cov) = gls(&j, &y, &Noise::of(&dev, joined, dof).covariance(joined))?;
    Some((
        Estimate {
            value: p[0],
            se: cov[(0, 0)].max(0.0).sqrt(),
        },
        spread,
    ))
}

/// Fit the calibration to windows (`samples`: the measurement count reported).
pub fn fit(
    cfg: &CalibrationConfig,
    windows: &[Window],
    samples: usize,
) -> Result<Calibration, CalibrationError> {
    cfg.validate()?;
    let all = windows.len();
    let steady: Vec<Window> = windows
        .iter()
        .filter(|w| w.accel.abs() <= cfg.max_accel && w.yaw_accel.abs() <= cfg.max_yaw_accel)
        .copied()
        .collect();
    let windows = &steady[..];
    let n = windows.len();
    if n < cfg.min_windows.max(2) {
        return Err(CalibrationError::TooFewWindows {
            got: n,
            unsteady: all - n,
            need: cfg.min_windows.max(2),
        });
    }
    let distance_m: f64 = windows.iter().map(|w| w.distance.abs()).sum();
    if distance_m < cfg.min_distance_m {
        return Err(CalibrationError::TooLittleMotion {
            distance_m,
            min_m: cfg.min_distance_m,
        });
    }
    let turn_rad: f64 = windows.iter().map(|w| w.dtheta.abs()).sum();
    if turn_rad < cfg.min_turn_rad {
        return Err(CalibrationError::TooLittleTurning {
            turn_rad,
            min_rad: cfg.min_turn_rad,
        });
    }
    let b = cfg.b;
    let np = if cfg.fit_half_track { 3 } else { 2 };
    // Rows 0..n: distance; n..2n: heading (in metres, × b).
    let mut j = DMatrix::zeros(2 * n, np);
    let mut y = DVector::zeros(2 * n);
    for (i, w) in windows.iter().enumerate() {
        let [al, ar] = w.travel;
        j[(i, 0)] = 0.5 * al;
        j[(i, 1)] = 0.5 * ar;
        y[i] = w.distance;
        j[(n + i, 0)] = -0.5 * al;
        j[(n + i, 1)] = 0.5 * ar;
        if cfg.fit_half_track {
            j[(n + i, 2)] = -b * w.dtheta;
        } else {
            y[n + i] = b * w.dtheta;
        }
    }
    // Window i starts at window i − 1's end boundary: their pose errors are shared.
    let joined: Vec<bool> = (0..n)
        .map(|i| i > 0 && windows[i].t0 == windows[i - 1].t1)
        .collect();
    let singular = || CalibrationError::Uncertain("the normal equations are singular".into());
    let dof = (2 * n) as f64 / (2 * n - np) as f64;
    let sigma = |p: &DVector<f64>| {
        let r = &j * p - &y;
        let rs: Vec<f64> = r.iter().copied().collect();
        let (nd, nh) = (
            Noise::of(&rs[..n], &joined, dof),
            Noise::of(&rs[n..], &joined, dof),
        );
        (block(&nd.covariance(&joined), &nh.covariance(&joined)), r)
    };
    // Ordinary least squares, then twice GLS with the noise of the previous pass's residuals.
    let (mut p, _) = gls(&j, &y, &DMatrix::identity(2 * n, 2 * n)).ok_or_else(singular)?;
    let mut cov = DMatrix::zeros(np, np);
    for _ in 0..2 {
        (p, cov) = gls(&j, &y, &sigma(&p).0).ok_or_else(singular)?;
    }
    let r = sigma(&p).1;
    let est = |k: usize| Estimate {
        value: p[k],
        se: cov[(k, k)].max(0.0).sqrt(),
    };
    let rms =
        |range: std::ops::Range<usize>| (range.map(|k| r[k] * r[k]).sum::<f64>() / n as f64).sqrt();
    let residual_m = rms(0..n);
    let residual_rad = rms(n..2 * n) / b;
    let residual_max_m = (0..n).map(|k| r[k].abs()).fold(0.0, f64::max);
    if residual_m > cfg.max_residual_m || residual_rad > cfg.max_residual_rad {
        return Err(CalibrationError::Slipped {
            residual_m,
            residual_rad,
            max_m: cfg.max_residual_m,
            max_rad: cfg.max_residual_rad,
        });
    }
    let encoder_scale = [est(0), est(1)];
    let half_track_scale = cfg.fit_half_track.then(|| est(2));
    for (name, e) in [("s_l", encoder_scale[0]), ("s_r", encoder_scale[1])]
        .into_iter()
        .chain(half_track_scale.map(|e| ("b_eff/b", e)))
    {
        if !(e.value.is_finite() && e.value > 0.0 && e.se <= cfg.max_scale_se) {
            return Err(CalibrationError::Uncertain(format!(
                "{name} = {:.5} ± {:.5} (largest standard error accepted {:.5})",
                e.value, e.se, cfg.max_scale_se
            )));
        }
    }
    // Bias of the ground-speed sensor against the pose's speed, window by window (the
    // windows without ground speed drop out, and with them their joins).
    let mut biases = Vec::with_capacity(n);
    let mut bias_joined = Vec::with_capacity(n);
    let mut prev_kept = false;
    for (i, w) in windows.iter().enumerate() {
        match w.v_sensor {
            Some(v) => {
                biases.push(v - w.distance / (w.t1 - w.t0));
                bias_joined.push(prev_kept && joined[i]);
                prev_kept = true;
            }
            None => prev_kept = false,
        }
    }
    let (ground_speed_bias, bias_spread) = match gls_mean(&biases, &bias_joined) {
        Some((e, spread)) => (Some(e), spread),
        None => (None, 0.0),
    };
    Ok(Calibration {
        encoder_scale,
        half_track_scale,
        ground_speed_bias,
        bias_spread,
        samples,
        windows: n,
        unsteady: all - n,
        distance_m,
        turn_rad,
        residual_m,
        residual_rad,
        residual_max_m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exact samples of a unicycle drive with effective radii s_k r, half track β b, sensor
    /// bias: the drive straight, then arcs left and right, 1 kHz, integrated with fine steps.
    fn drive(scale: [f64; 2], beta: f64, bias: f64, w_turn: f64, th0: f64) -> Vec<Measurement> {
        let (r, b) = (0.05, 0.15);
        let (mut x, mut y, mut th) = (0.3, -0.2, th0);
        let mut out = Vec::new();
        let dt = 1e-3;
        let speeds = |t: f64| {
            let v = 0.3 * (1.0 - (-t / 0.3).exp()) + 0.01 * (2.0 * t).sin();
            // Smooth steps 0 → +w_turn at 2 s → −w_turn at 5 s (the data must be smooth for
            // the exact recovery: a jump in ω is integrated as a ramp between samples).
            let step = |t0: f64| 0.5 * (1.0 + ((t - t0) / 0.15).tanh());
            let w = w_turn * (step(2.0) - 2.0 * step(5.0)) + 0.02 * t.cos();
            (v, w)
        };
        let sub = 20;
        for k in 0..8000 {
            let t = k as f64 * dt;
            let (v, w) = speeds(t);
            // Ground wheel speeds v ∓ β b w; the encoders read them over the effective radius.
            let (vl, vr) = (v - beta * b * w, v + beta * b * w);
            out.push(Measurement {
                t_ns: 5_000_000_000 + k * 1_000_000,
                omega_l: vl / (scale[0] * r),
                omega_r: vr / (scale[1] * r),
                yaw_rate: w,
                x,
                y,
                theta: th,
                v: v + bias,
                valid: measured::ENCODERS
                    | measured::POSITION
                    | measured::HEADING
                    | measured::GROUND_SPEED
                    | measured::YAW_RATE,
                ..Default::default()
            });
            // RK4 of the unicycle over the period, in `sub` steps.
            let h = dt / sub as f64;
            for s in 0..sub {
                let t0 = t + s as f64 * h;
                let f = |tt: f64, th: f64| {
                    let (v, w) = speeds(tt);
                    (v * th.cos(), v * th.sin(), w)
                };
                let k1 = f(t0, th);
                let k2 = f(t0 + h / 2.0, th + h / 2.0 * k1.2);
                let k3 = f(t0 + h / 2.0, th + h / 2.0 * k2.2);
                let k4 = f(t0 + h, th + h * k3.2);
                x += h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
                y += h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
                th += h / 6.0 * (k1.2 + 2.0 * k2.2 + 2.0 * k3.2 + k4.2);
            }
        }
        out
    }

    fn calibrate(
        ms: &[Measurement],
        cfg: CalibrationConfig,
    ) -> Result<Calibration, CalibrationError> {
        let mut c = Calibrator::new(cfg);
        for m in ms {
            c.push(m);
        }
        c.estimate()
    }

    /// Windows of exact kinematics satisfy the two equations to rounding: the least squares
    /// recovers s_l, s_r, β to 1e-9 from them.
    #[test]
    fn least_squares_recovers_exact_windows() {
        let b = 0.15;
        let (s, beta) = ([1.0515, 0.98], 1.03);
        let mut ws = Vec::new();
        for i in 0..40 {
            let t = i as f64 * 0.2;
            let (v, w) = (0.3 + 0.05 * (t * 1.3).sin(), 0.6 * (t * 0.7).sin());
            let (gl, gr) = ((v - beta * b * w) * 0.2, (v + beta * b * w) * 0.2);
            ws.push(Window {
                t0: t,
                t1: t + 0.2,
                travel: [gl / s[0], gr / s[1]],
                distance: v * 0.2,
                dtheta: w * 0.2,
                v_sensor: Some(v + 0.0123),
                ..Window::default()
            });
        }
        let cfg = CalibrationConfig::default();
        let c = fit(&cfg, &ws, 8000).unwrap();
        assert!((c.encoder_scale[0].value - s[0]).abs() < 1e-9, "{c}");
        assert!((c.encoder_scale[1].value - s[1]).abs() < 1e-9, "{c}");
        assert!(
            (c.half_track_scale.unwrap().value - beta).abs() < 1e-9,
            "{c}"
        );
        let bias = c.ground_speed_bias.unwrap();
        assert!((bias.value - 0.0123).abs() < 1e-12 && bias.se < 1e-12);
        assert!(c.residual_m < 1e-12 && c.residual_rad < 1e-12);
        // With the nominal half track (β fixed at 1) on data with β = 1.
        let ws1: Vec<Window> = ws
            .iter()
            .map(|w| {
                let (v, om) = (w.distance / 0.2, w.dtheta / 0.2);
                Window {
                    travel: [(v - b * om) * 0.2 / s[0], (v + b * om) * 0.2 / s[1]],
                    ..*w
                }
            })
            .collect();
        let cfg1 = CalibrationConfig {
            fit_half_track: false,
            ..cfg
        };
        let c1 = fit(&cfg1, &ws1, 8000).unwrap();
        assert!(c1.half_track_scale.is_none());
        assert!((c1.encoder_scale[0].value - s[0]).abs() < 1e-9);
        assert!((c1.encoder_scale[1].value - s[1]).abs() < 1e-9);
    }

    /// From exact 1 kHz samples of a drive (windowing, block averaging, chord → arc, encoder
    /// integration, the steadiness filter included): the scales to 2e-5, the bias to 1e-5 m/s.
    /// What is left is the method's, not noise: the chord → arc and block-mean corrections
    /// assume a constant yaw rate and speed over a window. Measured: 4.5e-6 and 9.5e-6
    /// (scales), 2e-6 m/s (bias).
    #[test]
    fn exact_samples_give_the_scales() {
        let ms = drive([1.03, 0.97], 1.0, 0.01, 0.5, 0.4);
        let c = calibrate(&ms, CalibrationConfig::default()).unwrap();
        let e = [
            c.encoder_scale[0].value - 1.03,
            c.encoder_scale[1].value - 0.97,
        ];
        assert!(e[0].abs() < 2e-5 && e[1].abs() < 2e-5, "{c}");
        let beta = c.half_track_scale.unwrap().value;
        assert!((beta - 1.0).abs() < 5e-5, "{c}");
        let bias = c.ground_speed_bias.unwrap().value;
        assert!((bias - 0.01).abs() < 1e-5, "{bias}");
        assert!(c.windows >= 25 && c.samples == 8000, "{c}");
        let f = c.fragment("test");
        assert!(
            f.starts_with("# test, 8000 samples, 28 steady windows"),
            "{f}"
        );
        let t: toml::Table = toml::from_str(&f).unwrap();
        let ctl = t["controller"].as_table().unwrap();
        assert_eq!(ctl.len(), 2, "encoder_scale and estimator only: {f}");
        let sc = ctl["encoder_scale"].as_array().unwrap();
        assert!((sc[0].as_float().unwrap() - 1.03).abs() < 3e-5, "{f}");
        assert!((sc[1].as_float().unwrap() - 0.97).abs() < 3e-5, "{f}");
        let est = ctl["estimator"].as_table().unwrap();
        assert_eq!(est.len(), 1, "{f}");
        assert!((est["ground_speed_bias"].as_float().unwrap() - 0.01).abs() < 1e-5);
    }

    /// A straight drive is refused (too little turning); so is a drive at rest or one with
    /// no pose.
    #[test]
    fn straight_or_short_drives_are_refused() {
        let ms = drive([1.0, 1.0], 1.0, 0.0, 0.0, 0.4);
        // The 0.05 rad/s wobble turns ≈ 0.05·8·(2/π) rad ≪ 1 rad.
        assert!(matches!(
            calibrate(&ms, CalibrationConfig::default()),
            Err(CalibrationError::TooLittleTurning { .. })
        ));
        let rest: Vec<Measurement> = ms
            .iter()
            .map(|m| Measurement {
                omega_l: 0.0,
                omega_r: 0.0,
                x: 0.0,
                y: 0.0,
                theta: 0.0,
                ..*m
            })
            .collect();
        assert!(matches!(
            calibrate(&rest, CalibrationConfig::default()),
            Err(CalibrationError::TooFewWindows { got: 0, .. })
        ));
        let no_pose: Vec<Measurement> = ms
            .iter()
            .map(|m| Measurement {
                valid: measured::ENCODERS,
                ..*m
            })
            .collect();
        assert!(calibrate(&no_pose, CalibrationConfig::default()).is_err());
        let short = drive([1.0, 1.0], 1.0, 0.0, 0.5, 0.4);
        assert!(matches!(
            calibrate(&short[..1500], CalibrationConfig::default()),
            Err(CalibrationError::TooFewWindows { .. })
        ));
        let far = CalibrationConfig {
            min_distance_m: 5.0,
            ..CalibrationConfig::default()
        };
        assert!(matches!(
            calibrate(&short, far),
            Err(CalibrationError::TooLittleMotion { .. })
        ));
    }

    /// A wheel that slips for a while (its encoder reads 15 % more than it rolls) is refused.
    #[test]
    fn slip_is_refused() {
        let mut ms = drive([1.0, 1.0], 1.0, 0.0, 0.5, 0.4);
        for m in &mut ms[3000..4500] {
            m.omega_l *= 1.15;
        }
        let e = calibrate(&ms, CalibrationConfig::default()).unwrap_err();
        assert!(matches!(e, CalibrationError::Slipped { .. }), "{e}");
    }

    /// A wrapped heading (in (−π, π]) and a pose at 50 Hz (one sample per block) give the same
    /// answer (to the method's 3e-5 at 0.9 rad/s: measured 1e-5).
    #[test]
    fn wrapped_heading_and_slow_pose() {
        // Starts at θ = 3 rad and turns left past π: the wrapped heading jumps by −2π.
        let mut ms = drive([1.02, 1.01], 1.0, 0.0, 0.9, 3.0);
        for (k, m) in ms.iter_mut().enumerate() {
            m.theta = wrap_angle(m.theta);
            if k % 20 != 0 {
                m.valid &= !(measured::POSITION | measured::HEADING);
            }
        }
        let c = calibrate(&ms, CalibrationConfig::default()).unwrap();
        assert!((c.encoder_scale[0].value - 1.02).abs() < 3e-5, "{c}");
        assert!((c.encoder_scale[1].value - 1.01).abs() < 3e-5, "{c}");
    }
}
