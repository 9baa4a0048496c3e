//! Waypoint paths (`kind = "waypoints"`): a C² cubic spline through given points, traversed
//! at a constant speed v [m/s].
//!
//! Method (standard, see e.g. de Boor, *A Practical Guide to Splines*, ch. IV):
//!
//! - **Parameter**: chord length, u_0 = 0, u_{i+1} = u_i + |P_{i+1} − P_i| [m]. It is the
//!   usual choice for interpolating splines in the plane: |dp/du| ≈ 1, no overshoot from
//!   uneven spacing as a uniform parameter gives.
//! - **Spline**: x(u) and y(u) are cubic splines through the points — natural (p'' = 0 at both
//!   ends) for an open path, periodic (p, p', p'' continuous across the closing segment
//!   P_{n−1} → P_0) for `closed = true`. Both are C² in u, so (while dp/du ≠ 0) the
//!   curvature κ is continuous and dκ/ds only jumps at the points (the third derivative of a
//!   cubic spline does). A centripetal Catmull–Rom curve would be only C¹ (κ jumps at every
//!   point), hence not used.
//! - **Arc length**: a table built once at construction splits every segment into
//!   sub-intervals (refined until 5-point Gauss–Legendre is accurate to ~1e-12 of their
//!   length and the heading turns < 0.3 rad in each), holding arc length s [m] and the
//!   unwrapped heading θ [rad] at their starts. The point at s is found by a binary search in
//!   that table, O(log n), then Newton's method on s(u) = s_k + ∫|p'| du within the
//!   sub-interval (same quadrature, so s(u) is continuous across the table): no allocation.
//! - **Traversal**: s = v t; θ = heading of dp/du (continuous: the table's unwrapped heading
//!   plus a wrapped difference, plus 2π·(turns per lap) per lap of a closed loop); v̇ = 0;
//!   w = v κ [rad/s]; ẇ = v² dκ/ds [rad/s²]. An open path, whose natural-spline ends have
//!   κ = 0, continues before t = 0 and after its last point on the straight line of its end
//!   tangent at v (pose and w stay continuous there). A closed path repeats, lap after lap.
//!
//! A set of points whose spline (nearly) stops — e.g. three collinear points that go out and
//! back, a cusp — is rejected: a unicycle cannot follow it at constant speed.

use super::{PathError, PathPoint};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;
use wmr_model::wrap_angle;

/// The keys of a waypoint path in `[planner.path]` (`kind = "waypoints"`).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WaypointSpec {
    /// The points [[x, y], …] [m], in the order travelled (≥ 3; a closed loop does not
    /// repeat its first point at the end).
    pub points: Vec<[f64; 2]>,
    /// Cruise speed v [m/s] (> 0).
    pub v: f64,
    /// True for a loop through the last point back to the first (default false).
    #[serde(default)]
    pub closed: bool,
}

/// Two points closer than this [m] count as the same point.
pub const MIN_POINT_SPACING_M: f64 = 1e-9;
/// Smallest |dp/du| accepted along the spline (u is chord length, so |dp/du| ≈ 1 for a
/// well-spread set of points; near 0 is a cusp).
const MIN_PARAM_SPEED: f64 = 1e-3;
/// Largest heading change inside one table sub-interval [rad].
const MAX_SUB_TURN: f64 = 0.3;
/// Relative Gauss–Legendre error allowed in one table sub-interval.
const QUAD_TOL: f64 = 1e-12;
/// Most sub-intervals per segment before the spline is declared too sharp.
const MAX_SUBS_PER_SEGMENT: usize = 4096;

/// 5-point Gauss–Legendre nodes on [−1, 1] and their weights.
const GL_X: [f64; 5] = [
    -0.906_179_845_938_664,
    -0.538_469_310_105_683,
    0.0,
    0.538_469_310_105_683,
    0.906_179_845_938_664,
];
const GL_W: [f64; 5] = [
    0.236_926_885_056_189_1,
    0.478_628_670_499_366_5,
    0.568_888_888_888_888_9,
    0.478_628_670_499_366_5,
    0.236_926_885_056_189_1,
];

/// One cubic segment: x(τ) = Σ x[k] τ^k, y likewise, τ ∈ [0, h] [m].
#[derive(Clone, Copy, Debug)]
struct Cubic {
    x: [f64; 4],
    y: [f64; 4],
}

impl Cubic {
    fn pos(&self, t: f64) -> [f64; 2] {
        let h = |c: &[f64; 4]| c[0] + t * (c[1] + t * (c[2] + t * c[3]));
        [h(&self.x), h(&self.y)]
    }
    /// First, second and third derivatives in τ.
    fn d123(&self, t: f64) -> [[f64; 2]; 3] {
        let d1 = |c: &[f64; 4]| c[1] + t * (2.0 * c[2] + t * 3.0 * c[3]);
        let d2 = |c: &[f64; 4]| 2.0 * c[2] + 6.0 * c[3] * t;
        [
            [d1(&self.x), d1(&self.y)],
            [d2(&self.x), d2(&self.y)],
            [6.0 * self.x[3], 6.0 * self.y[3]],
        ]
    }
    fn speed(&self, t: f64) -> f64 {
        let d1 = |c: &[f64; 4]| c[1] + t * (2.0 * c[2] + t * 3.0 * c[3]);
        d1(&self.x).hypot(d1(&self.y))
    }
    fn heading(&self, t: f64) -> f64 {
        let d1 = |c: &[f64; 4]| c[1] + t * (2.0 * c[2] + t * 3.0 * c[3]);
        d1(&self.y).atan2(d1(&self.x))
    }
    /// Arc length from τ = a to b [m] (5-point Gauss–Legendre).
    fn arc(&self, a: f64, b: f64) -> f64 {
        let (m, r) = (0.5 * (a + b), 0.5 * (b - a));
        let mut sum = 0.0;
        for k in 0..5 {
            sum += GL_W[k] * self.speed(m + r * GL_X[k]);
        }
        r * sum
    }
}

/// One row of the arc-length table: the sub-interval [τ0, τ1] of segment `seg`, whose arc
/// length runs from s0 to s1 [m], with the unwrapped heading θ0 [rad] at τ0.
#[derive(Clone, Copy, Debug)]
struct Sub {
    s0: f64,
    s1: f64,
    seg: usize,
    tau0: f64,
    tau1: f64,
    theta0: f64,
}

/// A waypoint path ready to evaluate: the spline and its arc-length table, built (and
/// validated) once from a [`WaypointSpec`]. Serialises as its spec.
#[derive(Clone, Serialize, Deserialize)]
#[serde(try_from = "WaypointSpec", into = "WaypointSpec")]
pub struct WaypointPath {
    spec: WaypointSpec,
    segs: Vec<Cubic>,
    subs: Vec<Sub>,
    /// Arc length at each listed point [m].
    point_s: Vec<f64>,
    /// Total arc length [m] (one lap of a closed loop).
    length: f64,
    /// Heading gained per lap of a closed loop [rad] (2π·turns), 0 for an open path.
    turn_per_lap: f64,
}

impl std::fmt::Debug for WaypointPath {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WaypointPath")
            .field("points", &self.spec.points)
            .field("v", &self.spec.v)
            .field("closed", &self.spec.closed)
            .field("length", &self.length)
            .finish()
    }
}

/// Two waypoint paths are equal when their specs are (the tables follow from them).
impl PartialEq for WaypointPath {
    fn eq(&self, other: &Self) -> bool {
        self.spec == other.spec
    }
}

impl TryFrom<WaypointSpec> for WaypointPath {
    type Error = PathError;
    fn try_from(spec: WaypointSpec) -> Result<Self, PathError> {
        WaypointPath::new(spec)
    }
}

impl From<WaypointPath> for WaypointSpec {
    fn from(p: WaypointPath) -> Self {
        p.spec
    }
}

fn err<T>(msg: String) -> Result<T, PathError> {
    Err(PathError(format!("waypoints: {msg}")))
}

impl WaypointPath {
    /// Validate a spec and build its spline and arc-length table.
    pub fn new(spec: WaypointSpec) -> Result<Self, PathError> {
        let pts = &spec.points;
        let n = pts.len();
        if !(spec.v.is_finite() && spec.v > 0.0) {
            return err(format!("v must be finite and > 0 m/s, got {}", spec.v));
        }
        if n < 3 {
            return err(format!("need at least 3 points, got {n}"));
        }
        if let Some(i) = pts
            .iter()
            .position(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return err(format!("point {i} = {:?} is not finite", pts[i]));
        }
        let dist = |i: usize, j: usize| (pts[j][0] - pts[i][0]).hypot(pts[j][1] - pts[i][1]);
        if let Some(i) = (0..n - 1).find(|&i| dist(i, i + 1) < MIN_POINT_SPACING_M) {
            return err(format!(
                "points {i} and {} are identical ({:?}); consecutive points must differ",
                i + 1,
                pts[i]
            ));
        }
        if spec.closed {
            if dist(n - 1, 0) < MIN_POINT_SPACING_M {
                return err(format!(
                    "closed loop: the last point repeats the first ({:?}); leave it out, the \
                     loop closes by itself",
                    pts[0]
                ));
            }
            let distinct = (0..n)
                .filter(|&i| (0..i).all(|j| dist(i, j) >= MIN_POINT_SPACING_M))
                .take(3)
                .count();
            if distinct < 3 {
                return err("closed loop: need at least 3 distinct points".into());
            }
        }

        let segs = spline(pts, spec.closed);
        let mut subs = Vec::new();
        let mut point_s = Vec::with_capacity(n);
        let mut s = 0.0;
        let mut theta = segs[0].heading(0.0);
        for (j, seg) in segs.iter().enumerate() {
            point_s.push(s);
            let h = chord(pts, j);
            let j1 = (j + 1) % n;
            let mut m = 8;
            let rows = loop {
                match table(seg, j, h, m, s, theta) {
                    Ok(rows) => break rows,
                    Err(Refine::Cusp(min)) => {
                        return err(format!(
                            "the spline nearly stops between points {j} and {j1} (|dp/du| = \
                             {min:.2e}, a cusp): the points go back on themselves; spread or \
                             add points"
                        ))
                    }
                    Err(Refine::Finer) if m < MAX_SUBS_PER_SEGMENT => m *= 2,
                    Err(Refine::Finer) => {
                        return err(format!(
                            "the spline turns too sharply between points {j} and {j1} (nearly \
                             a cusp: the points double back); spread or add points"
                        ))
                    }
                }
            };
            let last = rows[rows.len() - 1];
            s = last.s1;
            theta = last.theta0 + wrap_angle(seg.heading(last.tau1) - last.theta0);
            subs.extend(rows);
        }
        if !spec.closed {
            point_s.push(s);
        }
        let turn_per_lap = if spec.closed {
            TAU * ((theta - subs[0].theta0) / TAU).round()
        } else {
            0.0
        };
        Ok(WaypointPath {
            spec,
            segs,
            subs,
            point_s,
            length: s,
            turn_per_lap,
        })
    }

    /// The spec it was built from.
    pub fn spec(&self) -> &WaypointSpec {
        &self.spec
    }

    /// Arc length of the spline [m] (one lap of a closed loop).
    pub fn length(&self) -> f64 {
        self.length
    }

    /// Arc length s [m] at which each listed point is reached (point i at path time
    /// s_i / v); a closed loop is back at point 0 at s = [`length`](Self::length).
    pub fn waypoint_s(&self) -> &[f64] {
        &self.point_s
    }

    /// Heading gained per lap of a closed loop [rad] (2π per counter-clockwise turn, −2π
    /// per clockwise one); 0 for an open path.
    pub fn turn_per_lap(&self) -> f64 {
        self.turn_per_lap
    }

    /// The point at path time t [s]; no allocation, O(log n).
    pub fn at(&self, t: f64) -> PathPoint {
        let v = self.spec.v;
        let s = v * t;
        let (x, y, theta, kappa, dkappa) = if self.spec.closed {
            let laps = (s / self.length).floor();
            let local = (s - laps * self.length).clamp(0.0, self.length);
            let (x, y, th, k, dk) = self.at_s(local);
            (x, y, th + laps * self.turn_per_lap, k, dk)
        } else if s < 0.0 || s > self.length {
            // The straight line of the end tangent (κ = 0 at a natural spline's ends).
            let end = if s < 0.0 { 0.0 } else { self.length };
            let (x0, y0, th, _, _) = self.at_s(end);
            let d = s - end;
            (x0 + d * th.cos(), y0 + d * th.sin(), th, 0.0, 0.0)
        } else {
            self.at_s(s)
        };
        PathPoint {
            x,
            y,
            theta,
            v,
            w: v * kappa,
            v_dot: 0.0,
            w_dot: v * v * dkappa,
        }
    }

    /// (x [m], y [m], θ [rad], κ [1/m], dκ/ds [1/m²]) at arc length s ∈ [0, length].
    fn at_s(&self, s: f64) -> (f64, f64, f64, f64, f64) {
        let k = self.subs.partition_point(|q| q.s0 <= s).saturating_sub(1);
        let q = self.subs[k];
        let seg = &self.segs[q.seg];
        // Newton on F(τ) = s0 + ∫_{τ0}^{τ} |p'| − s from the linear guess.
        let mut tau = if q.s1 > q.s0 {
            q.tau0 + (q.tau1 - q.tau0) * ((s - q.s0) / (q.s1 - q.s0)).clamp(0.0, 1.0)
        } else {
            q.tau0
        };
        let tol = 1e-14 * (1.0 + s.abs());
        for _ in 0..8 {
            let f = q.s0 + seg.arc(q.tau0, tau) - s;
            let next = (tau - f / seg.speed(tau)).clamp(q.tau0, q.tau1);
            let step = (next - tau).abs();
            tau = next;
            if step <= tol {
                break;
            }
        }
        let [x, y] = seg.pos(tau);
        let [d1, d2, d3] = seg.d123(tau);
        let g2 = d1[0] * d1[0] + d1[1] * d1[1];
        let g = g2.sqrt();
        let cross = d1[0] * d2[1] - d1[1] * d2[0];
        let kappa = cross / (g2 * g);
        let dkappa_du = ((d1[0] * d3[1] - d1[1] * d3[0]) * g2
            - 3.0 * cross * (d1[0] * d2[0] + d1[1] * d2[1]))
            / (g2 * g2 * g);
        let theta = q.theta0 + wrap_angle(d1[1].atan2(d1[0]) - q.theta0);
        (x, y, theta, kappa, dkappa_du / g)
    }
}

/// Chord length of segment j [m] (the last segment of a closed loop returns to point 0).
fn chord(pts: &[[f64; 2]], j: usize) -> f64 {
    let (a, b) = (pts[j], pts[(j + 1) % pts.len()]);
    (b[0] - a[0]).hypot(b[1] - a[1])
}

/// Why a segment's table was refused.
enum Refine {
    /// |dp/du| fell to this.
    Cusp(f64),
    /// More sub-intervals are needed.
    Finer,
}

/// The table rows of segment `seg` (index j, chord h) cut into m equal sub-intervals,
/// starting at arc length s and unwrapped heading θ.
fn table(
    seg: &Cubic,
    j: usize,
    h: f64,
    m: usize,
    mut s: f64,
    mut theta: f64,
) -> Result<Vec<Sub>, Refine> {
    let mut rows = Vec::with_capacity(m);
    for i in 0..m {
        let a = h * i as f64 / m as f64;
        let b = if i + 1 == m {
            h
        } else {
            h * (i + 1) as f64 / m as f64
        };
        let mid = 0.5 * (a + b);
        let min = [a, mid, b]
            .into_iter()
            .chain(GL_X.iter().map(|x| mid + 0.5 * (b - a) * x))
            .map(|t| seg.speed(t))
            .fold(f64::INFINITY, f64::min);
        // (NaN, from a degenerate segment, is refused too.)
        if min.is_nan() || min < MIN_PARAM_SPEED {
            return Err(Refine::Cusp(min));
        }
        let len = seg.arc(a, b);
        let halves = seg.arc(a, mid) + seg.arc(mid, b);
        let turn1 = wrap_angle(seg.heading(mid) - seg.heading(a)).abs();
        let turn2 = wrap_angle(seg.heading(b) - seg.heading(mid)).abs();
        if (len - halves).abs() > QUAD_TOL * (b - a) || turn1 + turn2 > MAX_SUB_TURN {
            return Err(Refine::Finer);
        }
        theta += wrap_angle(seg.heading(a) - theta);
        rows.push(Sub {
            s0: s,
            s1: s + len,
            seg: j,
            tau0: a,
            tau1: b,
            theta0: theta,
        });
        s += len;
    }
    Ok(rows)
}

/// The cubic segments through `pts` in chord-length parameter: natural end conditions for an
/// open path (n − 1 segments), periodic for a closed one (n segments).
fn spline(pts: &[[f64; 2]], closed: bool) -> Vec<Cubic> {
    let n = pts.len();
    let nseg = if closed { n } else { n - 1 };
    let h: Vec<f64> = (0..nseg).map(|j| chord(pts, j)).collect();
    let p = |i: usize, c: usize| pts[i % n][c];
    // Second derivatives M_i at the knots, per coordinate, from
    // h_{i−1} M_{i−1} + 2(h_{i−1} + h_i) M_i + h_i M_{i+1} = 6(Δ_i − Δ_{i−1}), Δ_i = slope of
    // segment i.
    let second = |c: usize| -> Vec<f64> {
        let slope = |j: usize| (p(j + 1, c) - p(j, c)) / h[j];
        if closed {
            let sub: Vec<f64> = (0..n).map(|i| h[(i + n - 1) % n]).collect();
            let diag: Vec<f64> = (0..n).map(|i| 2.0 * (h[(i + n - 1) % n] + h[i])).collect();
            let sup: Vec<f64> = h.clone();
            let rhs: Vec<f64> = (0..n)
                .map(|i| 6.0 * (slope(i) - slope((i + n - 1) % n)))
                .collect();
            solve_cyclic(&sub, &diag, &sup, &rhs)
        } else {
            // Interior unknowns M_1 … M_{n−2}; M_0 = M_{n−1} = 0.
            let k = n - 2;
            let sub: Vec<f64> = (0..k).map(|i| h[i]).collect();
            let diag: Vec<f64> = (0..k).map(|i| 2.0 * (h[i] + h[i + 1])).collect();
            let sup: Vec<f64> = (0..k).map(|i| h[i + 1]).collect();
            let rhs: Vec<f64> = (0..k).map(|i| 6.0 * (slope(i + 1) - slope(i))).collect();
            let mut m = vec![0.0];
            m.extend(solve_tridiagonal(&sub, &diag, &sup, &rhs));
            m.push(0.0);
            m
        }
    };
    let (mx, my) = (second(0), second(1));
    let coef = |j: usize, c: usize, m: &[f64]| -> [f64; 4] {
        let (m0, m1) = (m[j], m[(j + 1) % m.len()]);
        let (y0, y1, hj) = (p(j, c), p(j + 1, c), h[j]);
        [
            y0,
            (y1 - y0) / hj - hj * (2.0 * m0 + m1) / 6.0,
            0.5 * m0,
            (m1 - m0) / (6.0 * hj),
        ]
    };
    (0..nseg)
        .map(|j| Cubic {
            x: coef(j, 0, &mx),
            y: coef(j, 1, &my),
        })
        .collect()
}

/// Solve a tridiagonal system a_i x_{i−1} + b_i x_i + c_i x_{i+1} = r_i (a_0, c_{n−1} unused;
/// diagonally dominant, so no pivoting).
fn solve_tridiagonal(a: &[f64], b: &[f64], c: &[f64], r: &[f64]) -> Vec<f64> {
    let n = b.len();
    let mut cp = vec![0.0; n];
    let mut x = vec![0.0; n];
    let mut beta = b[0];
    x[0] = r[0] / beta;
    for i in 1..n {
        cp[i] = c[i - 1] / beta;
        beta = b[i] - a[i] * cp[i];
        x[i] = (r[i] - a[i] * x[i - 1]) / beta;
    }
    for i in (0..n - 1).rev() {
        x[i] -= cp[i + 1] * x[i + 1];
    }
    x
}

/// Solve a cyclic tridiagonal system (a_0 multiplies x_{n−1}, c_{n−1} multiplies x_0) by
/// Sherman–Morrison on the tridiagonal part (n ≥ 3).
fn solve_cyclic(a: &[f64], b: &[f64], c: &[f64], r: &[f64]) -> Vec<f64> {
    let n = b.len();
    let (alpha, beta) = (c[n - 1], a[0]);
    let gamma = -b[0];
    let mut bb = b.to_vec();
    bb[0] = b[0] - gamma;
    bb[n - 1] = b[n - 1] - alpha * beta / gamma;
    let x = solve_tridiagonal(a, &bb, c, r);
    let mut u = vec![0.0; n];
    u[0] = gamma;
    u[n - 1] = alpha;
    let z = solve_tridiagonal(a, &bb, c, &u);
    let fact = (x[0] + beta * x[n - 1] / gamma) / (1.0 + z[0] + beta * z[n - 1] / gamma);
    x.iter().zip(&z).map(|(xi, zi)| xi - fact * zi).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path(points: &[[f64; 2]], closed: bool) -> WaypointPath {
        WaypointPath::new(WaypointSpec {
            points: points.to_vec(),
            v: 1.0,
            closed,
        })
        .unwrap()
    }

    /// The table stays small, Newton lands on the requested arc length, and the cyclic solver
    /// gives a spline whose value, slope and second derivative match across every knot.
    #[test]
    fn table_newton_and_periodic_spline() {
        let pts = [
            [0.0, 0.0],
            [2.0, -0.3],
            [3.0, 0.8],
            [2.2, 1.9],
            [1.2, 1.2],
            [0.2, 1.9],
            [-0.8, 1.0],
        ];
        for closed in [false, true] {
            let p = path(&pts, closed);
            eprintln!(
                "closed {closed}: {} segments, {} table rows, length {} m",
                p.segs.len(),
                p.subs.len(),
                p.length
            );
            assert!(p.subs.len() <= 64 * p.segs.len());
            for k in 0..=1000 {
                let s = p.length * k as f64 / 1000.0;
                let i = p.subs.partition_point(|q| q.s0 <= s).saturating_sub(1);
                let q = p.subs[i];
                assert!(q.s0 <= s && s <= q.s1 + 1e-12);
            }
            for j in 0..p.segs.len() - usize::from(!closed) {
                let (a, b) = (&p.segs[j], &p.segs[(j + 1) % p.segs.len()]);
                let h = chord(&pts, j);
                let (ea, eb) = (a.d123(h), b.d123(0.0));
                let (pa, pb) = (a.pos(h), b.pos(0.0));
                for c in 0..2 {
                    assert!((pa[c] - pb[c]).abs() < 1e-12, "C0 at knot {}", j + 1);
                    assert!((ea[0][c] - eb[0][c]).abs() < 1e-12, "C1 at knot {}", j + 1);
                    assert!((ea[1][c] - eb[1][c]).abs() < 1e-12, "C2 at knot {}", j + 1);
                }
            }
        }
    }
}
