//! Example messages and helpers shared by the protocol's integration tests.
// Each test crate compiles this module and uses only part of it.
#![allow(dead_code)]

use serde_json::Value;
use wmr_protocol::*;

/// Decodes any payload (kind from its header) into the JSON form of its message.
pub fn decode_as_json(bytes: &[u8]) -> Result<Value, DecodeError> {
    let kind = peek_header(bytes)?.kind;
    fn j<M: WireMessage>(b: &[u8]) -> Result<Value, DecodeError> {
        Ok(serde_json::to_value(decode::<M>(b)?).expect("messages are plain data"))
    }
    match kind {
        MessageKind::SensorSample => j::<SensorSample>(bytes),
        MessageKind::ReferenceSample => j::<ReferenceSample>(bytes),
        MessageKind::TorqueCommand => j::<TorqueCommand>(bytes),
        MessageKind::SlipEstimate => j::<SlipEstimate>(bytes),
        MessageKind::ControllerStatus => j::<ControllerStatus>(bytes),
        MessageKind::PlantTruth => j::<PlantTruth>(bytes),
        MessageKind::WheelSpeedCommand => j::<WheelSpeedCommand>(bytes),
    }
}

/// One representative value of every message kind, with distinct non-trivial numbers in
/// every field so that a decoder that mixes fields up cannot pass.
pub fn examples() -> Vec<(&'static str, Vec<u8>, serde_json::Value)> {
    fn entry<M: WireMessage + serde::Serialize>(
        name: &'static str,
        m: &M,
    ) -> (&'static str, Vec<u8>, serde_json::Value) {
        (name, encode(m), serde_json::to_value(m).unwrap())
    }
    vec![
        entry(
            "sensor_sample",
            &SensorSample {
                seq: 1234,
                t_ns: 1_234_000_000,
                omega_l: 18.25,
                omega_r: -21.5,
                yaw_rate: 0.998,
                x: 0.5403023058681398,
                y: 0.8414709848078965,
                theta: 2.5707963267948966,
                v: 1.0009765625,
                tau_meas_l: 0.4375,
                tau_meas_r: -0.0625,
                valid: sensor_valid::ALL,
            },
        ),
        entry(
            "sensor_sample_measured_torque",
            &SensorSample {
                seq: 42,
                t_ns: 42_000_000,
                omega_l: -3.75,
                omega_r: 4.125,
                yaw_rate: 0.0,
                x: 0.0,
                y: 0.0,
                theta: 0.0,
                v: 0.0,
                tau_meas_l: -1.25,
                tau_meas_r: 2.5,
                valid: sensor_valid::ENCODERS | sensor_valid::MEASURED_TORQUE,
            },
        ),
        entry(
            "sensor_sample_partial",
            &SensorSample {
                seq: 7,
                t_ns: 7_000_000,
                omega_l: 20.0,
                omega_r: 20.5,
                yaw_rate: 0.0,
                x: 0.0,
                y: 0.0,
                theta: 0.0,
                v: 0.0,
                tau_meas_l: 0.0,
                tau_meas_r: 0.0,
                valid: sensor_valid::ENCODERS | sensor_valid::YAW_RATE,
            },
        ),
        entry(
            "reference_sample",
            &ReferenceSample {
                seq: 99,
                t_ns: 99_000_000,
                x_r: 0.995004165278026,
                y_r: 0.0998334166468282,
                theta_r: 1.6707963267948966,
                v_r: 1.0,
                w_r: 1.0,
                v_r_dot: -0.125,
                w_r_dot: 0.0625,
            },
        ),
        entry(
            "torque_command",
            &TorqueCommand {
                seq: 1234,
                t_ns: 1_234_000_000,
                tau_l: std::f64::consts::FRAC_1_SQRT_2,
                tau_r: -5.0,
                saturated: saturation::RIGHT,
                mode: ControllerMode::Tracking,
                kind: CommandKind::Answer,
            },
        ),
        entry(
            "torque_command_waiting",
            &TorqueCommand {
                seq: 3,
                t_ns: 3_000_000,
                tau_l: 0.0,
                tau_r: 0.0,
                saturated: 0,
                mode: ControllerMode::Waiting,
                kind: CommandKind::Answer,
            },
        ),
        entry(
            "torque_command_refused",
            &TorqueCommand {
                seq: 1235,
                t_ns: 1_235_000_000,
                tau_l: 0.0,
                tau_r: 0.0,
                saturated: 0,
                mode: ControllerMode::Tracking,
                kind: CommandKind::Refused,
            },
        ),
        entry(
            "torque_command_watchdog_stop",
            &TorqueCommand {
                seq: 4321,
                t_ns: 4_321_000_000,
                tau_l: 0.0,
                tau_r: 0.0,
                saturated: 0,
                mode: ControllerMode::SafeStop,
                kind: CommandKind::WatchdogStop,
            },
        ),
        entry(
            "torque_command_shutdown_stop",
            &TorqueCommand {
                seq: 9000,
                t_ns: 9_000_000_000,
                tau_l: 0.0,
                tau_r: 0.0,
                saturated: 0,
                mode: ControllerMode::SafeStop,
                kind: CommandKind::ShutdownStop,
            },
        ),
        entry(
            "wheel_speed_command",
            &WheelSpeedCommand {
                seq: 1234,
                t_ns: 1_234_000_000,
                omega_d_l: 24.287_109_375,
                omega_d_r: -28.75,
                limited: wheel_speed_limit::LEFT,
                mode: ControllerMode::Tracking,
                kind: CommandKind::Answer,
            },
        ),
        entry(
            "wheel_speed_command_watchdog_stop",
            &WheelSpeedCommand {
                seq: 4321,
                t_ns: 4_321_000_000,
                omega_d_l: 0.0,
                omega_d_r: 0.0,
                limited: 0,
                mode: ControllerMode::SafeStop,
                kind: CommandKind::WatchdogStop,
            },
        ),
        entry(
            "slip_estimate",
            &SlipEstimate {
                seq: 6000,
                t_ns: 6_000_000_000,
                i_hat_l: 0.2998046875,
                i_hat_r: -0.09765625,
                s1: -1.5e-5,
                s2: 2.25e-6,
                v_lat_hat: -0.0125,
                flags: slip_flags::HELD_RIGHT | slip_flags::TRACTION_LEFT | slip_flags::SPIN_LEFT,
            },
        ),
        entry(
            "controller_status",
            &ControllerStatus {
                seq: 8000,
                t_ns: 8_000_000_000,
                mode: ControllerMode::Tracking,
                reason: ModeReason::TractionLimited,
                x_e: 1.5e-5,
                y_e: -2.5e-5,
                theta_e: 3.0e-4,
                s_l: -0.01,
                s_r: 0.02,
                u_hat_l: 0.125,
                u_hat_r: -0.25,
                ref_delay_s: 0.375,
                compute_ns: 1830,
                watchdog_trips: 2,
                counters: MessageCounters {
                    sensor_accepted: 8001,
                    reference_accepted: 8002,
                    sensor_duplicate: 11,
                    truncated: 1,
                    oversize: 2,
                    bad_magic: 3,
                    bad_version: 4,
                    wrong_kind: 5,
                    malformed: 6,
                    non_finite: 7,
                    out_of_range: 8,
                    reserved_bits: 10,
                    stale_sequence: 9,
                },
            },
        ),
        entry(
            "plant_truth",
            &PlantTruth {
                seq: 8000,
                t_ns: 8_000_000_000,
                x: -0.1455000338086135,
                y: 0.9893582466233818,
                theta: 9.566370614359172,
                v: 1.0,
                w: 1.0,
                i_l: 0.3,
                i_r: 0.2,
                tau_d_l: 0.09893582466233818,
                tau_d_r: -0.014550003380861352,
                tau_l: 1.25,
                tau_r: -0.5,
                v_lat: 0.0078125,
                mu_l: 0.3,
                mu_r: 0.8,
            },
        ),
    ]
}
