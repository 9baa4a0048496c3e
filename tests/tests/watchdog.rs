//! Kill the plant mid-run: the controller publishes a `WatchdogStop` (zero torque, never
//! mistaken for an answer) within the watchdog time and its status says why; start a plant
//! again: control resumes on track.

use std::time::Duration;

use wmr_protocol::{CommandKind, ControllerMode, ModeReason};
use wmr_tests::*;

#[test]
fn plant_loss_trips_the_watchdog_and_a_new_plant_resumes_control() {
    let rig = Rig::start(
        "watchdog",
        "paper-circle-slip",
        "fwnn-smo",
        "robots = [\"r1\"]\nwatchdog_periods = 5",
        &[("r1", "paper-circle-slip")],
        "r1",
    );
    let plant = rig.plant("r1", "paper-circle-slip", &[]);
    assert!(
        rig.rec
            .wait_torques(Duration::from_secs(30), |t| t.len() > 3000),
        "the plant runs"
    );
    plant.kill(); // SIGKILL: the base vanishes without a word.
    assert!(
        rig.rec.wait_torques(Duration::from_secs(2), |t| t
            .last()
            .is_some_and(|(_, c)| c.kind == CommandKind::WatchdogStop)),
        "a watchdog stop follows"
    );
    let t = rig.rec.torques();
    // On a loaded machine a slow lockstep plant may trip the watchdog during the run too;
    // the trip that matters is the one after the last answer.
    let last_answer = t
        .iter()
        .rposition(|(_, c)| c.kind == CommandKind::Answer)
        .expect("answers");
    let (last_at, last) = t[last_answer];
    let (stop_at, stop) = t[last_answer + 1];
    assert_eq!(stop.kind, CommandKind::WatchdogStop);
    assert_eq!(stop.mode, ControllerMode::SafeStop);
    assert_eq!(
        (stop.seq, stop.t_ns),
        (last.seq, last.t_ns),
        "stamped with the last sample"
    );
    assert_eq!((stop.tau_l, stop.tau_r), (0.0, 0.0));
    let gap_ms = (stop_at - last_at).as_secs_f64() * 1e3;
    let loop_p99 = quantile(&answer_gaps_ms(&t[..=last_answer]), 0.99);
    eprintln!(
        "watchdog: stop {gap_ms:.1} ms after the last answer (watchdog 5 ms); the loop's answer \
         gaps p99 {loop_p99:.3} ms; load {}",
        loadavg()
    );
    // The stop follows the last answer after the 5 ms watchdog plus a wake-up, the
    // controller's other work and a delivery (derived in `watchdog_timing.rs`, where 20
    // trials measured at most 7.5 ms on the quiet 2-core machine, loop p99 0.3–0.5 ms). One
    // trial here, so twice that worst case, plus twice the loop's own p99 answer gap of this
    // run for the wake-up and delivery on a loaded machine.
    let bound = 15.0 + 2.0 * loop_p99;
    assert!(gap_ms <= bound, "stop after {gap_ms:.2} ms > {bound:.2} ms");
    // The status at the trip says why (published with the stop, waited for, not slept on).
    let deadline = std::time::Instant::now() + Duration::from_secs(2);
    let status = loop {
        let s = rig.rec.statuses();
        if let Some((_, st)) = s
            .last()
            .filter(|(_, st)| st.mode == ControllerMode::SafeStop)
        {
            break *st;
        }
        assert!(std::time::Instant::now() < deadline, "a safe-stop status");
        std::thread::sleep(Duration::from_millis(5));
    };
    assert_eq!(status.reason, ModeReason::SensorTimeout);
    assert!(status.watchdog_trips >= 1);

    // A new plant (a restarted base: sequence numbers and time from zero again).
    let before = rig.rec.torques().len();
    let run = finish_plant(
        rig.plant("r1", "paper-circle-slip", &["--duration-s", "4"]),
        Duration::from_secs(120),
    );
    assert!(run.success(), "second plant failed: {}", run.stdout);
    let s = json(&rig.evaluate("r1", "paper-circle-slip", "fwnn-smo", &run));
    assert_eq!(s["diverged"], false);
    // Measured 3.8e-6 m / 4.8e-6 rad over t ≥ 2 s of the 4 s run (the new base's clock
    // restart resets the controller, whose 0.2 s soft start leaves a decaying transient): ~3×.
    assert!(num(&s, "max_abs.y_e") < 1.1e-5, "{s}");
    assert!(num(&s, "max_abs.theta_e") < 1.5e-5, "{s}");
    let answers = rig.rec.torques()[before..]
        .iter()
        .filter(|(_, c)| c.kind == CommandKind::Answer && c.mode == ControllerMode::Tracking)
        .count();
    // The first samples of the new base come with its new clock, before the planner (which
    // learns that clock from the same samples) has re-sent the reference: those are answered
    // `Waiting` (zero torque). Measured: 2 of 4000.
    eprintln!("restarted base: {answers} of 4000 samples answered while tracking; {s}");
    assert!(answers >= 3990, "{answers} tracking answers");
    rig.stop();
}
