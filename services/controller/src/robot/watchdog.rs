//! The robot loop's side of the watchdog, stalls and shutdown: the safe stop when sensor
//! samples stop, the status kept up while stopped, and the final stop.

use std::time::{Duration, Instant};

use wmr_protocol::{CommandKind, ControllerMode, ModeReason};

use super::{Outgoing, RobotLoop};

impl RobotLoop {
    /// Watchdog check at wall time `now`. Enters safe-stop (and returns a `WatchdogStop` zero
    /// torque and a status to publish) when sensor samples have stopped for longer than the
    /// watchdog time. While in safe-stop, returns a status every `status_every` control
    /// periods' worth of calls so observers keep seeing why.
    pub fn on_tick(&mut self, now: Instant) -> Outgoing {
        if self.stopped {
            return Outgoing::default();
        }
        let Some(last_at) = self.last_sample_at else {
            return Outgoing::default();
        };
        let silent = now.saturating_duration_since(last_at) > self.watchdog;
        if silent && self.mode != ControllerMode::SafeStop {
            self.mode = ControllerMode::SafeStop;
            self.reason = ModeReason::SensorTimeout;
            self.watchdog_trips += 1;
            // A restarted base or planner may begin again from sequence 0 (but a
            // retransmission of the last sample is still a duplicate).
            self.sensor_restart_allowed = true;
            self.reference_restart_allowed = true;
            let last = self.last_sample.unwrap_or_default();
            tracing::warn!(robot = %self.robot, last_seq = last.seq, "sensor watchdog: safe-stop, zero torque");
            return Outgoing {
                command: Some(self.stop(CommandKind::WatchdogStop, last.seq, last.t_ns)),
                status: Some(self.take_status()),
                ..Outgoing::default()
            };
        }
        if self.mode == ControllerMode::SafeStop {
            self.since_status += 1;
            if self.since_status >= self.status_every {
                return Outgoing {
                    status: Some(self.take_status()),
                    ..Outgoing::default()
                };
            }
        }
        Outgoing::default()
    }

    /// When [`RobotLoop::on_tick`] must next run for the watchdog to trip on time: the last
    /// sample's arrival plus the watchdog time, while not already in safe-stop.
    pub fn watchdog_deadline(&self) -> Option<Instant> {
        if self.stopped || self.mode == ControllerMode::SafeStop {
            return None;
        }
        self.last_sample_at.map(|t| t + self.watchdog)
    }

    /// The watchdog thread woke `late` after it was due: this process was frozen or starved.
    /// Counted and logged. What the stall means for the control state is the plant clock's
    /// to say: the samples queued meanwhile are dropped as a backlog, and the next accepted
    /// one shows a gap on the plant clock, which resets the dynamic state (soft start from
    /// zero torque) if it is longer than max(watchdog, `controller.dt_max`). A starved
    /// controller under a lockstep simulator, whose clock waited for it, resets nothing.
    pub fn on_stall(&mut self, late: Duration) {
        self.stalls += 1;
        self.sample_age.on_stall();
        if let Some(suppressed) = self.logs.stall.allow(Instant::now()) {
            tracing::warn!(robot = %self.robot, late_ms = late.as_secs_f64() * 1e3, stalls = self.stalls, suppressed, "controller stalled (frozen or starved)");
        }
    }

    /// Stalls noticed since start.
    pub fn stalls(&self) -> u64 {
        self.stalls
    }

    /// Stops the loop for good: the final `ShutdownStop` zero torque and status. No sample is
    /// stepped after it.
    pub fn on_shutdown(&mut self) -> Outgoing {
        self.stopped = true;
        self.mode = ControllerMode::SafeStop;
        self.reason = ModeReason::Shutdown;
        let last = self.last_sample.unwrap_or_default();
        Outgoing {
            command: Some(self.stop(CommandKind::ShutdownStop, last.seq, last.t_ns)),
            status: Some(self.take_status()),
            ..Outgoing::default()
        }
    }
}
