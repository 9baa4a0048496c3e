//! The lemniscate and waypoint paths: analytic derivatives against finite differences, the
//! lemniscate's closed forms, the spline's interpolation, constant speed and continuous
//! curvature, `[planner.path]` parsing as scenarios write it, and the errors of bad inputs.

use std::f64::consts::{FRAC_PI_2, PI, TAU};
use wmr_planner::path::{PathPoint, WaypointPath, WaypointSpec};
use wmr_planner::{Path, PlannerSpec, SpecError};

fn lemniscate(a: f64, omega: f64, rotation: f64) -> Path {
    Path::Lemniscate {
        cx: 0.4,
        cy: -0.7,
        a,
        omega,
        rotation,
    }
}

fn waypoints(points: &[[f64; 2]], v: f64, closed: bool) -> WaypointPath {
    WaypointPath::new(WaypointSpec {
        points: points.to_vec(),
        v,
        closed,
    })
    .expect("valid waypoints")
}

/// An open S-bend with uneven spacing.
const S_BEND: [[f64; 2]; 6] = [
    [0.0, 0.0],
    [1.0, 0.2],
    [1.6, 1.0],
    [2.0, 2.5],
    [3.5, 2.8],
    [4.0, 2.0],
];
/// A closed, non-convex loop (a bean shape) travelled counter-clockwise.
const BEAN: [[f64; 2]; 7] = [
    [0.0, 0.0],
    [2.0, -0.3],
    [3.0, 0.8],
    [2.2, 1.9],
    [1.2, 1.2],
    [0.2, 1.9],
    [-0.8, 1.0],
];

/// The unicycle's kinematics along `p` at each t: ẋ = v cos θ, ẏ = v sin θ, θ̇ = w (θ itself
/// differenced, no wrapping: it must be continuous), v̇ and ẇ the derivatives of v and w
/// (central differences with step h).
fn check_derivatives(p: &Path, ts: impl Iterator<Item = f64>, h: f64, tol: f64) -> usize {
    let mut n = 0;
    for t in ts {
        let (a, f, b) = (p.at(t), p.at(t + h), p.at(t - h));
        let d = |g: fn(&PathPoint) -> f64| (g(&f) - g(&b)) / (2.0 * h);
        let scale = 1.0 + a.v.abs() + a.w.abs();
        let checks = [
            ("ẋ", d(|q| q.x), a.v * a.theta.cos()),
            ("ẏ", d(|q| q.y), a.v * a.theta.sin()),
            ("θ̇", d(|q| q.theta), a.w),
            ("v̇", d(|q| q.v), a.v_dot),
            ("ẇ", d(|q| q.w), a.w_dot),
        ];
        for (name, fd, exact) in checks {
            assert!(
                (fd - exact).abs() < tol * scale,
                "{name} at t = {t}: finite difference {fd}, analytic {exact} ({p:?})"
            );
        }
        n += 1;
    }
    n
}

#[test]
fn lemniscate_derivatives_match_finite_differences() {
    for p in [
        lemniscate(1.0, 0.5, 0.0),
        lemniscate(2.5, 1.3, 0.7),
        lemniscate(0.8, -0.9, -2.0),
    ] {
        let n = check_derivatives(&p, (0..800).map(|k| 0.0173 * k as f64), 1e-5, 1e-6);
        assert_eq!(n, 800);
    }
}

#[test]
fn lemniscate_closed_forms() {
    let (a, om, rho) = (1.5, 0.6, 0.3);
    let p = lemniscate(a, om, rho);
    let (cx, cy) = (0.4, -0.7);
    // φ = 0: the right tip (a, 0) before rotation, heading up (π/2), v = aΩ, w = 3Ω.
    let q = p.at(0.0);
    assert!((q.x - (cx + a * rho.cos())).abs() < 1e-12);
    assert!((q.y - (cy + a * rho.sin())).abs() < 1e-12);
    assert!((q.theta - (rho + FRAC_PI_2)).abs() < 1e-12);
    assert!((q.v - a * om).abs() < 1e-12);
    assert!((q.w - 3.0 * om).abs() < 1e-12);
    assert!(q.v_dot.abs() < 1e-12 && q.w_dot.abs() < 1e-12);
    assert_eq!(p.initial(), q);
    // φ = π/2: the centre, heading down-left (5π/4), v = aΩ/√2, an inflection (w = 0).
    let q = p.at(FRAC_PI_2 / om);
    assert!((q.x - cx).abs() < 1e-12 && (q.y - cy).abs() < 1e-12);
    assert!((q.theta - (rho + 1.25 * PI)).abs() < 1e-12);
    assert!((q.v - a * om / 2f64.sqrt()).abs() < 1e-12);
    assert!(q.w.abs() < 1e-12);
    // φ = π: the left tip, heading up again.
    let q = p.at(PI / om);
    assert!((q.x - (cx - a * rho.cos())).abs() < 1e-12);
    assert!((q.y - (cy - a * rho.sin())).abs() < 1e-12);
    assert!((q.theta - (rho + FRAC_PI_2)).abs() < 1e-12);
    // Ω < 0: the same curve the other way, heading down at the right tip.
    let q = lemniscate(a, -om, rho).at(0.0);
    assert!((q.theta - (rho - FRAC_PI_2)).abs() < 1e-12);
    assert!((q.w + 3.0 * om).abs() < 1e-12);
    let q = lemniscate(a, -om, rho).at(FRAC_PI_2 / om);
    assert!((q.x - cx).abs() < 1e-12 && (q.y - cy).abs() < 1e-12);
    assert!((q.theta - (rho - 1.25 * PI)).abs() < 1e-12, "up-left");
    // Everywhere: v = a|Ω|/√(1 + sin²φ), w = 3Ω cos φ/(1 + sin²φ) and their derivatives, and
    // the implicit equation (x² + y²)² = a²(x² − y²) in the curve's frame.
    for om in [0.6, -0.45] {
        let p = lemniscate(a, om, rho);
        for k in 0..1000 {
            let t = 0.0291 * k as f64;
            let q = p.at(t);
            let (s, c) = (om * t).sin_cos();
            let d = 1.0 + s * s;
            assert!((q.v - a * om.abs() / d.sqrt()).abs() < 1e-12);
            assert!((q.w - 3.0 * om * c / d).abs() < 1e-12);
            assert!((q.v_dot + a * om.abs() * om * s * c / d.powf(1.5)).abs() < 1e-12);
            assert!((q.w_dot + 3.0 * om * om * s * (3.0 - s * s) / (d * d)).abs() < 1e-12);
            let (dx, dy) = (q.x - cx, q.y - cy);
            let (lx, ly) = (
                rho.cos() * dx + rho.sin() * dy,
                -rho.sin() * dx + rho.cos() * dy,
            );
            let r2 = lx * lx + ly * ly;
            assert!((r2 * r2 - a * a * (lx * lx - ly * ly)).abs() < 1e-12);
        }
    }
}

#[test]
fn lemniscate_speed_never_reaches_zero_and_heading_stays_continuous() {
    let (a, om) = (1.0, 0.7);
    let p = lemniscate(a, om, 0.0);
    let period = TAU / om;
    let mut min_v = f64::INFINITY;
    for k in 0..=100_000 {
        min_v = min_v.min(p.at(period * k as f64 / 100_000.0).v);
    }
    assert!(
        min_v >= a * om / 2f64.sqrt() * (1.0 - 1e-12),
        "min v {min_v}"
    );
    assert!(
        (min_v - a * om / 2f64.sqrt()).abs() < 1e-9,
        "reached at the centre"
    );
    // Over ~10⁵ s (≈ 11 000 laps) θ stays continuous (steps bounded by max|w| dt) and
    // periodic, in [−π/4, 5π/4].
    let dt = 1e-3;
    let w_max = 3.0 * om;
    for start in [0.0, 1e5] {
        let mut prev = p.at(start);
        for k in 1..=(2.0 * period / dt) as usize {
            let t = start + k as f64 * dt;
            let q = p.at(t);
            assert!(
                (q.theta - prev.theta).abs() <= 1.01 * w_max * dt,
                "θ jumps at t = {t}"
            );
            assert!(q.theta >= -PI / 4.0 - 1e-9 && q.theta <= 1.25 * PI + 1e-9);
            prev = q;
        }
    }
    let t = 1e5;
    let laps = (t / period).round();
    assert!((p.at(t).theta - p.at(t - laps * period).theta).abs() < 1e-8);
}

#[test]
fn waypoint_derivatives_match_finite_differences_between_points() {
    for (pts, closed, v) in [
        (&S_BEND[..], false, 0.6),
        (&BEAN[..], true, 0.8),
        (&[[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]][..], false, 1.0),
        (&[[0.0, 0.0], [1.0, 0.0], [0.5, 0.9]][..], true, 0.3),
    ] {
        let wp = waypoints(pts, v, closed);
        let knots: Vec<f64> = wp.waypoint_s().iter().map(|s| s / v).collect();
        let lap = wp.length() / v;
        let h = 1e-5;
        // ẇ jumps at the points (a cubic spline's third derivative does): skip samples within
        // 2h of one.
        let near_knot = |t: f64| {
            let local = if closed { t.rem_euclid(lap) } else { t };
            knots
                .iter()
                .chain(std::iter::once(&lap))
                .any(|k| (local - k).abs() < 2.0 * h)
        };
        let span = if closed { 2.5 * lap } else { lap };
        let ts = (0..2000)
            .map(|k| span * (k as f64 + 0.5) / 2000.0)
            .filter(|&t| !near_knot(t));
        let n = check_derivatives(&Path::Waypoints(wp), ts, h, 1e-5);
        assert!(n > 1900, "{n} samples");
    }
}

#[test]
fn the_spline_passes_through_every_waypoint() {
    for (pts, closed) in [(&S_BEND[..], false), (&BEAN[..], true)] {
        let v = 0.7;
        let wp = waypoints(pts, v, closed);
        assert_eq!(wp.waypoint_s().len(), pts.len());
        for (i, s) in wp.waypoint_s().iter().enumerate() {
            let q = wp.at(s / v);
            let want = pts[i % pts.len()];
            let err = (q.x - want[0]).hypot(q.y - want[1]);
            assert!(err < 1e-9, "point {i}: off by {err} m");
        }
        // A closed loop is back at its first point after each lap.
        if closed {
            for lap in 1..4 {
                let q = wp.at(lap as f64 * wp.length() / v);
                assert!((q.x - pts[0][0]).hypot(q.y - pts[0][1]) < 1e-9);
            }
        }
        // The arc length exceeds the polygon's and is at most a few per cent more.
        let n = pts.len();
        let polygon: f64 = (0..n - usize::from(!closed))
            .map(|i| {
                let (a, b) = (pts[i], pts[(i + 1) % n]);
                (b[0] - a[0]).hypot(b[1] - a[1])
            })
            .sum();
        assert!(wp.length() > polygon && wp.length() < 1.1 * polygon);
    }
}

#[test]
fn the_spline_is_travelled_at_constant_speed_with_continuous_curvature() {
    for (pts, closed) in [(&S_BEND[..], false), (&BEAN[..], true)] {
        let v = 0.9;
        let wp = waypoints(pts, v, closed);
        let lap = wp.length() / v;
        let span = if closed { 3.0 * lap } else { lap };
        let dt = 1e-3;
        let steps = (span / dt) as usize;
        let samples: Vec<PathPoint> = (0..=steps).map(|k| wp.at(k as f64 * dt)).collect();
        let w_dot_max = samples.iter().map(|q| q.w_dot.abs()).fold(0.0, f64::max);
        let w_max = samples.iter().map(|q| q.w.abs()).fold(0.0, f64::max);
        for (k, q) in samples.iter().enumerate() {
            assert_eq!(q.v, v);
            assert_eq!(q.v_dot, 0.0);
            // Speed from the positions: |p(t + h) − p(t − h)| / 2h.
            let (t, h) = (k as f64 * dt, 1e-5);
            let (f, b) = (wp.at(t + h), wp.at(t - h));
            let speed = (f.x - b.x).hypot(f.y - b.y) / (2.0 * h);
            assert!((speed - v).abs() < 1e-6, "speed {speed} at t = {t}");
        }
        for pair in samples.windows(2) {
            let (a, b) = (&pair[0], &pair[1]);
            // κ = w/v changes by at most max|dκ/ds| per ds: no jump, at the points or at a
            // closed loop's seam.
            assert!(
                (b.w - a.w).abs() <= 1.05 * w_dot_max * dt + 1e-12,
                "w jumps from {} to {}",
                a.w,
                b.w
            );
            assert!((b.theta - a.theta).abs() <= 1.05 * w_max * dt + 1e-12);
        }
        if closed {
            // Counter-clockwise: one turn per lap, θ continuing across the seam.
            assert!((wp.turn_per_lap() - TAU).abs() < 1e-12);
            let (a, b) = (wp.at(lap - 1e-9), wp.at(lap + 1e-9));
            assert!((a.theta - b.theta).abs() < 1e-6 && (a.w - b.w).abs() < 1e-6);
            assert!((wp.at(2.0 * lap).theta - wp.at(0.0).theta - 2.0 * TAU).abs() < 1e-9);
        }
    }
}

#[test]
fn an_open_spline_continues_straight_past_its_ends() {
    let v = 0.5;
    let wp = waypoints(&S_BEND, v, false);
    let end_t = wp.length() / v;
    let end = wp.at(end_t);
    assert!(end.w.abs() < 1e-12, "natural spline: κ = 0 at the end");
    for dt in [0.5, 3.0] {
        let q = wp.at(end_t + dt);
        assert!((q.x - (end.x + v * dt * end.theta.cos())).abs() < 1e-12);
        assert!((q.y - (end.y + v * dt * end.theta.sin())).abs() < 1e-12);
        assert_eq!((q.theta, q.v, q.w, q.w_dot), (end.theta, v, 0.0, 0.0));
    }
    let start = wp.at(0.0);
    assert!(start.w.abs() < 1e-12);
    let q = wp.at(-1.0);
    assert!((q.x - (start.x - v * start.theta.cos())).abs() < 1e-12);
}

/// A scenario document like `sim-plant/scenarios/*.toml`, with `path` as its
/// `[planner.path]` table.
fn scenario(path: &str) -> Result<PlannerSpec, SpecError> {
    let text = format!(
        "name = \"test\"\n\n[plant]\nduration_s = 20.0\ndt_s = 0.001\n\n[plant.initial]\n\
         x = 0.0\ny = 0.0\ntheta = 0.0\nv = 0.0\nw = 0.0\n\n[planner.path]\n{path}\n\n\
         [controller.traction]\nenabled = false\n"
    );
    let doc: toml::Table = toml::from_str(&text).expect("TOML");
    PlannerSpec::from_scenario(&doc)
}

#[test]
fn both_kinds_parse_from_a_scenario_planner_path_table() {
    let spec = scenario(
        "kind = \"lemniscate\"\ncx = 1.0\ncy = -0.5\na = 1.5\nomega = 0.4\nrotation = 0.25",
    )
    .unwrap();
    assert_eq!(
        spec.path,
        Path::Lemniscate {
            cx: 1.0,
            cy: -0.5,
            a: 1.5,
            omega: 0.4,
            rotation: 0.25
        }
    );
    assert_eq!(spec.period_s, 0.001, "grid = plant period");
    // rotation defaults to 0.
    let spec = scenario("kind = \"lemniscate\"\ncx = 0.0\ncy = 0.0\na = 1\nomega = 0.5").unwrap();
    assert!(matches!(spec.path, Path::Lemniscate { rotation, .. } if rotation == 0.0));

    // Integers and floats mixed, as people write them; closed defaults to false.
    let spec =
        scenario("kind = \"waypoints\"\npoints = [[0, 0], [1.0, 0.5], [2, 0], [3.0, 1]]\nv = 0.5")
            .unwrap();
    let Path::Waypoints(wp) = &spec.path else {
        panic!("{:?}", spec.path)
    };
    assert_eq!(
        wp.spec(),
        &WaypointSpec {
            points: vec![[0.0, 0.0], [1.0, 0.5], [2.0, 0.0], [3.0, 1.0]],
            v: 0.5,
            closed: false
        }
    );
    let spec = scenario(
        "kind = \"waypoints\"\nclosed = true\nv = 0.4\npoints = [\n  [0.0, 0.0],\n  [2.0, 0.0],\n  \
         [2.0, 1.0],\n  [0.0, 1.0],\n]",
    )
    .unwrap();
    let Path::Waypoints(wp) = &spec.path else {
        panic!()
    };
    assert!(wp.spec().closed);
    // Serialises back to its keys (not its tables) and parses to the same path.
    let text = toml::to_string(&spec.path).unwrap();
    assert!(text.contains("kind = \"waypoints\"") && text.contains("closed = true"));
    let back: Path = toml::from_str(&text).unwrap();
    assert_eq!(back, spec.path);
    assert_eq!(back.at(3.7), spec.path.at(3.7), "bit-identical rebuild");
}

fn error_of(path: &str) -> String {
    match scenario(path) {
        Ok(s) => panic!("accepted {path:?}: {:?}", s.path),
        Err(e) => e.to_string(),
    }
}

#[test]
fn invalid_paths_are_refused_with_the_reason() {
    let lem = |rest: &str| format!("kind = \"lemniscate\"\ncx = 0.0\ncy = 0.0\n{rest}");
    for (path, want) in [
        (lem("a = 0.0\nomega = 1.0"), "a must be > 0"),
        (lem("a = -1.0\nomega = 1.0"), "a must be > 0"),
        (lem("a = 1.0\nomega = 0.0"), "omega must be ≠ 0"),
        (lem("a = nan\nomega = 1.0"), "a must be finite"),
        (lem("a = 1.0\nomega = inf"), "omega must be finite"),
        (
            lem("a = 1.0\nomega = 1.0\nrotation = nan"),
            "rotation must be finite",
        ),
        (
            lem("a = 1.0\nomega = 1.0\namplitude = 1.0"),
            "unknown field",
        ),
        (lem("omega = 1.0"), "missing field `a`"),
    ] {
        let e = error_of(&path);
        assert!(e.contains(want), "{path:?}: {e}");
    }
    let wp = |rest: &str| format!("kind = \"waypoints\"\n{rest}");
    for (path, want) in [
        (
            wp("points = [[0, 0], [1, 0]]\nv = 1.0"),
            "at least 3 points, got 2",
        ),
        (wp("points = []\nv = 1.0"), "at least 3 points, got 0"),
        (
            wp("points = [[0, 0], [1, 0], [1, 0], [2, 1]]\nv = 1.0"),
            "points 1 and 2 are identical",
        ),
        (
            wp("points = [[0, 0], [1, 0], [nan, 1]]\nv = 1.0"),
            "point 2 = [NaN, 1.0] is not finite",
        ),
        (
            wp("points = [[0, 0], [1, 0], [inf, 1]]\nv = 1.0"),
            "is not finite",
        ),
        (
            wp("points = [[0, 0], [1, 0], [1, 1]]\nv = 0.0"),
            "v must be finite and > 0",
        ),
        (
            wp("points = [[0, 0], [1, 0], [1, 1]]\nv = -0.5"),
            "v must be finite and > 0",
        ),
        (
            wp("points = [[0, 0], [1, 0], [1, 1], [0, 0]]\nv = 1.0\nclosed = true"),
            "the last point repeats the first",
        ),
        (
            wp("points = [[0, 0], [1, 0], [0, 0], [1, 0]]\nv = 1.0\nclosed = true"),
            "at least 3 distinct points",
        ),
        (
            wp("points = [[0, 0], [1, 0], [0, 0]]\nv = 1.0"),
            "nearly stops between points",
        ),
        (
            wp("points = [[0, 0], [1, 0], [1, 1]]\nv = 1.0\nspeed = 2.0"),
            "unknown field",
        ),
        (wp("points = [[0, 0], [1, 0], [1, 1]]"), "missing field `v`"),
        (
            wp("points = [[0, 0, 0], [1, 0, 0], [1, 1, 0]]\nv = 1.0"),
            "invalid length",
        ),
    ] {
        let e = error_of(&path);
        assert!(e.contains(want), "{path:?}: {e}");
        assert!(!e.contains('\n') || e.len() < 400, "short message: {e}");
    }
    // The same errors straight from the constructor.
    let e = WaypointPath::new(WaypointSpec {
        points: vec![[0.0, 0.0], [1.0, 0.0]],
        v: 1.0,
        closed: false,
    })
    .unwrap_err();
    assert_eq!(e.to_string(), "waypoints: need at least 3 points, got 2");
    let e = PlannerSpec {
        path: lemniscate(0.0, 1.0, 0.0),
        ..PlannerSpec::default()
    }
    .validate()
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "invalid planner: path: lemniscate: a must be > 0 m"
    );
}

#[test]
fn initial_points_for_plant_initial() {
    // What a scenario author copies into [plant.initial] (run with --nocapture to see them).
    let paths = [
        ("lemniscate a = 1.5, omega = 0.4", lemniscate(1.5, 0.4, 0.0)),
        (
            "waypoints S-bend, v = 0.5",
            Path::Waypoints(waypoints(&S_BEND, 0.5, false)),
        ),
        (
            "waypoints bean loop, v = 0.5",
            Path::Waypoints(waypoints(&BEAN, 0.5, true)),
        ),
    ];
    for (name, p) in paths {
        let q = p.initial();
        assert_eq!(q, p.at(0.0));
        let table = q.plant_initial_toml();
        println!("# {name}\n{table}");
        let doc: toml::Table = toml::from_str(&table).unwrap();
        let init = &doc["plant"]["initial"];
        for (key, want) in [
            ("x", q.x),
            ("y", q.y),
            ("theta", q.theta),
            ("v", q.v),
            ("w", q.w),
        ] {
            assert_eq!(init[key].as_float(), Some(want), "{key} round-trips");
        }
    }
}

/// Every example in `docs/paths.md` parses as a scenario, and its `[plant.initial]` is the
/// path's point at t = 0.
#[test]
fn the_examples_in_docs_paths_md_are_right() {
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/paths.md");
    let text = std::fs::read_to_string(&file).expect("docs/paths.md");
    let blocks: Vec<&str> = text
        .split("```toml\n")
        .skip(1)
        .map(|b| b.split("```").next().unwrap())
        .collect();
    let mut kinds = Vec::new();
    for block in &blocks {
        let doc: toml::Table = toml::from_str(block).unwrap_or_else(|e| panic!("{e}\n{block}"));
        let spec = PlannerSpec::from_scenario(&doc).unwrap_or_else(|e| panic!("{e}\n{block}"));
        let q = spec.path.initial();
        let init = &doc["plant"]["initial"];
        for (key, want) in [
            ("x", q.x),
            ("y", q.y),
            ("theta", q.theta),
            ("v", q.v),
            ("w", q.w),
        ] {
            let got = init[key].as_float().unwrap();
            assert!(
                (got - want).abs() < 1e-12,
                "{key}: {got} vs {want}\n{block}"
            );
        }
        kinds.push(doc["planner"]["path"]["kind"].as_str().unwrap().to_string());
    }
    for kind in ["arc", "line", "figure-eight", "lemniscate", "waypoints"] {
        assert!(kinds.iter().any(|k| k == kind), "no {kind} example");
    }
}
