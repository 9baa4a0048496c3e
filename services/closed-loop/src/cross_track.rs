//! Cross-track distance: how far the robot is from the reference *path* (not from the
//! reference point of the same instant), as the nearest distance to the polyline of the
//! reference points within a window of indices.
//!
//! Brute force is one point-to-segment distance per segment of the window: with the
//! evaluator's 4 000-point window at 1 kHz that is 80 M distances for a 20 s run, which was
//! 94 % of a `wmr-eval` run's time (profiled with `perf`). [`Polyline::nearest`] skips what
//! cannot be nearer: a segment j after segment i is at least d_i − (s_{j+1} − s_i) away
//! (triangle inequality along the path, s the arc length), so while that bound is above the
//! best distance so far, segment j is not looked at. Near the robot nothing is skipped; the
//! far parts of the window are crossed in a few jumps. The result equals brute force up to
//! rounding (a test checks it to 1e-12 m).

/// A polyline with its cumulative arc length.
#[derive(Clone, Debug, Default)]
pub struct Polyline {
    xy: Vec<[f64; 2]>,
    /// Arc length from the first point to point i [m].
    s: Vec<f64>,
}

impl Polyline {
    /// The polyline through `points` [m].
    pub fn new(points: impl IntoIterator<Item = [f64; 2]>) -> Self {
        let xy: Vec<[f64; 2]> = points.into_iter().collect();
        let mut s = Vec::with_capacity(xy.len());
        let mut acc = 0.0;
        for (i, p) in xy.iter().enumerate() {
            if i > 0 {
                let q = xy[i - 1];
                acc += ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
            }
            s.push(acc);
        }
        Polyline { xy, s }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.xy.len()
    }

    /// No point.
    pub fn is_empty(&self) -> bool {
        self.xy.is_empty()
    }

    /// Distance from `p` to point `i` [m].
    pub fn point_distance(&self, i: usize, p: [f64; 2]) -> f64 {
        let a = self.xy[i];
        ((a[0] - p[0]).powi(2) + (a[1] - p[1]).powi(2)).sqrt()
    }

    /// Distance from `p` to the segment between points `i` and `i + 1` [m].
    pub fn segment_distance(&self, i: usize, p: [f64; 2]) -> f64 {
        let (a, b) = (self.xy[i], self.xy[i + 1]);
        let (ux, uy) = (b[0] - a[0], b[1] - a[1]);
        let len2 = ux * ux + uy * uy;
        if len2 <= 0.0 {
            return self.point_distance(i, p);
        }
        let f = (((p[0] - a[0]) * ux + (p[1] - a[1]) * uy) / len2).clamp(0.0, 1.0);
        ((a[0] + f * ux - p[0]).powi(2) + (a[1] + f * uy - p[1]).powi(2)).sqrt()
    }

    /// The smallest of `start` [m] and the distances from `p` to the segments `i` for
    /// `segments.start ≤ i < segments.end` (each between points i and i + 1; `end` at most
    /// `len() − 1`).
    pub fn nearest(&self, p: [f64; 2], segments: std::ops::Range<usize>, start: f64) -> f64 {
        let mut best = start;
        let mut i = segments.start;
        let end = segments.end.min(self.xy.len().saturating_sub(1));
        while i < end {
            let d = self.segment_distance(i, p);
            best = best.min(d);
            // Segments j > i with s_{j+1} ≤ s_i + (d − best) cannot be nearer than `best`;
            // the margin is shrunk by a relative 1e-9 so that rounding never skips one that
            // is.
            let reach = self.s[i] + (d - best) * (1.0 - 1e-9);
            // First j > i whose far end lies beyond the reach (j + 1 in i + 2 ..= end).
            let ends = &self.s[i + 2..=end];
            i += 1 + ends.partition_point(|&sj1| sj1 <= reach);
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute(l: &Polyline, p: [f64; 2], r: std::ops::Range<usize>, start: f64) -> f64 {
        r.map(|i| l.segment_distance(i, p)).fold(start, f64::min)
    }

    /// A small deterministic generator (no dependency for a test).
    fn lcg(state: &mut u64) -> f64 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    #[test]
    fn equals_brute_force_on_circles_lines_stops_and_noise() {
        let mut seed = 7u64;
        // A circle lap and a bit (points 1 mm apart), a pause (repeated points), a straight
        // line back through the middle, and a noisy scribble.
        let mut pts = vec![];
        for k in 0..7000 {
            let a = k as f64 * 1e-3;
            pts.push([a.cos(), a.sin()]);
        }
        let last = *pts.last().unwrap();
        pts.extend(std::iter::repeat_n(last, 300));
        for k in 0..2000 {
            pts.push([last[0] - k as f64 * 1e-3, last[1]]);
        }
        for _ in 0..1000 {
            let q = *pts.last().unwrap();
            pts.push([
                q[0] + 0.01 * (lcg(&mut seed) - 0.5),
                q[1] + 0.01 * (lcg(&mut seed) - 0.5),
            ]);
        }
        let l = Polyline::new(pts);
        let n = l.len();
        for _ in 0..400 {
            let k = (lcg(&mut seed) * n as f64) as usize % n;
            let r = k.saturating_sub(3000)..(k + 1000).min(n - 1);
            for spread in [0.0, 1e-4, 0.05, 1.5] {
                let p = [
                    l.xy[k][0] + spread * (lcg(&mut seed) - 0.5),
                    l.xy[k][1] + spread * (lcg(&mut seed) - 0.5),
                ];
                let start = l.point_distance(k, p);
                let fast = l.nearest(p, r.clone(), start);
                let slow = brute(&l, p, r.clone(), start);
                assert!((fast - slow).abs() <= 1e-12, "k {k}: {fast} vs {slow}");
            }
        }
    }

    #[test]
    fn empty_and_single_point_windows() {
        let l = Polyline::new([[0.0, 0.0], [1.0, 0.0]]);
        assert_eq!(l.nearest([0.5, 2.0], 0..0, 9.0), 9.0);
        assert_eq!(l.nearest([0.5, 2.0], 0..1, 9.0), 2.0);
        assert_eq!(
            l.nearest([0.5, 2.0], 0..5, 9.0),
            2.0,
            "end clamped to len − 1"
        );
        assert_eq!(Polyline::new([]).nearest([0.0, 0.0], 0..3, 1.0), 1.0);
    }
}
