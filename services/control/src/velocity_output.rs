//! Velocity output mode: for a base with its own wheel-speed loop, the controller
//! commands encoder wheel speeds ω_d [rad/s] instead of torques.
//!
//! The kinematic loop (eq 30, 34) gives the ground-referred wheel speeds η_d [rad/s] the robot
//! must roll at. A slipping wheel rolls slower than it turns, η_k = (1 − i_k) ω_k, so the
//! wheel must *turn* at ω_d,k = η_d,k / (1 − î_k) for the ground to pass at η_d,k. With the
//! observer's bounded two-sign slip estimate î_k (`wmr_model::slip_ratio`: î = 1 − η/ω under
//! traction, î = ω/η − 1 in a braking skid, where the wheel turns slower than the ground
//! passes) the ratio ω/η is 1/(1 − î) for î ≥ 0 and 1 + î for î < 0, so
//!
//!   ω_d,k = c_k η_d,k,   c_k = clamp(ω/η (î_k), 1/c_max, c_max)   (compensation factor [1])
//!
//! î is the observer's instantaneous estimate low-passed with `slip_tau_s` ([`SlipFilter`],
//! 5 ms): î itself is formed from the encoder speed ω, so ω_d ∝ ω/η̂ feeds the wheel's speed
//! back into its own set-point with unit gain; unfiltered, that path made a 100 Hz limit
//! cycle with the base's loop at its torque limit (measured on `paper-circle-slip`, 20 Hz
//! loop: ±3 N·m, 0.18 mm). Slower is not better: the filter delays the compensation after a
//! slip step, the base's loop brakes the wheel meanwhile (measured max position error, 20 Hz
//! loop: 3 ms 0.14 mm, 5 ms 0.13 mm, 10 ms 0.21 mm, 20 ms 0.52 mm).
//!
//! A slip *step* (a wheel onto a slippery floor: the paper's schedule) is a jump of the encoder
//! speed under a ground speed that cannot jump, so î jumps; filtered, the compensation came
//! late, and the base's loop braked the wheel at its torque limit for ~14 ms after every step
//! (max position error 8.7e-5 m on `paper-circle-slip`, 9× torque mode's). So of a change
//! larger than `slip_jump` δ (0.005) all but δ passes the filter in the same step; noise and
//! the small-signal loop ω → î → ω_d stay filtered (1.6e-5 m, 1.65× torque mode's;
//! docs/control.md §17).
//!
//! The compensation is for slip that costs no force (the paper's kinematic model, traction
//! control off). On a tyre the measured slip is made by the wheel speed itself, and ω_d ∝ ω/η̂
//! fed ω back with unit slope: a braking wheel was braked into a skid (the dry-floor circle
//! 3.3 m off). With traction control on, the controller compensates nothing and holds each
//! set-point in the tyre's peak-slip window instead ([`traction_window`]).
//!
//! then |ω_d,k| ≤ ω_max and |ω̇_d,k| ≤ α_max. Why the caps: on ice ρ̂ → 0 (the wheel spins,
//! the ground does not pass), 1/ρ̂ → ∞ and an uncapped command spins the wheel faster, which
//! the observer reads as more slip, which asks for a faster wheel: a runaway that gains no
//! traction (a spinning tyre past its peak slip transmits *less* force). c_max bounds how much
//! slip is compensated (c_max = 2: î up to 0.5), ω_max bounds the wheel whatever the slip, and
//! α_max bounds the step a new slip estimate (or a reference jump) asks of the base's loop.
//!
//! The open-loop law is ros2_control's `diff_drive_controller`: wheel speeds from the
//! reference twist alone, ω_k = (v_r ∓ b w_r) / r, no pose feedback, no slip compensation
//! (its own speed and acceleration limits are the ω_max and α_max here). It is the baseline
//! the velocity mode is compared with in `docs/control.md`.
//!
//! Everything here is a pure function of its inputs plus the rate limiter's last command;
//! nothing allocates.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use wmr_params::Params;

/// What the controller outputs.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
#[serde(rename_all = "kebab-case")]
pub enum OutputMode {
    /// Wheel torques τ [N·m] (`TorqueCommand`): the paper's dynamic loop.
    #[default]
    Torque,
    /// Encoder wheel speeds ω_d [rad/s] (`WheelSpeedCommand`) for a base with its own
    /// wheel-speed loop: the kinematic loop's η_d compensated for the slip estimate, capped.
    Velocity,
}

impl OutputMode {
    /// The kebab-case name.
    pub fn name(self) -> &'static str {
        match self {
            OutputMode::Torque => "torque",
            OutputMode::Velocity => "velocity",
        }
    }
}

/// How the velocity output makes its wheel speeds.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
#[serde(rename_all = "kebab-case")]
pub enum VelocityLaw {
    /// ω_d = c(î) η_d from the kinematic loop (pose feedback, slip compensation).
    #[default]
    Compensated,
    /// `diff_drive_controller`: ω = (v_r ∓ b w_r)/r from the reference twist; no feedback, no
    /// compensation (the baseline).
    OpenLoop,
}

/// Velocity output (`mode = "velocity"` only): slip-compensated wheel-speed set-points for a
/// base with its own wheel-speed loop, ω_d = η_d / (1 − î), capped. The compensation acts only
/// with traction control off (slip that costs no force, as in the paper's model); with traction
/// control on (the default) the set-points are instead held in the window the tyre's peak slip
/// allows (docs/control.md, "Velocity output mode").
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Params)]
#[serde(default, deny_unknown_fields)]
pub struct VelocityConfig {
    /// Which law makes the wheel speeds: `"compensated"` (ω_d = c(î) η_d from the kinematic
    /// loop) or `"open-loop"` (diff_drive_controller's ω = (v_r ∓ b w_r)/r from the reference
    /// twist: no feedback, no compensation; the baseline).
    #[param(default = VelocityLaw::Compensated)]
    pub law: VelocityLaw,
    /// Cap c_max ≥ 1 on the compensation factor 1/(1 − î) [1] (and 1/c_max its floor, in a
    /// braking skid): slip beyond 1 − 1/c_max is not compensated.
    #[param(default = 2.0, unit = "1", range = "[1, inf)")]
    pub max_compensation: f64,
    /// Cap ω_max on every commanded |ω_d| [rad/s].
    #[param(default = 50.0, unit = "rad/s", range = "(0, inf)")]
    pub max_wheel_speed: f64,
    /// Cap α_max on every commanded |ω̇_d| [rad/s²] (0: no rate limit).
    #[param(default = 2000.0, unit = "rad/s²", range = "[0, inf)")]
    pub max_wheel_accel: f64,
    /// Time constant of the low-pass on the slip estimate the compensation uses [s] (0: none).
    #[param(default = 0.005, unit = "s", range = "[0, inf)")]
    pub slip_tau_s: f64,
    /// Step δ [1] of the slip estimate that the low-pass lets through at once: of a change
    /// larger than δ (a wheel onto a slippery floor) all but δ is taken in the same step, and
    /// only the last δ is filtered (0: everything filtered).
    #[param(default = 0.005, unit = "1", range = "[0, 1)")]
    pub slip_jump: f64,
}

/// First-order low-pass on the slip estimate î [1] the compensation uses, exact in the
/// step's dt, with a jump-through: with d = î − î_f and p = sgn(d) max(|d| − δ, 0) (the part
/// of a step beyond δ), î_f ← î_f + p + (1 − e^{−dt/τ}) (d − p); the first step takes î as is.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SlipFilter {
    state: Option<Vector2<f64>>,
}

impl SlipFilter {
    /// The filtered estimate after `i_hat` over `dt` [s] with time constant `tau_s` [s]
    /// (0: no filter) and jump-through `jump` δ [1] (0: none).
    pub fn step(&mut self, tau_s: f64, jump: f64, i_hat: Vector2<f64>, dt: f64) -> Vector2<f64> {
        let out = match self.state {
            Some(prev) if tau_s > 0.0 => {
                let a = 1.0 - (-dt.max(0.0) / tau_s).exp();
                let mut out = prev;
                for k in 0..2 {
                    let d = i_hat[k] - prev[k];
                    // All of a step beyond δ at once, the rest filtered.
                    let through = if jump > 0.0 && d.abs() > jump {
                        d - jump * d.signum()
                    } else {
                        0.0
                    };
                    out[k] = prev[k] + through + (d - through) * a;
                }
                out
            }
            _ => i_hat,
        };
        self.state = Some(out);
        out
    }
}

/// Traction in velocity mode (`controller.traction.enabled`): each set-point is held in the
/// wheel-speed window that |slip| ≤ i_p allows at the wheel's ground-referred speed η̂_k
/// (from the ground-speed and yaw-rate sensors, as torque mode's traction control:
/// [`crate::traction::omega_window`]), ω_lo ≤ ω_d,k ≤ ω_hi, so that a wheel on ice is asked to
/// turn at most (1/(1 − i_p)) η̂_k + m, where its tyre still gives its peak force, and not at the
/// (1/(1 − î)) η_d the compensation would ask for a slip the floor cannot carry. Returns the
/// wheels the window bound ([`LIMITED_LEFT`], [`LIMITED_RIGHT`]), which are also marked in
/// `cmd.limited`. A prescribed slip that costs no force (the paper's scenarios) is
/// compensated only with traction control off.
pub fn traction_window(
    cmd: &mut WheelSpeeds,
    eta_ground: Vector2<f64>,
    peak_slip: f64,
    margin: f64,
) -> u32 {
    let mut bound = 0;
    for k in 0..2 {
        let (lo, hi) = crate::traction::omega_window(eta_ground[k], peak_slip, margin);
        let w = cmd.omega_d[k];
        if w.is_finite() && (w > hi || w < lo) {
            cmd.omega_d[k] = w.clamp(lo, hi);
            bound |= bit(k);
        }
    }
    cmd.limited |= bound;
    bound
}

/// Bit of a capped left wheel in [`WheelSpeeds::limited`] (the wire's `wheel_speed_limit`).
pub const LIMITED_LEFT: u32 = 1 << 0;
/// Bit of a capped right wheel.
pub const LIMITED_RIGHT: u32 = 1 << 1;

/// One step's wheel-speed command.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WheelSpeeds {
    /// Encoder wheel speed set-points [ω_d,l, ω_d,r] [rad/s].
    pub omega_d: Vector2<f64>,
    /// Wheels whose command a cap changed ([`LIMITED_LEFT`], [`LIMITED_RIGHT`]).
    pub limited: u32,
}

fn bit(k: usize) -> u32 {
    if k == 0 {
        LIMITED_LEFT
    } else {
        LIMITED_RIGHT
    }
}

/// The compensation factor ω/η of a slip estimate î [1]: 1/(1 − î) for î ≥ 0 (traction),
/// 1 + î for î < 0 (braking skid); ∞ for î ≥ 1 or a non-finite î (to be capped).
pub fn slip_factor(i_hat: f64) -> f64 {
    if !i_hat.is_finite() || i_hat >= 1.0 {
        f64::INFINITY
    } else if i_hat >= 0.0 {
        1.0 / (1.0 - i_hat)
    } else {
        (1.0 + i_hat).max(0.0)
    }
}

/// The slip-compensated wheel speeds before the rate limit: ω_d,k = c_k η_d,k with
/// c_k = clamp([`slip_factor`](î_k), 1/c_max, c_max), then |ω_d,k| ≤ ω_max.
pub fn compensate(cfg: &VelocityConfig, eta_d: Vector2<f64>, i_hat: Vector2<f64>) -> WheelSpeeds {
    let c_max = cfg.max_compensation;
    let mut out = WheelSpeeds::default();
    for k in 0..2 {
        let c_raw = slip_factor(i_hat[k]);
        let c = c_raw.clamp(1.0 / c_max, c_max);
        if c != c_raw && eta_d[k] != 0.0 {
            out.limited |= bit(k);
        }
        let w = c * eta_d[k];
        let capped = w.clamp(-cfg.max_wheel_speed, cfg.max_wheel_speed);
        if capped != w {
            out.limited |= bit(k);
        }
        out.omega_d[k] = capped;
    }
    out
}

/// The open-loop (`diff_drive_controller`) wheel speeds of the reference twist:
/// ω = [(v_r − b w_r)/r, (v_r + b w_r)/r] [rad/s] (r [m] wheel radius, b [m] half track),
/// then |ω| ≤ ω_max.
pub fn open_loop(cfg: &VelocityConfig, v_r: f64, w_r: f64, r: f64, b: f64) -> WheelSpeeds {
    let raw = Vector2::new((v_r - b * w_r) / r, (v_r + b * w_r) / r);
    let mut out = WheelSpeeds::default();
    for k in 0..2 {
        let capped = raw[k].clamp(-cfg.max_wheel_speed, cfg.max_wheel_speed);
        if capped != raw[k] {
            out.limited |= bit(k);
        }
        out.omega_d[k] = capped;
    }
    out
}

/// Rate limit |ω̇_d| ≤ α_max on the command: the last command it let through.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RateLimiter {
    last: Option<Vector2<f64>>,
}

impl RateLimiter {
    /// No command yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Forget the last command (a controller reset).
    pub fn reset(&mut self) {
        self.last = None;
    }

    /// The last command let through [rad/s].
    pub fn last(&self) -> Option<Vector2<f64>> {
        self.last
    }

    /// `cmd` moved at most α_max·dt from the last command (from `from` [rad/s], the wheels'
    /// measured speeds, on the first step); α_max = 0: no limit. Sets the limited bits of a
    /// wheel it held back.
    pub fn step(
        &mut self,
        cfg: &VelocityConfig,
        mut cmd: WheelSpeeds,
        from: Vector2<f64>,
        dt: f64,
    ) -> WheelSpeeds {
        if cfg.max_wheel_accel > 0.0 && dt > 0.0 {
            let prev = self.last.unwrap_or(from);
            let d = cfg.max_wheel_accel * dt;
            for k in 0..2 {
                if prev[k].is_finite() {
                    let lim = cmd.omega_d[k].clamp(prev[k] - d, prev[k] + d);
                    if lim != cmd.omega_d[k] {
                        cmd.limited |= bit(k);
                        cmd.omega_d[k] = lim;
                    }
                }
            }
        }
        self.last = Some(cmd.omega_d);
        cmd
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> VelocityConfig {
        VelocityConfig::default()
    }

    #[test]
    fn compensation_divides_by_one_minus_slip() {
        // î = 0.3 on the left, 0.2 on the right: ω_d = η_d / (1 − î).
        let w = compensate(&cfg(), Vector2::new(17.0, 23.0), Vector2::new(0.3, 0.2));
        assert!((w.omega_d.x - 17.0 / 0.7).abs() < 1e-12);
        assert!((w.omega_d.y - 23.0 / 0.8).abs() < 1e-12);
        assert_eq!(w.limited, 0);
        // No slip: the kinematic loop's η_d as is.
        let w = compensate(&cfg(), Vector2::new(17.0, -23.0), Vector2::new(0.0, 0.0));
        assert_eq!(w.omega_d, Vector2::new(17.0, -23.0));
    }

    #[test]
    fn a_wheel_on_ice_is_compensated_only_up_to_the_cap() {
        // î = 0.95: uncapped it would ask 20× the ground speed.
        let w = compensate(&cfg(), Vector2::new(10.0, 10.0), Vector2::new(0.95, 0.0));
        assert_eq!(w.omega_d.x, 20.0, "c_max = 2");
        assert_eq!(w.omega_d.y, 10.0);
        assert_eq!(w.limited, LIMITED_LEFT);
        // A nonsense estimate (î = 1, NaN): at most c_max, and never beyond ω_max.
        let w = compensate(
            &cfg(),
            Vector2::new(40.0, -40.0),
            Vector2::new(1.0, f64::NAN),
        );
        assert_eq!(w.omega_d, Vector2::new(50.0, -50.0));
        assert_eq!(w.limited, LIMITED_LEFT | LIMITED_RIGHT);
        // A braking skid (î = −0.2: ω = 0.8 η): the wheel is asked to turn slower than the
        // ground passes; î = −0.75 is floored at 1/c_max.
        let w = compensate(&cfg(), Vector2::new(20.0, 20.0), Vector2::new(-0.2, -0.75));
        assert!((w.omega_d.x - 16.0).abs() < 1e-12);
        assert_eq!(w.omega_d.y, 10.0, "floor 1/c_max");
        assert_eq!(w.limited, LIMITED_RIGHT);
    }

    #[test]
    fn the_speed_cap_holds_whatever_the_compensation() {
        let c = VelocityConfig {
            max_compensation: 100.0,
            max_wheel_speed: 30.0,
            ..cfg()
        };
        for i in [-0.99, -0.5, 0.0, 0.5, 0.9, 0.999_999] {
            for eta in [-80.0, -5.0, 0.0, 5.0, 80.0] {
                let w = compensate(&c, Vector2::new(eta, -eta), Vector2::new(i, i));
                assert!(w.omega_d.iter().all(|v| v.abs() <= 30.0), "{i} {eta}");
            }
        }
    }

    #[test]
    fn open_loop_is_the_reference_twist_through_the_wheel_kinematics() {
        // The paper robot (r = 0.05 m, b = 0.15 m) on its 1 m/s, 1 rad/s circle.
        let w = open_loop(&cfg(), 1.0, 1.0, 0.05, 0.15);
        assert!((w.omega_d.x - 17.0).abs() < 1e-12 && (w.omega_d.y - 23.0).abs() < 1e-12);
        assert_eq!(w.limited, 0);
        let w = open_loop(&cfg(), 5.0, 0.0, 0.05, 0.15);
        assert_eq!(w.omega_d, Vector2::new(50.0, 50.0));
        assert_eq!(w.limited, LIMITED_LEFT | LIMITED_RIGHT);
    }

    #[test]
    fn the_rate_limit_starts_from_the_wheels_and_bounds_each_step() {
        let c = VelocityConfig {
            max_wheel_accel: 500.0, // 0.5 rad/s per 1 ms step
            ..cfg()
        };
        let mut rl = RateLimiter::new();
        let target = WheelSpeeds {
            omega_d: Vector2::new(20.0, 10.0),
            limited: 0,
        };
        let w = rl.step(&c, target, Vector2::new(19.0, 10.2), 1e-3);
        assert_eq!(w.omega_d, Vector2::new(19.5, 10.0));
        assert_eq!(w.limited, LIMITED_LEFT);
        let w = rl.step(&c, target, Vector2::zeros(), 1e-3);
        assert_eq!(w.omega_d, Vector2::new(20.0, 10.0), "from the last command");
        assert_eq!(w.limited, 0);
        rl.reset();
        let off = VelocityConfig {
            max_wheel_accel: 0.0,
            ..c
        };
        assert_eq!(rl.step(&off, target, Vector2::zeros(), 1e-3), target);
    }

    #[test]
    fn the_slip_filter_is_a_first_order_lag() {
        let mut f = SlipFilter::default();
        let one = Vector2::new(0.3, 0.0);
        assert_eq!(f.step(0.005, 0.0, one, 1e-3), one, "first step as is");
        let mut f = SlipFilter::default();
        f.step(0.005, 0.0, Vector2::zeros(), 1e-3);
        let mut v = Vector2::zeros();
        for _ in 0..5 {
            v = f.step(0.005, 0.0, one, 1e-3);
        }
        // One time constant: 1 − 1/e of the step.
        assert!((v.x - 0.3 * (1.0 - (-1.0f64).exp())).abs() < 1e-12, "{v}");
        let mut g = SlipFilter::default();
        g.step(0.0, 0.0, Vector2::zeros(), 1e-3);
        assert_eq!(g.step(0.0, 0.0, one, 1e-3), one, "τ = 0: no filter");
    }

    #[test]
    fn a_slip_step_passes_the_filter_at_once_but_for_the_jump_threshold() {
        let a = 1.0 - (-0.2f64).exp(); // dt/τ = 1 ms / 5 ms
        let mut f = SlipFilter::default();
        f.step(0.005, 0.005, Vector2::zeros(), 1e-3);
        // A step of 0.3 (left) and −0.2 (right): all but δ = 0.005 at once, δ filtered.
        let v = f.step(0.005, 0.005, Vector2::new(0.3, -0.2), 1e-3);
        assert!((v.x - (0.295 + 0.005 * a)).abs() < 1e-12, "{v}");
        assert!((v.y - (-0.195 - 0.005 * a)).abs() < 1e-12, "{v}");
        // A change within δ (noise) is only filtered.
        let w = f.step(0.005, 0.005, v + Vector2::new(0.004, -0.004), 1e-3);
        assert!((w.x - (v.x + 0.004 * a)).abs() < 1e-12, "{w}");
        assert!((w.y - (v.y - 0.004 * a)).abs() < 1e-12, "{w}");
    }

    #[test]
    fn the_traction_window_bounds_a_spinning_wheel_to_the_peak_slip() {
        // Left wheel on ice: the ground passes at 10 rad/s, the compensation asks for 20.
        let mut w = WheelSpeeds {
            omega_d: Vector2::new(20.0, 10.2),
            limited: 0,
        };
        let bound = traction_window(&mut w, Vector2::new(10.0, 10.0), 0.08, 0.5);
        assert_eq!(bound, LIMITED_LEFT);
        assert!((w.omega_d.x - (10.0 / 0.92 + 0.5)).abs() < 1e-12, "{w:?}");
        assert_eq!(w.omega_d.y, 10.2, "inside the window: unchanged");
        assert_eq!(w.limited, LIMITED_LEFT);
        // Braking: a set-point far below the ground speed is raised to the window's floor.
        let mut b = WheelSpeeds {
            omega_d: Vector2::new(0.0, -20.0),
            limited: 0,
        };
        let bound = traction_window(&mut b, Vector2::new(10.0, -10.0), 0.08, 0.5);
        assert_eq!(bound, LIMITED_LEFT | LIMITED_RIGHT);
        assert!((b.omega_d.x - (10.0 * 0.92 - 0.5)).abs() < 1e-12);
        assert!((b.omega_d.y - (-10.0 / 0.92 - 0.5)).abs() < 1e-12);
    }

    #[test]
    fn bad_caps_are_refused() {
        use wmr_params::Params;
        assert!(cfg().check_ranges("velocity").is_ok());
        for bad in [
            VelocityConfig {
                max_compensation: 0.9,
                ..cfg()
            },
            VelocityConfig {
                slip_jump: -0.1,
                ..cfg()
            },
            VelocityConfig {
                slip_jump: f64::NAN,
                ..cfg()
            },
            VelocityConfig {
                max_wheel_speed: 0.0,
                ..cfg()
            },
            VelocityConfig {
                max_wheel_accel: f64::NAN,
                ..cfg()
            },
            VelocityConfig {
                slip_tau_s: -1.0,
                ..cfg()
            },
        ] {
            assert!(bad.check_ranges("velocity").is_err(), "{bad:?}");
        }
    }
}
