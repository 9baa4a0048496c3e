//! Reference paths as functions of path time t [s]: pose, speeds and their derivatives.
//!
//! The kinds (the `kind` key of a scenario's `[planner.path]` table; `docs/paths.md` has every
//! key, unit and formula): `arc`, `line`, `figure-eight`, `lemniscate` (closed form) and
//! `waypoints` (a C² cubic spline through points at constant speed, [`spline`]). Every kind
//! gives x, y [m], a heading θ [rad], v [m/s], w [rad/s], v̇ [m/s²] and ẇ [rad/s²]; θ is
//! continuous for all kinds but `figure-eight`, whose θ is atan2(ẏ, ẋ) in (−π, π].
//!
//! A scenario author sets `[plant.initial]` (x, y, theta, v, w) to the path's point at t = 0,
//! [`Path::initial`]; [`PathPoint::plant_initial_toml`] prints it as that table.

pub mod spline;

use serde::{Deserialize, Serialize};
pub use spline::{WaypointPath, WaypointSpec};

/// An invalid path, with the reason.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct PathError(pub String);

/// A reference path for a unicycle.
///
/// Not `Copy`: a waypoint path owns its spline and arc-length table (clone it instead).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Path {
    /// Constant v, w from (x0, y0, θ0): a circle (or a line for w = 0). The paper's circle
    /// x = cos t, y = sin t is x0 = 1, y0 = 0, θ0 = π/2, v = w = 1.
    Arc {
        /// Start x [m].
        x0: f64,
        /// Start y [m].
        y0: f64,
        /// Start heading [rad].
        theta0: f64,
        /// Linear speed v_r [m/s].
        v: f64,
        /// Angular speed w_r [rad/s].
        w: f64,
    },
    /// Straight line from (x0, y0) along θ0 at speed v0, accelerating at `accel` from
    /// `accel_from_s` until the speed is v1, then at v1 (v0, v1 ≥ 0).
    Line {
        /// Start x [m].
        x0: f64,
        /// Start y [m].
        y0: f64,
        /// Heading [rad].
        theta0: f64,
        /// Initial speed v0 [m/s].
        v0: f64,
        /// Time the acceleration starts [s].
        accel_from_s: f64,
        /// Acceleration [m/s²] (> 0).
        accel: f64,
        /// Final speed v1 [m/s].
        v1: f64,
    },
    /// Figure eight x = cx + A sin(Ω t), y = cy + (A/2) sin(2Ω t): speed and curvature vary
    /// all the time, so M̄ η̇_d and C̄ η_d are never constant. θ = atan2(ẏ, ẋ) jumps by 2π
    /// where the heading crosses ±π (heading errors are wrapped downstream).
    FigureEight {
        /// Centre x [m].
        cx: f64,
        /// Centre y [m].
        cy: f64,
        /// Amplitude A [m].
        amplitude: f64,
        /// Angular rate Ω [rad/s].
        omega: f64,
    },
    /// Lemniscate of Bernoulli of half-width a, centred at (cx, cy), rotated by ρ, with the
    /// parameter φ = Ω t: x = cx + a cos φ / (1 + sin²φ), y = cy + a sin φ cos φ / (1 + sin²φ)
    /// before the rotation. It starts at its right tip (φ = 0), runs the right lobe
    /// counter-clockwise and the left one clockwise (Ω > 0; Ω < 0 runs it the other way,
    /// heading down at the start); period 2π/|Ω|. v = a|Ω|/√(1 + sin²φ) ∈ [a|Ω|/√2, a|Ω|] (never 0),
    /// w = 3Ω cos φ/(1 + sin²φ); θ stays in ρ + [−π/4, 5π/4] (Ω > 0) or ρ + [−5π/4, π/4].
    Lemniscate {
        /// Centre x [m].
        cx: f64,
        /// Centre y [m].
        cy: f64,
        /// Half-width a [m] (> 0): the tips are at distance a from the centre.
        a: f64,
        /// Parameter rate Ω [rad/s] (≠ 0; its sign is the direction).
        omega: f64,
        /// Rotation ρ of the curve about its centre [rad] (default 0: tips on the x axis).
        #[serde(default)]
        rotation: f64,
    },
    /// A C² cubic spline through `points` (natural, or periodic with `closed = true`) at
    /// constant speed `v` (see [`spline`]).
    Waypoints(WaypointPath),
}

impl Default for Path {
    fn default() -> Self {
        Path::Arc {
            x0: 1.0,
            y0: 0.0,
            theta0: std::f64::consts::FRAC_PI_2,
            v: 1.0,
            w: 1.0,
        }
    }
}

/// One point of a path: pose, speeds and their derivatives at a path time.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PathPoint {
    /// x_r [m].
    pub x: f64,
    /// y_r [m].
    pub y: f64,
    /// θ_r [rad] (continuous).
    pub theta: f64,
    /// v_r [m/s].
    pub v: f64,
    /// w_r [rad/s].
    pub w: f64,
    /// v̇_r [m/s²].
    pub v_dot: f64,
    /// ẇ_r [rad/s²].
    pub w_dot: f64,
}

impl Path {
    /// The point at path time t [s].
    pub fn at(&self, t: f64) -> PathPoint {
        match *self {
            Path::Arc {
                x0,
                y0,
                theta0,
                v,
                w,
            } => {
                let th = theta0 + w * t;
                let (x, y) = if w.abs() > 1e-12 {
                    (
                        x0 + v / w * (th.sin() - theta0.sin()),
                        y0 - v / w * (th.cos() - theta0.cos()),
                    )
                } else {
                    (x0 + v * t * theta0.cos(), y0 + v * t * theta0.sin())
                };
                PathPoint {
                    x,
                    y,
                    theta: th,
                    v,
                    w,
                    v_dot: 0.0,
                    w_dot: 0.0,
                }
            }
            Path::Line {
                x0,
                y0,
                theta0,
                v0,
                accel_from_s: t0,
                accel,
                v1,
            } => {
                let a = if v1 >= v0 { accel } else { -accel };
                let t_ramp = (v1 - v0) / a;
                let tau = (t - t0).clamp(0.0, t_ramp);
                let s = v0 * t.min(t0)
                    + v0 * tau
                    + 0.5 * a * tau * tau
                    + v1 * (t - t0 - t_ramp).max(0.0);
                let ramping = t > t0 && t < t0 + t_ramp;
                PathPoint {
                    x: x0 + s * theta0.cos(),
                    y: y0 + s * theta0.sin(),
                    theta: theta0,
                    v: v0 + a * tau,
                    w: 0.0,
                    v_dot: if ramping { a } else { 0.0 },
                    w_dot: 0.0,
                }
            }
            Path::FigureEight {
                cx,
                cy,
                amplitude: a,
                omega: om,
            } => {
                let (s1, c1) = (om * t).sin_cos();
                let (s2, c2) = (2.0 * om * t).sin_cos();
                let (xd, yd) = (a * om * c1, a * om * c2);
                let (xdd, ydd) = (-a * om * om * s1, -2.0 * a * om * om * s2);
                let (xddd, yddd) = (-a * om.powi(3) * c1, -4.0 * a * om.powi(3) * c2);
                let d = xd * xd + yd * yd;
                let v = d.sqrt();
                let n = xd * ydd - yd * xdd;
                let w = n / d;
                let v_dot = (xd * xdd + yd * ydd) / v;
                let n_dot = xd * yddd - yd * xddd;
                let d_dot = 2.0 * (xd * xdd + yd * ydd);
                let w_dot = (n_dot * d - n * d_dot) / (d * d);
                PathPoint {
                    x: cx + a * s1,
                    y: cy + 0.5 * a * s2,
                    theta: yd.atan2(xd),
                    v,
                    w,
                    v_dot,
                    w_dot,
                }
            }
            Path::Lemniscate {
                cx,
                cy,
                a,
                omega: om,
                rotation: rho,
            } => {
                // x/a = cos φ / D, y/a = (sin 2φ / 2) / D, D = 1 + sin²φ, and their derivatives
                // in φ up to the third.
                let phi = om * t;
                let (s1, c1) = phi.sin_cos();
                let (s2, c2) = (2.0 * phi).sin_cos();
                let d = [1.0 + s1 * s1, s2, 2.0 * c2, -4.0 * s2];
                let fx = quotient([c1, -s1, -c1, s1], d);
                let fy = quotient([0.5 * s2, c2, -2.0 * s2, -4.0 * c2], d);
                // Time derivatives k = 0..3: a Ω^k f^(k), rotated by ρ.
                let (sr, cr) = rho.sin_cos();
                let mut p = [[0.0; 2]; 4];
                let mut scale = a;
                for k in 0..4 {
                    let (lx, ly) = (scale * fx[k], scale * fy[k]);
                    p[k] = [cr * lx - sr * ly, sr * lx + cr * ly];
                    scale *= om;
                }
                let (v, w, v_dot, w_dot) = unicycle(p[1], p[2], p[3]);
                // Heading of (dx/dφ, dy/dφ) measured from π/2: it stays in [−3π/4, 3π/4], so
                // atan2 never crosses its cut and θ is continuous for all t.
                let reverse = if om < 0.0 { -std::f64::consts::PI } else { 0.0 };
                let theta = rho + std::f64::consts::FRAC_PI_2 + (-fx[1]).atan2(fy[1]) + reverse;
                PathPoint {
                    x: cx + p[0][0],
                    y: cy + p[0][1],
                    theta,
                    v,
                    w,
                    v_dot,
                    w_dot,
                }
            }
            Path::Waypoints(ref wp) => wp.at(t),
        }
    }

    /// The point at t = 0: what a scenario's `[plant.initial]` (x, y, theta, v, w) should
    /// hold for the robot to start on the reference at its speed (see
    /// [`PathPoint::plant_initial_toml`]).
    pub fn initial(&self) -> PathPoint {
        self.at(0.0)
    }

    /// True if every parameter is finite and the path is defined everywhere.
    pub fn is_valid(&self) -> bool {
        self.validate().is_ok()
    }

    /// Check every parameter: finite, and the path defined everywhere (a waypoint path was
    /// checked when it was built).
    pub fn validate(&self) -> Result<(), PathError> {
        let finite = |kind: &str, names: &[&str], vals: &[f64]| match vals
            .iter()
            .position(|x| !x.is_finite())
        {
            Some(i) => Err(PathError(format!("{kind}: {} must be finite", names[i]))),
            None => Ok(()),
        };
        let check = |ok: bool, msg: &str| {
            if ok {
                Ok(())
            } else {
                Err(PathError(msg.to_string()))
            }
        };
        match *self {
            Path::Arc {
                x0,
                y0,
                theta0,
                v,
                w,
            } => finite(
                "arc",
                &["x0", "y0", "theta0", "v", "w"],
                &[x0, y0, theta0, v, w],
            ),
            Path::Line {
                x0,
                y0,
                theta0,
                v0,
                accel_from_s,
                accel,
                v1,
            } => {
                finite(
                    "line",
                    &["x0", "y0", "theta0", "v0", "accel_from_s", "accel", "v1"],
                    &[x0, y0, theta0, v0, accel_from_s, accel, v1],
                )?;
                check(accel > 0.0, "line: accel must be > 0 m/s²")?;
                check(v0 >= 0.0 && v1 >= 0.0, "line: v0 and v1 must be ≥ 0 m/s")
            }
            Path::FigureEight {
                cx,
                cy,
                amplitude,
                omega,
            } => {
                finite(
                    "figure-eight",
                    &["cx", "cy", "amplitude", "omega"],
                    &[cx, cy, amplitude, omega],
                )?;
                check(amplitude > 0.0, "figure-eight: amplitude must be > 0 m")?;
                check(omega > 0.0, "figure-eight: omega must be > 0 rad/s")
            }
            Path::Lemniscate {
                cx,
                cy,
                a,
                omega,
                rotation,
            } => {
                finite(
                    "lemniscate",
                    &["cx", "cy", "a", "omega", "rotation"],
                    &[cx, cy, a, omega, rotation],
                )?;
                check(a > 0.0, "lemniscate: a must be > 0 m")?;
                check(
                    omega != 0.0,
                    "lemniscate: omega must be ≠ 0 rad/s (its sign is the direction)",
                )
            }
            Path::Waypoints(_) => Ok(()),
        }
    }
}

impl PathPoint {
    /// The `[plant.initial]` table (x, y, theta, v, w) that starts a plant on this point, in
    /// TOML (shortest round-trip decimals).
    pub fn plant_initial_toml(&self) -> String {
        format!(
            "[plant.initial]\nx = {:?}\ny = {:?}\ntheta = {:?}\nv = {:?}\nw = {:?}\n",
            self.x, self.y, self.theta, self.v, self.w
        )
    }
}

/// f = N/D and its first three derivatives, from those of N and D (D ≠ 0): Leibniz's rule on
/// f D = N.
fn quotient(n: [f64; 4], d: [f64; 4]) -> [f64; 4] {
    let f0 = n[0] / d[0];
    let f1 = (n[1] - f0 * d[1]) / d[0];
    let f2 = (n[2] - 2.0 * f1 * d[1] - f0 * d[2]) / d[0];
    let f3 = (n[3] - 3.0 * f2 * d[1] - 3.0 * f1 * d[2] - f0 * d[3]) / d[0];
    [f0, f1, f2, f3]
}

/// (v [m/s], w [rad/s], v̇ [m/s²], ẇ [rad/s²]) of a planar curve from its velocity ṗ,
/// acceleration p̈ and jerk p⃛ (ṗ ≠ 0): v = |ṗ|, w = (ẋÿ − ẏẍ)/v², and their time
/// derivatives.
fn unicycle(pd: [f64; 2], pdd: [f64; 2], pddd: [f64; 2]) -> (f64, f64, f64, f64) {
    let d = pd[0] * pd[0] + pd[1] * pd[1];
    let v = d.sqrt();
    let n = pd[0] * pdd[1] - pd[1] * pdd[0];
    let w = n / d;
    let dot = pd[0] * pdd[0] + pd[1] * pdd[1];
    let v_dot = dot / v;
    let n_dot = pd[0] * pddd[1] - pd[1] * pddd[0];
    let w_dot = (n_dot * d - n * 2.0 * dot) / (d * d);
    (v, w, v_dot, w_dot)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unicycle's kinematics hold along every path: ẋ = v cos θ, ẏ = v sin θ, θ̇ = w, and
    /// v̇, ẇ are the derivatives of v, w (central differences).
    #[test]
    fn paths_are_self_consistent() {
        let paths = [
            Path::default(),
            Path::Arc {
                x0: 0.0,
                y0: 0.0,
                theta0: 0.0,
                v: 0.2,
                w: 0.35,
            },
            Path::FigureEight {
                cx: 0.0,
                cy: 0.0,
                amplitude: 1.0,
                omega: 0.5,
            },
            Path::Lemniscate {
                cx: 0.3,
                cy: -0.1,
                a: 1.2,
                omega: 0.4,
                rotation: 0.5,
            },
            // Accelerates on 1.0 < t < 1.9 (the samples at 0.37 k avoid both corners).
            Path::Line {
                x0: 0.5,
                y0: -0.2,
                theta0: 0.3,
                v0: 0.3,
                accel_from_s: 1.0,
                accel: 1.0,
                v1: 1.2,
            },
        ];
        let h = 1e-6;
        for p in paths {
            for k in 0..50 {
                let t = 0.37 * k as f64;
                let (a, n, m) = (p.at(t), p.at(t + h), p.at(t - h));
                let d = |f: fn(&PathPoint) -> f64| (f(&n) - f(&m)) / (2.0 * h);
                assert!(
                    (d(|q| q.x) - a.v * a.theta.cos()).abs() < 1e-6,
                    "{p:?} t {t}"
                );
                assert!((d(|q| q.y) - a.v * a.theta.sin()).abs() < 1e-6);
                let dth = wmr_model::wrap_angle(n.theta - m.theta) / (2.0 * h);
                assert!((dth - a.w).abs() < 1e-5);
                assert!((d(|q| q.v) - a.v_dot).abs() < 1e-5);
                assert!((d(|q| q.w) - a.w_dot).abs() < 1e-5, "ẇ at {t}");
            }
        }
    }
}
