"""The plant's boundary with the wire: its signals as protocol messages (the dashboard's
dataclasses and codec, `wmr_dashboard`), and what a base checks of a received command
(`Limits::check_command` of protocol/README.md, default limits).
"""

from __future__ import annotations

import math

from wmr_dashboard.messages import (CommandKind, ControllerMode, PlantTruth, SensorSample,
                                    TorqueCommand)

from .plant import Step

MAX_TORQUE = 10000.0  # limits.max_torque [N·m]
SATURATION_BITS = 0b11  # saturation::LEFT | RIGHT; the other bits are reserved


def sensor_sample(step: Step) -> SensorSample | None:
    """The sensor sample that reaches the controller in one period (`Step.sent`, under its own
    sequence number `Step.sent_k` and stamp), or None when the link delivers nothing. The
    measured torque and its valid bit are set only under `[plant.actuator] report_torque`."""
    m = step.sent
    if m is None:
        return None
    return SensorSample(seq=step.sent_k, t_ns=m.t_ns, omega_l=m.omega_l, omega_r=m.omega_r,
                        yaw_rate=m.yaw_rate, x=m.x, y=m.y, theta=m.theta, v=m.v,
                        tau_meas_l=m.tau_meas_l, tau_meas_r=m.tau_meas_r, valid=m.valid)


def plant_truth(step: Step) -> PlantTruth:
    """The truth of one period, at its true instant k·dt (no disturbance torque: τ_d = 0)."""
    t = step.truth
    return PlantTruth(seq=step.k, t_ns=t.t_ns, x=t.x, y=t.y, theta=t.theta, v=t.v, w=t.w,
                      i_l=t.slip[0], i_r=t.slip[1], tau_d_l=0.0, tau_d_r=0.0,
                      tau_l=t.tau_prev[0], tau_r=t.tau_prev[1], v_lat=t.v_lat,
                      mu_l=t.mu[0], mu_r=t.mu[1])


def check_command(cmd: TorqueCommand) -> str | None:
    """Why a base must drop this command, or None if it may use it."""
    for name, tau in (("tau_l", cmd.tau_l), ("tau_r", cmd.tau_r)):
        if not math.isfinite(tau):
            return f"{name} not finite"
        if abs(tau) > MAX_TORQUE:
            return f"|{name}| {tau} > max_torque {MAX_TORQUE}"
    if cmd.saturated & ~SATURATION_BITS:
        return f"reserved saturated bits {cmd.saturated:#x}"
    zero = cmd.tau_l == 0.0 and cmd.tau_r == 0.0
    if cmd.kind is not CommandKind.Answer and (not zero or cmd.saturated):
        return f"{cmd.kind.name} with torque or saturation"
    if cmd.kind is CommandKind.Answer and cmd.mode is not ControllerMode.Tracking and not zero:
        return f"Answer in mode {cmd.mode.name} with torque"
    if cmd.kind in (CommandKind.WatchdogStop, CommandKind.ShutdownStop) \
            and cmd.mode is not ControllerMode.SafeStop:
        return f"{cmd.kind.name} outside SafeStop"
    return None
