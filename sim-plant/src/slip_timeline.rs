//! The slip schedule indexed by time, for the simulation's per-period lookup.
//!
//! [`SlipSchedule::at`] scans every segment of a wheel: fine for the paper's two segments,
//! linear in the segment count for a generated schedule of hundreds of patches, and called
//! every period. [`SlipTimeline`] cuts the time axis at every segment boundary once; between
//! two boundaries the set of covering segments is fixed, so a lookup is a binary search for
//! the interval and a sum over the segments covering it only, in the schedule's order, so the
//! result is bit-identical to the scan (a test checks it).

use crate::spec::{SlipSchedule, SlipSegment};

/// One wheel's segments, by interval between consecutive boundaries.
#[derive(Clone, Debug, Default)]
struct WheelTimeline {
    /// Every segment boundary (from_s, to_s), sorted, without repeats [s].
    bounds: Vec<f64>,
    /// Interval k (bounds[k] ≤ t < bounds[k + 1]) is covered by
    /// `segments[first[k]..first[k + 1]]`.
    first: Vec<usize>,
    /// The covering segments of each interval in turn, each interval's in schedule order.
    segments: Vec<SlipSegment>,
}

impl WheelTimeline {
    fn new(segs: &[SlipSegment]) -> Self {
        let mut bounds: Vec<f64> = segs.iter().flat_map(|s| [s.from_s, s.to_s]).collect();
        bounds.sort_by(f64::total_cmp);
        bounds.dedup();
        let mut first = Vec::with_capacity(bounds.len());
        let mut segments = vec![];
        for w in bounds.windows(2) {
            first.push(segments.len());
            // Boundaries are all from_s/to_s: a segment covers the whole interval or none of it.
            segments.extend(segs.iter().filter(|s| s.from_s <= w[0] && s.to_s >= w[1]));
        }
        first.push(segments.len());
        WheelTimeline {
            bounds,
            first,
            segments,
        }
    }

    fn at(&self, t: f64) -> f64 {
        // Interval k with bounds[k] ≤ t < bounds[k + 1]; before the first or from the last
        // boundary on no segment covers t.
        let k = self.bounds.partition_point(|&b| b <= t);
        if k == 0 || k >= self.bounds.len() {
            return 0.0;
        }
        let mut i = 0.0;
        for s in &self.segments[self.first[k - 1]..self.first[k]] {
            i += s.at(t);
        }
        i.clamp(0.0, 0.95)
    }
}

/// Both wheels' slip schedules, indexed by time.
#[derive(Clone, Debug, Default)]
pub struct SlipTimeline {
    left: WheelTimeline,
    right: WheelTimeline,
}

impl SlipTimeline {
    /// The timeline of a (validated) schedule.
    pub fn new(schedule: &SlipSchedule) -> Self {
        SlipTimeline {
            left: WheelTimeline::new(&schedule.left),
            right: WheelTimeline::new(&schedule.right),
        }
    }

    /// [i_l, i_r] at t [s], equal to [`SlipSchedule::at`] bit for bit.
    pub fn at(&self, t: f64) -> [f64; 2] {
        [self.left.at(t), self.right.at(t)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seg(from_s: f64, to_s: f64, value: f64) -> SlipSegment {
        SlipSegment {
            from_s,
            to_s,
            value,
            to_value: None,
            sine_amplitude: None,
            sine_period_s: None,
        }
    }

    #[test]
    fn equals_the_scan_bit_for_bit_on_overlapping_ramps_and_sines() {
        // Unsorted, overlapping (so sums and the clamp matter), ramps and sinusoids, shared
        // boundaries, and 300 short patches.
        let mut left = vec![
            seg(6.0, 14.0, 0.3),
            SlipSegment {
                to_value: Some(0.6),
                ..seg(2.0, 9.0, 0.1)
            },
            SlipSegment {
                sine_amplitude: Some(0.2),
                sine_period_s: Some(0.7),
                ..seg(8.0, 20.0, 0.2)
            },
            seg(14.0, 15.0, 0.9),
        ];
        for k in 0..300 {
            let a = 0.5 + k as f64 * 0.061;
            left.push(seg(
                a,
                a + 0.04 + 0.01 * (k % 5) as f64,
                0.05 * (k % 7) as f64,
            ));
        }
        let schedule = SlipSchedule {
            left,
            right: vec![seg(4.0, 12.0, 0.2)],
        };
        let timeline = SlipTimeline::new(&schedule);
        for n in 0..=25_000 {
            let t = n as f64 * 1e-3 - 1.0;
            let (a, b) = (timeline.at(t), schedule.at(t));
            assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits), "t = {t}");
        }
        for t in [2.0, 6.0, 14.0, 15.0, 20.0, 0.5, 4.0, 12.0] {
            assert_eq!(timeline.at(t), schedule.at(t), "at the boundary {t}");
        }
    }

    #[test]
    fn an_empty_schedule_is_no_slip() {
        let t = SlipTimeline::new(&SlipSchedule::default());
        assert_eq!(t.at(3.0), [0.0, 0.0]);
    }
}
