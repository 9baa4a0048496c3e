//! Unit tests of [`RobotLoop`]: the per-robot rules without a network, driven with the bytes
//! a base sends through the wire protocol ([`WireLoop`]).
use super::*;
use crate::base::wire::{Encoded, WireLoop};
use wmr_protocol::{decode, encode, sensor_valid, ReferenceSample};

fn sample(seq: u64) -> Vec<u8> {
    encode(&SensorSample {
        seq,
        t_ns: seq * 1_000_000,
        omega_l: 20.0,
        omega_r: 20.0,
        v: 1.0,
        x: 1.0,
        theta: 1.5,
        valid: sensor_valid::ALL,
        ..Default::default()
    })
}

fn reference(seq: u64) -> Vec<u8> {
    encode(&ReferenceSample {
        seq,
        t_ns: seq * 1_000_000,
        x_r: 1.0,
        theta_r: 1.5,
        v_r: 1.0,
        ..Default::default()
    })
}

fn torque(out: &Encoded) -> TorqueCommand {
    decode(out.torque.as_ref().expect("a torque")).unwrap()
}

#[test]
fn waits_for_a_reference_then_tracks() {
    let mut lp = WireLoop::new("r1", &ServiceConfig::default()).unwrap();
    let now = Instant::now();
    let t = torque(&lp.on_sensor(&sample(0), now));
    assert_eq!(
        (t.mode, t.tau_l, t.tau_r),
        (ControllerMode::Waiting, 0.0, 0.0)
    );
    lp.on_reference(&reference(1));
    let t = torque(&lp.on_sensor(&sample(1), now));
    assert_eq!(t.mode, ControllerMode::Tracking);
    assert_eq!(t.seq, 1);
}

#[test]
fn a_repeat_is_answered_idempotently_and_counted_as_a_duplicate() {
    let mut lp = WireLoop::new("r1", &ServiceConfig::default()).unwrap();
    let t0 = Instant::now();
    lp.on_reference(&reference(5));
    let first = lp.on_sensor(&sample(5), t0).torque.unwrap().to_vec();
    assert_eq!(
        decode::<TorqueCommand>(&first).unwrap().kind,
        CommandKind::Answer
    );
    // A lost answer: the base sends the same sample again, before and after the watchdog.
    let again = lp.on_sensor(&sample(5), t0).torque.unwrap().to_vec();
    assert_eq!(again, first, "the same command, byte for byte");
    let later = t0 + Duration::from_millis(50);
    let trip = torque(&lp.on_tick(later));
    assert_eq!(
        (trip.kind, trip.mode, trip.seq),
        (CommandKind::WatchdogStop, ControllerMode::SafeStop, 5)
    );
    assert_eq!(
        lp.mode(),
        (ControllerMode::SafeStop, ModeReason::SensorTimeout)
    );
    let again = lp.on_sensor(&sample(5), later).torque.unwrap().to_vec();
    assert_eq!(again, first, "still the answer, never the watchdog's zero");
    let c = lp.counters();
    assert_eq!((c.sensor_duplicate, c.sensor_accepted), (2, 1));
    assert_eq!(c.rejected_total(), 0, "a duplicate is not a rejection");
    // A restarted base from sequence 0 (and a restarted planner) is accepted.
    lp.on_reference(&reference(0));
    assert_eq!(lp.counters().reference_accepted, 2);
    let t = torque(&lp.on_sensor(&sample(0), later));
    assert_eq!(
        (t.kind, t.mode),
        (CommandKind::Answer, ControllerMode::Tracking)
    );
    assert_eq!(lp.watchdog_trips(), 1);
}

#[test]
fn a_refused_sample_is_answered_as_refused_garbage_is_only_counted() {
    let mut lp = WireLoop::new("r1", &ServiceConfig::default()).unwrap();
    let now = Instant::now();
    let nan = SensorSample {
        seq: 3,
        t_ns: 3_000_000,
        valid: sensor_valid::ALL,
        omega_l: f64::NAN,
        ..Default::default()
    };
    let r = torque(&lp.on_sensor(&encode(&nan), now));
    assert_eq!(
        (r.kind, r.seq, r.t_ns),
        (CommandKind::Refused, 3, 3_000_000)
    );
    assert_eq!((r.tau_l, r.tau_r), (0.0, 0.0));
    assert!(lp.on_sensor(b"not a payload at all", now).torque.is_none());
    assert!(lp.on_sensor(&sample(1)[..20], now).torque.is_none());
    let c = lp.counters();
    assert_eq!(
        (c.non_finite, c.bad_magic, c.truncated, c.sensor_accepted),
        (1, 1, 1, 0)
    );
    // A sample whose sequence goes back (not a repeat) is refused too.
    lp.on_reference(&reference(9));
    assert_eq!(
        torque(&lp.on_sensor(&sample(9), now)).kind,
        CommandKind::Answer
    );
    assert_eq!(
        torque(&lp.on_sensor(&sample(8), now)).kind,
        CommandKind::Refused
    );
    assert_eq!(lp.counters().stale_sequence, 1);
}

#[test]
fn references_ahead_of_the_clock_are_used_at_their_own_time() {
    let mut lp = WireLoop::new("r1", &ServiceConfig::default()).unwrap();
    let now = Instant::now();
    for k in 0..50 {
        lp.on_reference(&reference(k));
    }
    assert_eq!(lp.counters().reference_accepted, 50);
    for k in 0..50 {
        let t = torque(&lp.on_sensor(&sample(k), now));
        assert_eq!(
            (t.kind, t.mode),
            (CommandKind::Answer, ControllerMode::Tracking)
        );
        assert_eq!(lp.mode().1, ModeReason::None, "fresh at sample {k}");
    }
    // A reference not after the newest one held is refused (counted, not stored): by the
    // stream's window, before the track sees it.
    lp.on_reference(&encode(&ReferenceSample {
        seq: 60,
        t_ns: 10,
        ..Default::default()
    }));
    assert_eq!(lp.counters().stale_sequence, 1);
    assert_eq!(lp.counters().reference_accepted, 50);
}

#[test]
fn a_planner_re_sending_its_window_changes_nothing_and_is_no_rejection() {
    let mut lp = WireLoop::new("r1", &ServiceConfig::default()).unwrap();
    let now = Instant::now();
    for k in 0..100 {
        lp.on_reference(&reference(k));
    }
    for k in 0..=40 {
        lp.on_sensor(&sample(k), now);
    }
    let before = torque(&lp.on_sensor(&sample(41), now));
    // The link flapped: the planner sends its window again, from a robot time it saw a
    // little earlier (references 30..40 are passed, 41..99 held).
    for k in 30..100 {
        lp.on_reference(&reference(k));
    }
    let c = lp.counters();
    assert_eq!(c.rejected_total(), 0, "{c:?}");
    assert_eq!(c.reference_accepted, 170);
    // The track is unchanged: sample 41 repeated gets the same answer, the next tracks on.
    assert_eq!(torque(&lp.on_sensor(&sample(41), now)), before);
    assert_eq!(
        torque(&lp.on_sensor(&sample(42), now)).kind,
        CommandKind::Answer
    );
    // A "re-send" that differs from what is held is no repeat: refused, and the track kept.
    let forged = |seq: u64| {
        encode(&ReferenceSample {
            seq,
            t_ns: seq * 1_000_000,
            x_r: 5.0,
            ..Default::default()
        })
    };
    lp.on_reference(&forged(50));
    assert_eq!(lp.counters().stale_sequence, 1);
    assert_eq!(lp.counters().reference_accepted, 170);
}

#[test]
fn nothing_is_stepped_after_shutdown() {
    let mut lp = WireLoop::new("r1", &ServiceConfig::default()).unwrap();
    let now = Instant::now();
    lp.on_reference(&reference(1));
    assert!(lp.on_sensor(&sample(1), now).torque.is_some());
    let stop = torque(&lp.on_shutdown());
    assert_eq!(
        (stop.kind, stop.mode, stop.tau_l),
        (CommandKind::ShutdownStop, ControllerMode::SafeStop, 0.0)
    );
    let late = lp.on_sensor(&sample(2), now);
    assert!(late.torque.is_none() && late.slip.is_none());
    assert!(lp.on_tick(now + Duration::from_secs(1)).torque.is_none());
    assert_eq!(lp.counters().sensor_accepted, 1);
}

#[test]
fn a_restarted_base_drops_the_old_clocks_references_and_takes_the_planners_new_ones() {
    let mut lp = WireLoop::new("r1", &ServiceConfig::default()).unwrap();
    let t0 = Instant::now();
    for k in 3000..3100 {
        lp.on_reference(&reference(k));
    }
    assert_eq!(
        torque(&lp.on_sensor(&sample(3000), t0)).mode,
        ControllerMode::Tracking
    );
    // The base restarts: the watchdog trips, then its clock starts again at 0. The references
    // on the old clock are dropped (no tracking of a 3 s old path), and the planner's
    // restarted sequence, which follows the new clock, is taken.
    let later = t0 + Duration::from_millis(50);
    assert_eq!(torque(&lp.on_tick(later)).kind, CommandKind::WatchdogStop);
    let t = torque(&lp.on_sensor(&sample(0), later));
    assert_eq!(
        (t.mode, t.kind),
        (ControllerMode::Waiting, CommandKind::Answer)
    );
    lp.on_reference(&reference(0));
    lp.on_reference(&reference(1));
    assert_eq!(lp.counters().stale_sequence, 0);
    assert_eq!(
        torque(&lp.on_sensor(&sample(1), later)).mode,
        ControllerMode::Tracking
    );
}

#[test]
fn velocity_mode_answers_with_wheel_speeds_and_stops_at_zero_speed() {
    let mut config = ServiceConfig::default();
    config.controller.mode = wmr_control::OutputMode::Velocity;
    let mut lp = WireLoop::new("r1", &config).unwrap();
    assert!(lp.velocity_output());
    let now = Instant::now();
    let w = |out: &Encoded| -> WheelSpeedCommand {
        decode(out.torque.as_ref().expect("a command")).expect("a WheelSpeedCommand")
    };
    let waiting = w(&lp.on_sensor(&sample(0), now));
    assert_eq!(
        (waiting.mode, waiting.omega_d_l, waiting.omega_d_r),
        (ControllerMode::Waiting, 0.0, 0.0)
    );
    lp.on_reference(&reference(1));
    let answer = w(&lp.on_sensor(&sample(1), now));
    assert_eq!((answer.kind, answer.seq), (CommandKind::Answer, 1));
    assert_eq!(answer.mode, ControllerMode::Tracking);
    // The reference asks 1 m/s straight ahead: 20 rad/s a wheel, near what the kinematic loop
    // asks with the robot on the reference.
    assert!((answer.omega_d_l - 20.0).abs() < 2.0, "{answer:?}");
    assert!(Limits::default().check_wheel_speed_command(&answer).is_ok());
    // A torque decoder refuses the bytes: the base cannot mistake them for a torque.
    assert!(decode::<TorqueCommand>(&lp.on_sensor(&sample(1), now).torque.unwrap()).is_err());
    let trip = w(&lp.on_tick(now + Duration::from_millis(50)));
    assert_eq!(
        (trip.kind, trip.mode, trip.omega_d_l, trip.omega_d_r),
        (
            CommandKind::WatchdogStop,
            ControllerMode::SafeStop,
            0.0,
            0.0
        )
    );
    let stop = w(&lp.on_shutdown());
    assert_eq!(
        (stop.kind, stop.omega_d_l),
        (CommandKind::ShutdownStop, 0.0)
    );
}
