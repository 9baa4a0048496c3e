//! The one definition of a wheel's longitudinal slip ratio, with both signs.
//!
//! With ω the wheel's spin speed (encoder) and η its ground-referred speed (the wheel centre's
//! ground speed along the heading over r), both [rad/s]:
//! i = 1 − η/ω if |ω| ≥ |η| (traction: the paper's definition), i = ω/η − 1 otherwise (a
//! braking skid: the ground passes faster than the wheel turns; −1 for a locked wheel), i = 0
//! at standstill; clamped to [−1, 1]. It keeps its meaning when driving backwards, is bounded,
//! and is continuous through ω = 0, where 1 − η/ω is not.

/// Slip ratio i [1] of spin speed `omega` and ground-referred speed `eta` [rad/s].
pub fn slip_ratio(omega: f64, eta: f64) -> f64 {
    if omega.abs().max(eta.abs()) < 1e-9 {
        0.0
    } else if omega.abs() >= eta.abs() {
        (1.0 - eta / omega).clamp(-1.0, 1.0)
    } else {
        (omega / eta - 1.0).clamp(-1.0, 1.0)
    }
}

/// The ground-referred speed η [rad/s] that slip `i` [1] means at spin speed `omega` [rad/s]
/// (the inverse of [`slip_ratio`] in η; `i` is clamped to (−1, 1)): (1 − i) ω for i ≥ 0,
/// ω / (1 + i) for i < 0.
pub fn eta_of_slip(omega: f64, i: f64) -> f64 {
    let i = i.clamp(-0.999, 0.999);
    if i >= 0.0 {
        (1.0 - i) * omega
    } else {
        omega / (1.0 + i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn traction_skid_and_standstill() {
        assert!((slip_ratio(10.0, 7.0) - 0.3).abs() < 1e-15);
        assert!((slip_ratio(-10.0, -7.0) - 0.3).abs() < 1e-15);
        assert!((slip_ratio(-5.0, -10.0) + 0.5).abs() < 1e-15);
        assert!((slip_ratio(5.0, 10.0) + 0.5).abs() < 1e-15);
        assert_eq!(slip_ratio(0.0, 10.0), -1.0);
        assert_eq!(slip_ratio(10.0, 0.0), 1.0);
        assert_eq!(slip_ratio(0.0, 0.0), 0.0);
    }

    #[test]
    fn inverse() {
        for &(w, i) in &[
            (10.0, 0.3),
            (10.0, -0.5),
            (-4.0, 0.2),
            (-4.0, -0.2),
            (3.0, 0.0),
        ] {
            let eta = eta_of_slip(w, i);
            assert!((slip_ratio(w, eta) - i).abs() < 1e-12, "{w} {i}");
        }
    }
}
