//! What the robot's loop sends: the `Answer` to a stepped sample, the stops (refused,
//! watchdog, shutdown: zero torque or zero wheel speed), the slip estimate and the status.

use wmr_control::ControlOutput;
use wmr_protocol::{
    slip_flags, CommandKind, ControllerMode, ControllerStatus, SensorSample, SlipEstimate,
    TorqueCommand, WheelSpeedCommand,
};

use super::{Command, Outgoing, RobotLoop};

impl RobotLoop {
    /// The `Answer` to an accepted sample in the mode just set: the step's command while
    /// tracking, zero in every other mode.
    pub(super) fn answer(&self, sample: &SensorSample, out: &ControlOutput) -> Command {
        let tracking = self.mode == ControllerMode::Tracking;
        if self.velocity {
            let w = if tracking { out.omega_d } else { [0.0, 0.0] };
            Command::WheelSpeed(WheelSpeedCommand {
                seq: sample.seq,
                t_ns: sample.t_ns,
                omega_d_l: w[0],
                omega_d_r: w[1],
                limited: if tracking { out.wheel_limited } else { 0 },
                mode: self.mode,
                kind: CommandKind::Answer,
            })
        } else {
            let tau = if tracking { out.tau } else { [0.0, 0.0] };
            Command::Torque(TorqueCommand {
                seq: sample.seq,
                t_ns: sample.t_ns,
                tau_l: tau[0],
                tau_r: tau[1],
                saturated: if tracking { out.saturated } else { 0 },
                mode: self.mode,
                kind: CommandKind::Answer,
            })
        }
    }

    /// The slip estimate of a step (held while waiting for a reference).
    pub(super) fn slip_estimate(&self, sample: &SensorSample, out: &ControlOutput) -> SlipEstimate {
        SlipEstimate {
            seq: sample.seq,
            t_ns: sample.t_ns,
            i_hat_l: out.i_hat[0],
            i_hat_r: out.i_hat[1],
            s1: out.s_obs[0],
            s2: out.s_obs[1],
            v_lat_hat: out.v_lat_hat,
            flags: if self.mode == ControllerMode::Waiting {
                out.slip_flags | slip_flags::HELD_LEFT | slip_flags::HELD_RIGHT
            } else {
                out.slip_flags
            },
        }
    }

    /// The `Refused` command for a sample that decoded but was not stepped.
    pub(super) fn refused(&self, sample: &SensorSample) -> Outgoing {
        Outgoing {
            command: Some(self.stop(CommandKind::Refused, sample.seq, sample.t_ns)),
            ..Outgoing::default()
        }
    }

    /// The status message as a value.
    pub fn status(&self) -> ControllerStatus {
        let last = self.last_sample.unwrap_or_default();
        let o = &self.last_output;
        ControllerStatus {
            seq: last.seq,
            t_ns: last.t_ns,
            mode: self.mode,
            reason: self.reason,
            x_e: o.x_e,
            y_e: o.y_e,
            theta_e: o.theta_e,
            s_l: o.s[0],
            s_r: o.s[1],
            u_hat_l: o.u_hat[0],
            u_hat_r: o.u_hat[1],
            ref_delay_s: o.ref_delay_s,
            compute_ns: self.compute_ns,
            watchdog_trips: self.watchdog_trips,
            counters: self.counters,
        }
    }

    /// A zero-torque (zero wheel speed, output mode `velocity`) command of a non-answer
    /// `kind` for sample (`seq`, `t_ns`).
    pub(super) fn stop(&self, kind: CommandKind, seq: u64, t_ns: u64) -> Command {
        if self.velocity {
            return Command::WheelSpeed(WheelSpeedCommand {
                seq,
                t_ns,
                omega_d_l: 0.0,
                omega_d_r: 0.0,
                limited: 0,
                mode: self.mode,
                kind,
            });
        }
        Command::Torque(TorqueCommand {
            seq,
            t_ns,
            tau_l: 0.0,
            tau_r: 0.0,
            saturated: 0,
            mode: self.mode,
            kind,
        })
    }

    /// The status now, restarting the count to the next one.
    pub(super) fn take_status(&mut self) -> ControllerStatus {
        self.since_status = 0;
        self.status()
    }
}
