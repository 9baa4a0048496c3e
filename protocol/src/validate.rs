//! Checks on decoded messages: reserved bits clear, finite numbers, physical ranges,
//! consistent torque commands, forward-moving sequences.
//!
//! Decoding tells whether bytes are a message; validation tells whether the message makes
//! physical sense. Both must pass before anything reaches the control law (controller side:
//! [`Limits::check_sensor`], [`Limits::check_reference`], [`crate::StreamGuard`]) or a motor (base
//! side: [`Limits::check_command`]).
//!
//! One file (~500 lines, a third of it tests) on purpose: every acceptance rule of the wire in
//! one place, next to its tests, as `protocol/README.md` lists them.

use crate::messages::{
    saturation, sensor_valid, slip_flags, wheel_speed_limit, CommandKind, ControllerMode,
    ReferenceSample, SensorSample, SlipEstimate, TorqueCommand, WheelSpeedCommand,
};
use wmr_params::Params;

/// Physical limits inputs are checked against: outside them an input is rejected and counted
/// and never reaches a torque; a sensor sample that decodes but is rejected is answered with a
/// `Refused` command (protocol/README.md). A base checks received commands against the same
/// limits (`Limits::check_command`). Defaults suit the paper's robot.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize, Params)]
#[serde(default, deny_unknown_fields)]
pub struct Limits {
    /// Largest credible wheel speed |ω| [rad/s]. A credibility bound, not an operating limit:
    /// a wheel spinning on ice may turn far faster than its ground speed, and is controlled.
    #[param(default = 2000.0, unit = "rad/s", range = "(0, inf)")]
    pub max_wheel_speed: f64,
    /// Largest credible linear speed |v| [m/s].
    #[param(default = 20.0, unit = "m/s", range = "(0, inf)")]
    pub max_speed: f64,
    /// Largest credible yaw rate |θ̇| [rad/s].
    #[param(default = 50.0, unit = "rad/s", range = "(0, inf)")]
    pub max_yaw_rate: f64,
    /// Largest credible |x|, |y| [m] and |θ| [rad/(2π) windings are allowed up to this].
    #[param(default = 1.0e6, unit = "m", range = "(0, inf)")]
    pub max_position: f64,
    /// Largest credible reference acceleration |v̇_r| [m/s²] and |ẇ_r| [rad/s²].
    #[param(default = 1.0e3, unit = "m/s², rad/s²", range = "(0, inf)")]
    pub max_acceleration: f64,
    /// Largest credible motor torque |τ| [N·m]: measured torque in a sensor sample, and the
    /// torque of a command a base receives.
    #[param(default = 1.0e4, unit = "N·m", range = "(0, inf)")]
    pub max_torque: f64,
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
    /// A bitmask field has bits set that this version does not define.
    #[error("field {field} has reserved bits {bits:#x} set")]
    ReservedBits {
        /// Field name.
        field: &'static str,
        /// The reserved bits that were set.
        bits: u32,
    },
    /// Fields that are each in range but contradict each other (e.g. a watchdog stop that is
    /// not in mode `SafeStop`).
    #[error("field {field}: {detail}")]
    Inconsistent {
        /// Field name.
        field: &'static str,
        /// What is contradictory.
        detail: &'static str,
    },
    /// The message does not move its stream forward by a plausible amount
    /// ([`crate::stream_guard`]): a repeat, a reordered message, or a jump in `seq` or `t_ns`.
    #[error("seq {seq} / t_ns {t_ns} does not follow seq {last_seq} / t_ns {last_t_ns} within the stream's window")]
    SequenceOutOfWindow {
        /// Last accepted sequence number.
        last_seq: u64,
        /// Last accepted time [ns].
        last_t_ns: u64,
        /// Sequence number received.
        seq: u64,
        /// Time received [ns].
        t_ns: u64,
    },
    /// A message stamped too far ahead of the robot's clock to be genuine.
    #[error(
        "field {field} = {t_ns} ns is {ahead_ns} ns ahead of the robot's clock (at most {max_ns})"
    )]
    FromTheFuture {
        /// Field name.
        field: &'static str,
        /// Its value [ns].
        t_ns: u64,
        /// How far ahead [ns].
        ahead_ns: u64,
        /// The plausibility bound [ns].
        max_ns: u64,
    },
    /// A message older than its stream's age bound (a stale reference, a sample from a
    /// backlog).
    #[error("{what} is {age_ns} ns old (at most {max_ns})")]
    Stale {
        /// What was stale.
        what: &'static str,
        /// Its age [ns].
        age_ns: u64,
        /// The bound [ns].
        max_ns: u64,
    },
}

fn check_finite(field: &'static str, value: f64) -> Result<(), ValidationError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(ValidationError::NonFinite { field, value })
    }
}

fn check(field: &'static str, value: f64, bound: f64) -> Result<(), ValidationError> {
    check_finite(field, value)?;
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

/// A `WatchdogStop` or `ShutdownStop` must be in mode `SafeStop` (torque and wheel-speed
/// commands alike).
fn check_stop_mode(kind: CommandKind, mode: ControllerMode) -> Result<(), ValidationError> {
    let stop = matches!(kind, CommandKind::WatchdogStop | CommandKind::ShutdownStop);
    if stop && mode != ControllerMode::SafeStop {
        return Err(ValidationError::Inconsistent {
            field: "mode",
            detail: "a watchdog or shutdown stop must be in mode SafeStop",
        });
    }
    Ok(())
}

fn check_reserved(field: &'static str, value: u32, reserved: u32) -> Result<(), ValidationError> {
    match value & reserved {
        0 => Ok(()),
        bits => Err(ValidationError::ReservedBits { field, bits }),
    }
}

fn check_zero(field: &'static str, value: f64) -> Result<(), ValidationError> {
    if value == 0.0 {
        Ok(())
    } else {
        Err(ValidationError::OutOfRange {
            field,
            value,
            min: 0.0,
            max: 0.0,
        })
    }
}

/// Checks a slip ratio [1]: finite and in (−1, 1) (negative in a braking skid).
pub fn check_slip(field: &'static str, value: f64) -> Result<(), ValidationError> {
    check_finite(field, value)?;
    if !(value > -1.0 && value < 1.0) {
        return Err(ValidationError::OutOfRange {
            field,
            value,
            min: -1.0,
            max: 1.0,
        });
    }
    Ok(())
}

/// Checks a torque against a symmetric limit [N·m].
pub fn check_torque(field: &'static str, value: f64, max: f64) -> Result<(), ValidationError> {
    check(field, value, max)
}

/// Checks a received slip estimate: no reserved flag, î_l, î_r in (−1, 1), s₁, s₂ finite.
pub fn check_slip_estimate(e: &SlipEstimate) -> Result<(), ValidationError> {
    check_reserved("flags", e.flags, slip_flags::RESERVED)?;
    check_slip("i_hat_l", e.i_hat_l)?;
    check_slip("i_hat_r", e.i_hat_r)?;
    check_finite("s1", e.s1)?;
    check_finite("s2", e.s2)?;
    Ok(())
}

impl Limits {
    /// Checks a sensor sample: no reserved validity bit set (checked first, whatever the
    /// fields hold), then every field that its validity mask marks as measured. A field whose
    /// bit is clear is not checked (it may hold anything, NaN included).
    pub fn check_sensor(&self, s: &SensorSample) -> Result<(), ValidationError> {
        check_reserved("valid", s.valid, sensor_valid::RESERVED)?;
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
        if has(sensor_valid::MEASURED_TORQUE) {
            check("tau_meas_l", s.tau_meas_l, self.max_torque)?;
            check("tau_meas_r", s.tau_meas_r, self.max_torque)?;
        }
        Ok(())
    }

    /// Checks a torque command as a base receives it, before it may reach a motor:
    /// τ_l, τ_r finite and |τ| ≤ [`Limits::max_torque`]; no reserved `saturated` bit; every
    /// kind but [`CommandKind::Answer`] has zero torque and no saturation flag; an `Answer`
    /// outside mode `Tracking` has zero torque; `WatchdogStop` and `ShutdownStop` are in
    /// mode `SafeStop`. Whether an `Answer` answers the sample the base waits for is the
    /// base's own check (its `seq` and `t_ns`).
    pub fn check_command(&self, c: &TorqueCommand) -> Result<(), ValidationError> {
        check("tau_l", c.tau_l, self.max_torque)?;
        check("tau_r", c.tau_r, self.max_torque)?;
        check_reserved("saturated", c.saturated, saturation::RESERVED)?;
        let zero_torque = !c.kind.is_answer() || c.mode != ControllerMode::Tracking;
        if zero_torque {
            check_zero("tau_l", c.tau_l)?;
            check_zero("tau_r", c.tau_r)?;
            check_zero("saturated", f64::from(c.saturated))?;
        }
        check_stop_mode(c.kind, c.mode)
    }

    /// Checks a wheel-speed command as a base with its own wheel-speed loop receives it, by
    /// the rules of [`Limits::check_command`]: ω_d,l, ω_d,r finite and |ω_d| ≤
    /// [`Limits::max_wheel_speed`]; no reserved `limited` bit; every kind but
    /// [`CommandKind::Answer`], and an `Answer` outside mode `Tracking`, has zero wheel speed
    /// and no cap flag; `WatchdogStop` and `ShutdownStop` are in mode `SafeStop`.
    pub fn check_wheel_speed_command(&self, c: &WheelSpeedCommand) -> Result<(), ValidationError> {
        check("omega_d_l", c.omega_d_l, self.max_wheel_speed)?;
        check("omega_d_r", c.omega_d_r, self.max_wheel_speed)?;
        check_reserved("limited", c.limited, wheel_speed_limit::RESERVED)?;
        let zero = !c.kind.is_answer() || c.mode != ControllerMode::Tracking;
        if zero {
            check_zero("omega_d_l", c.omega_d_l)?;
            check_zero("omega_d_r", c.omega_d_r)?;
            check_zero("limited", f64::from(c.limited))?;
        }
        check_stop_mode(c.kind, c.mode)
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
        // Reserved bits are refused before any field is looked at.
        s.valid = sensor_valid::ENCODERS | 1 << 20;
        assert_eq!(
            l.check_sensor(&s),
            Err(ValidationError::ReservedBits {
                field: "valid",
                bits: 1 << 20
            })
        );
    }

    #[test]
    fn measured_torque_is_checked_only_when_valid() {
        let l = Limits::default();
        let mut s = SensorSample {
            tau_meas_l: f64::INFINITY,
            tau_meas_r: 2.0e4,
            valid: sensor_valid::ALL & !sensor_valid::MEASURED_TORQUE,
            ..Default::default()
        };
        assert!(l.check_sensor(&s).is_ok());
        s.valid = sensor_valid::ALL;
        assert!(matches!(
            l.check_sensor(&s),
            Err(ValidationError::NonFinite {
                field: "tau_meas_l",
                ..
            })
        ));
        s.tau_meas_l = -3.5;
        assert!(matches!(
            l.check_sensor(&s),
            Err(ValidationError::OutOfRange {
                field: "tau_meas_r",
                ..
            })
        ));
        s.tau_meas_r = 1.0e4;
        assert!(l.check_sensor(&s).is_ok());
    }

    #[test]
    fn commands_are_checked_by_kind() {
        let l = Limits::default();
        let answer = TorqueCommand {
            seq: 3,
            t_ns: 3_000_000,
            tau_l: 1.5,
            tau_r: -2.0,
            saturated: saturation::LEFT,
            mode: ControllerMode::Tracking,
            kind: CommandKind::Answer,
        };
        assert!(l.check_command(&answer).is_ok());
        let bad = |c: TorqueCommand| l.check_command(&c).unwrap_err();
        assert!(matches!(
            bad(TorqueCommand {
                tau_l: f64::NAN,
                ..answer
            }),
            ValidationError::NonFinite { field: "tau_l", .. }
        ));
        assert!(matches!(
            bad(TorqueCommand {
                tau_r: -1.0e5,
                ..answer
            }),
            ValidationError::OutOfRange { field: "tau_r", .. }
        ));
        assert_eq!(
            bad(TorqueCommand {
                saturated: 1 << 7,
                ..answer
            }),
            ValidationError::ReservedBits {
                field: "saturated",
                bits: 1 << 7
            }
        );
        // An answer outside Tracking, and every stop, carries zero torque.
        assert!(matches!(
            bad(TorqueCommand {
                mode: ControllerMode::Waiting,
                ..answer
            }),
            ValidationError::OutOfRange { field: "tau_l", .. }
        ));
        let zero = TorqueCommand {
            tau_l: 0.0,
            tau_r: -0.0,
            saturated: 0,
            ..answer
        };
        for kind in CommandKind::ALL {
            let c = TorqueCommand {
                kind,
                mode: ControllerMode::SafeStop,
                ..zero
            };
            assert!(l.check_command(&c).is_ok(), "{c:?}");
            if !kind.is_answer() {
                assert!(matches!(
                    bad(TorqueCommand { tau_r: 0.25, ..c }),
                    ValidationError::OutOfRange { field: "tau_r", .. }
                ));
                assert!(matches!(
                    bad(TorqueCommand {
                        saturated: saturation::RIGHT,
                        ..c
                    }),
                    ValidationError::OutOfRange {
                        field: "saturated",
                        ..
                    }
                ));
            }
        }
        // A refusal keeps the controller's mode; a watchdog or shutdown stop is a SafeStop.
        let refused = TorqueCommand {
            kind: CommandKind::Refused,
            mode: ControllerMode::Tracking,
            ..zero
        };
        assert!(l.check_command(&refused).is_ok());
        for kind in [CommandKind::WatchdogStop, CommandKind::ShutdownStop] {
            assert!(matches!(
                bad(TorqueCommand { kind, ..refused }),
                ValidationError::Inconsistent { field: "mode", .. }
            ));
        }
    }

    #[test]
    fn wheel_speed_commands_are_checked_by_kind() {
        let l = Limits::default();
        let answer = WheelSpeedCommand {
            seq: 3,
            t_ns: 3_000_000,
            omega_d_l: 17.0,
            omega_d_r: -23.5,
            limited: wheel_speed_limit::LEFT,
            mode: ControllerMode::Tracking,
            kind: CommandKind::Answer,
        };
        assert!(l.check_wheel_speed_command(&answer).is_ok());
        let bad = |c: WheelSpeedCommand| l.check_wheel_speed_command(&c).unwrap_err();
        assert!(matches!(
            bad(WheelSpeedCommand {
                omega_d_l: f64::INFINITY,
                ..answer
            }),
            ValidationError::NonFinite {
                field: "omega_d_l",
                ..
            }
        ));
        assert!(matches!(
            bad(WheelSpeedCommand {
                omega_d_r: 2.0e3 + 1.0,
                ..answer
            }),
            ValidationError::OutOfRange {
                field: "omega_d_r",
                ..
            }
        ));
        assert_eq!(
            bad(WheelSpeedCommand {
                limited: 1 << 2,
                ..answer
            }),
            ValidationError::ReservedBits {
                field: "limited",
                bits: 1 << 2
            }
        );
        // Stops and answers outside Tracking carry zero wheel speed.
        assert!(matches!(
            bad(WheelSpeedCommand {
                mode: ControllerMode::Waiting,
                ..answer
            }),
            ValidationError::OutOfRange {
                field: "omega_d_l",
                ..
            }
        ));
        let zero = WheelSpeedCommand {
            omega_d_l: 0.0,
            omega_d_r: 0.0,
            limited: 0,
            ..answer
        };
        for kind in CommandKind::ALL {
            let c = WheelSpeedCommand {
                kind,
                mode: ControllerMode::SafeStop,
                ..zero
            };
            assert!(l.check_wheel_speed_command(&c).is_ok(), "{c:?}");
            if !kind.is_answer() {
                assert!(l
                    .check_wheel_speed_command(&WheelSpeedCommand {
                        omega_d_r: 1.0,
                        ..c
                    })
                    .is_err());
            }
        }
        assert!(matches!(
            bad(WheelSpeedCommand {
                kind: CommandKind::WatchdogStop,
                mode: ControllerMode::Tracking,
                ..zero
            }),
            ValidationError::Inconsistent { field: "mode", .. }
        ));
    }

    #[test]
    fn slip_must_be_in_the_open_unit_interval_of_either_sign() {
        assert!(check_slip("i", 0.0).is_ok());
        assert!(check_slip("i", 0.99).is_ok());
        assert!(check_slip("i", -0.5).is_ok());
        assert!(check_slip("i", 1.0).is_err());
        assert!(check_slip("i", -1.0).is_err());
        assert!(check_slip("i", f64::NAN).is_err());
        let e = SlipEstimate {
            i_hat_l: -0.2,
            i_hat_r: 0.3,
            flags: slip_flags::ALL,
            ..Default::default()
        };
        assert!(check_slip_estimate(&e).is_ok());
        assert!(matches!(
            check_slip_estimate(&SlipEstimate { flags: 1 << 7, ..e }),
            Err(ValidationError::ReservedBits { field: "flags", .. })
        ));
        assert!(matches!(
            check_slip_estimate(&SlipEstimate { s2: f64::NAN, ..e }),
            Err(ValidationError::NonFinite { field: "s2", .. })
        ));
    }
}
