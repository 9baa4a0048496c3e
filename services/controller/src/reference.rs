//! The reference the controller tracks, held between planner updates.
//!
//! A planner may publish at a lower rate than the control loop, or stop. Within the staleness
//! time the newest reference is predicted forward along its arc (constant v_r, w_r); past it,
//! the reference speeds are ramped linearly to zero over the ramp time and the pose follows the
//! same arc, so the robot comes to a smooth stop on the path instead of chasing an
//! extrapolation forever. Times are on the sensor (plant) clock.

use wmr_protocol::ReferenceSample;

/// Newest accepted reference and the rules for using it later.
#[derive(Debug, Clone, Copy)]
pub struct ReferenceHold {
    latest: Option<ReferenceSample>,
    /// Age after which the reference counts as stale [ns].
    stale_ns: u64,
    /// Duration of the speed ramp-down after it went stale [ns].
    ramp_ns: u64,
}

/// The reference to use at one sensor sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldReference {
    /// Reference, predicted to the sample time.
    pub reference: ReferenceSample,
    /// Whether the newest reference is older than the staleness time.
    pub stale: bool,
}

impl ReferenceHold {
    /// A hold with no reference yet.
    pub fn new(stale_s: f64, ramp_s: f64) -> Self {
        ReferenceHold {
            latest: None,
            stale_ns: (stale_s * 1e9) as u64,
            ramp_ns: (ramp_s * 1e9).max(1.0) as u64,
        }
    }

    /// Stores a newly accepted reference.
    pub fn update(&mut self, r: ReferenceSample) {
        self.latest = Some(r);
    }

    /// Forgets the reference (e.g. after a watchdog trip).
    pub fn clear(&mut self) {
        self.latest = None;
    }

    /// Whether any reference has been received.
    pub fn has_reference(&self) -> bool {
        self.latest.is_some()
    }

    /// The reference to track at sensor time `t_ns`.
    pub fn at(&self, t_ns: u64) -> Option<HeldReference> {
        let r = self.latest?;
        if t_ns <= r.t_ns {
            return Some(HeldReference {
                reference: r,
                stale: false,
            });
        }
        let age = t_ns - r.t_ns;
        let stale = age > self.stale_ns;
        // Effective time along the arc: 1 per second up to the staleness time, then the
        // integral of the linear ramp k(u) = 1 − u/ramp.
        let fresh_s = age.min(self.stale_ns) as f64 * 1e-9;
        let u = (age.saturating_sub(self.stale_ns)).min(self.ramp_ns) as f64 * 1e-9;
        let ramp_s = self.ramp_ns as f64 * 1e-9;
        let tau = fresh_s + u - u * u / (2.0 * ramp_s);
        let k = 1.0 - u / ramp_s;
        let (dx, dy, dtheta) = arc(r.v_r, r.w_r, r.theta_r, tau);
        let ramping = stale && k > 0.0;
        Some(HeldReference {
            reference: ReferenceSample {
                seq: r.seq,
                t_ns,
                x_r: r.x_r + dx,
                y_r: r.y_r + dy,
                theta_r: r.theta_r + dtheta,
                v_r: r.v_r * k,
                w_r: r.w_r * k,
                v_r_dot: if ramping { -r.v_r / ramp_s } else { 0.0 },
                w_r_dot: if ramping { -r.w_r / ramp_s } else { 0.0 },
            },
            stale,
        })
    }
}

/// Displacement along a unicycle arc of speed `v`, turn rate `w` from heading `theta` for
/// time `tau`: exact for constant speeds.
fn arc(v: f64, w: f64, theta: f64, tau: f64) -> (f64, f64, f64) {
    let dtheta = w * tau;
    if dtheta.abs() < 1e-9 {
        let d = v * tau;
        (d * theta.cos(), d * theta.sin(), dtheta)
    } else {
        let radius = v / w;
        (
            radius * ((theta + dtheta).sin() - theta.sin()),
            -radius * ((theta + dtheta).cos() - theta.cos()),
            dtheta,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle_ref() -> ReferenceSample {
        ReferenceSample {
            seq: 1,
            t_ns: 1_000_000_000,
            x_r: 1.0,
            y_r: 0.0,
            theta_r: std::f64::consts::FRAC_PI_2,
            v_r: 1.0,
            w_r: 1.0,
            ..Default::default()
        }
    }

    #[test]
    fn a_fresh_reference_is_used_unchanged() {
        let mut h = ReferenceHold::new(0.1, 0.5);
        assert!(h.at(0).is_none());
        h.update(circle_ref());
        let r = h.at(1_000_000_000).unwrap();
        assert_eq!(r.reference, circle_ref());
        assert!(!r.stale);
    }

    #[test]
    fn within_the_staleness_time_the_reference_follows_its_arc() {
        let mut h = ReferenceHold::new(0.1, 0.5);
        h.update(circle_ref());
        // 50 ms later on the unit circle: (cos 0.05, sin 0.05).
        let r = h.at(1_050_000_000).unwrap();
        assert!(!r.stale);
        assert!((r.reference.x_r - 0.05f64.cos()).abs() < 1e-12);
        assert!((r.reference.y_r - 0.05f64.sin()).abs() < 1e-12);
        assert_eq!(r.reference.v_r, 1.0);
    }

    #[test]
    fn a_stale_reference_ramps_to_a_stop_and_stays_there() {
        let mut h = ReferenceHold::new(0.1, 0.5);
        h.update(circle_ref());
        let mid = h.at(1_000_000_000 + 350_000_000).unwrap();
        assert!(mid.stale);
        assert!((mid.reference.v_r - 0.5).abs() < 1e-9);
        assert!(mid.reference.v_r_dot < 0.0);
        let end = h.at(1_000_000_000 + 600_000_000).unwrap();
        let later = h.at(1_000_000_000 + 9_000_000_000).unwrap();
        assert_eq!(end.reference.v_r, 0.0);
        assert_eq!(later.reference.w_r, 0.0);
        assert_eq!(later.reference.v_r_dot, 0.0);
        // Effective arc time: 0.1 + 0.5 − 0.25/1.0 · 0.5 = 0.35 s.
        assert!((later.reference.x_r - 0.35f64.cos()).abs() < 1e-9);
        assert!((later.reference.y_r - end.reference.y_r).abs() < 1e-12);
    }
}
