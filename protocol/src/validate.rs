//! Checks on decoded messages: finite numbers, physical ranges, forward-moving sequences.
//!
//! Decoding tells whether bytes are a message; validation tells whether the message makes
//! physical sense. Both must pass before anything reaches the control law.

use crate::messages::{sensor_valid, ReferenceSample, SensorSample};

/// Physical limits against which inputs are checked. Defaults suit the paper's robot.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Limits {
    /// Largest credible wheel speed |ω| [rad/s].
    pub max_wheel_speed: f64,
    /// Largest credible linear speed |v| [m/s].
    pub max_speed: f64,
    /// Largest credible yaw rate |θ̇| [rad/s].
    pub max_yaw_rate: f64,
    /// Largest credible |x|, |y| [m] and |θ| [rad/(2π) windings are allowed up to this].
    pub max_position: f64,
    /// Largest credible reference acceleration |v̇_r| [m/s²] and |ẇ_r| [rad/s²].
    pub max_acceleration: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_wheel_speed: 400.0,
            max_speed: 20.0,
            max_yaw_rate: 50.0,
            max_position: 1.0e6,
            max_acceleration: 1.0e3,
        }
    }
}

/// Why a decoded message is not acceptable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ValidationError {
    /// A field is NaN or infinite.
    #[error("field {field} is not finite ({value})")]
    NonFinite {
        /// Field name.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A field is outside its physical range.
    #[error("field {field} = {value} outside [{min}, {max}]")]
    OutOfRange {
        /// Field name.
        field: &'static str,
        /// Its value.
        value: f64,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
    /// The sequence number did not move forward.
    #[error("sequence {got} does not follow {last}")]
    SequenceNotForward {
        /// Last accepted sequence number.
        last: u64,
        /// Sequence number received.
        got: u64,
    },
}

fn check(field: &'static str, value: f64, bound: f64) -> Result<(), ValidationError> {
    if !value.is_finite() {
        return Err(ValidationError::NonFinite { field, value });
    }
    if value.abs() > bound {
        return Err(ValidationError::OutOfRange {
            field,
            value,
            min: -bound,
            max: bound,
        });
    }
    Ok(())
}

/// Checks a slip ratio: finite and in [0, 1).
pub fn check_slip(field: &'static str, value: f64) -> Result<(), ValidationError> {
    if !value.is_finite() {
        return Err(ValidationError::NonFinite { field, value });
    }
    if !(0.0..1.0).contains(&value) {
        return Err(ValidationError::OutOfRange {
            field,
            value,
            min: 0.0,
            max: 1.0,
        });
    }
    Ok(())
}

/// Checks a torque against a symmetric limit [N·m].
pub fn check_torque(field: &'static str, value: f64, max: f64) -> Result<(), ValidationError> {
    check(field, value, max)
}

impl Limits {
    /// Checks every field of `s` that its validity mask marks as measured.
    pub fn check_sensor(&self, s: &SensorSample) -> Result<(), ValidationError> {
        let has = |bit: u32| s.valid & bit != 0;
        if has(sensor_valid::ENCODERS) {
            check("omega_l", s.omega_l, self.max_wheel_speed)?;
            check("omega_r", s.omega_r, self.max_wheel_speed)?;
        }
        if has(sensor_valid::YAW_RATE) {
            check("yaw_rate", s.yaw_rate, self.max_yaw_rate)?;
        }
        if has(sensor_valid::POSITION) {
            check("x", s.x, self.max_position)?;
            check("y", s.y, self.max_position)?;
        }
        if has(sensor_valid::HEADING) {
            check("theta", s.theta, self.max_position)?;
        }
        if has(sensor_valid::GROUND_SPEED) {
            check("v", s.v, self.max_speed)?;
        }
        if s.valid & !sensor_valid::ALL != 0 {
            return Err(ValidationError::OutOfRange {
                field: "valid",
                value: s.valid as f64,
                min: 0.0,
                max: sensor_valid::ALL as f64,
            });
        }
        Ok(())
    }

    /// Checks every field of a reference.
    pub fn check_reference(&self, r: &ReferenceSample) -> Result<(), ValidationError> {
        check("x_r", r.x_r, self.max_position)?;
        check("y_r", r.y_r, self.max_position)?;
        check("theta_r", r.theta_r, self.max_position)?;
        check("v_r", r.v_r, self.max_speed)?;
        check("w_r", r.w_r, self.max_yaw_rate)?;
        check("v_r_dot", r.v_r_dot, self.max_acceleration)?;
        check("w_r_dot", r.w_r_dot, self.max_acceleration)?;
        Ok(())
    }
}

/// Remembers the last accepted sequence number of one stream and refuses any that does not
/// move forward (duplicates and reordering). Gaps are allowed: samples may be lost.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SequenceGuard {
    last: Option<u64>,
}

impl SequenceGuard {
    /// Accepts `seq` if it is greater than the last accepted one.
    pub fn accept(&mut self, seq: u64) -> Result<(), ValidationError> {
        match self.last {
            Some(last) if seq <= last => {
                Err(ValidationError::SequenceNotForward { last, got: seq })
            }
            _ => {
                self.last = Some(seq);
                Ok(())
            }
        }
    }

    /// As [`SequenceGuard::accept`], but when `allow_restart` also accepts a number *below* the
    /// last one as a restarted peer beginning again (a duplicate of the last one is still
    /// refused, so a retransmission is never processed twice).
    pub fn accept_or_restart(
        &mut self,
        seq: u64,
        allow_restart: bool,
    ) -> Result<(), ValidationError> {
        match self.last {
            Some(last) if allow_restart && seq < last => {
                self.last = Some(seq);
                Ok(())
            }
            _ => self.accept(seq),
        }
    }

    /// Forgets the stream, so that a restarted peer may begin again from any number.
    pub fn reset(&mut self) {
        self.last = None;
    }

    /// Last accepted sequence number.
    pub fn last(&self) -> Option<u64> {
        self.last
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_and_range_are_refused() {
        let l = Limits::default();
        let mut s = SensorSample {
            valid: sensor_valid::ALL,
            ..Default::default()
        };
        assert!(l.check_sensor(&s).is_ok());
        s.omega_l = f64::NAN;
        assert!(matches!(
            l.check_sensor(&s),
            Err(ValidationError::NonFinite {
                field: "omega_l",
                ..
            })
        ));
        s.omega_l = 1e9;
        assert!(matches!(
            l.check_sensor(&s),
            Err(ValidationError::OutOfRange {
                field: "omega_l",
                ..
            })
        ));
        // A field the base did not measure is not checked.
        s.valid = sensor_valid::ALL & !sensor_valid::ENCODERS;
        assert!(l.check_sensor(&s).is_ok());
        s.valid = 1 << 20;
        assert!(l.check_sensor(&s).is_err());
    }

    #[test]
    fn slip_must_be_in_unit_interval() {
        assert!(check_slip("i", 0.0).is_ok());
        assert!(check_slip("i", 0.99).is_ok());
        assert!(check_slip("i", 1.0).is_err());
        assert!(check_slip("i", -0.01).is_err());
        assert!(check_slip("i", f64::NAN).is_err());
    }

    #[test]
    fn sequences_move_forward() {
        let mut g = SequenceGuard::default();
        assert!(g.accept(5).is_ok());
        assert!(g.accept(5).is_err());
        assert!(g.accept(4).is_err());
        assert!(g.accept(9).is_ok());
        g.reset();
        assert!(g.accept(0).is_ok());
        assert!(g.accept(7).is_ok());
        assert!(
            g.accept_or_restart(7, true).is_err(),
            "a duplicate is never a restart"
        );
        assert!(g.accept_or_restart(2, false).is_err());
        assert!(g.accept_or_restart(2, true).is_ok());
        assert_eq!(g.last(), Some(2));
    }
}
