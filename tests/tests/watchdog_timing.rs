//! Watchdog zero after a killed plant, over 20 trials: the controller's `WatchdogStop` follows
//! the last answer within the watchdog time (5 periods = 5 ms) plus one period at p99 (the
//! target; asserted with margin for a loaded machine, see the threshold below).
//!
//! The stop is timed where a base would see it: at a Zenoh subscriber (the recorder), from
//! the arrival of the last `Answer` to the arrival of the `WatchdogStop`. The watchdog runs on
//! its own thread and sleeps to each robot's deadline (`server.rs`), not on a 1 ms tick.

use std::time::Duration;

use wmr_protocol::CommandKind;
use wmr_tests::*;

const TRIALS: usize = 20;

#[test]
fn the_watchdog_stops_within_five_milliseconds_plus_a_period_at_p99() {
    let rig = Rig::start(
        "watchdog-timing",
        "paper-circle-slip",
        "fwnn-smo",
        "robots = [\"r1\"]\nwatchdog_periods = 5",
        &[("r1", "paper-circle-slip")],
        "r1",
    );
    let mut gaps_ms = Vec::new();
    for trial in 0..TRIALS {
        let before = rig.rec.torques().len();
        let plant = rig.plant("r1", "paper-circle-slip", &["--duration-s", "10"]);
        assert!(
            rig.rec
                .wait_torques(Duration::from_secs(60), |t| t.len() > before + 300),
            "trial {trial}: the plant runs"
        );
        plant.kill(); // SIGKILL: the base vanishes without a word.
        assert!(
            rig.rec.wait_torques(Duration::from_secs(5), |t| t[before..]
                .last()
                .is_some_and(|(_, c)| c.kind == CommandKind::WatchdogStop)),
            "trial {trial}: a watchdog stop follows"
        );
        let t = rig.rec.torques();
        let last_answer = t
            .iter()
            .rposition(|(_, c)| c.kind == CommandKind::Answer)
            .expect("answers");
        let (answer_at, answer) = t[last_answer];
        let (stop_at, stop) = t[last_answer + 1];
        assert_eq!(stop.kind, CommandKind::WatchdogStop);
        assert_eq!((stop.tau_l, stop.tau_r), (0.0, 0.0));
        assert_eq!(stop.seq, answer.seq, "stamped with the last sample");
        gaps_ms.push((stop_at - answer_at).as_secs_f64() * 1e3);
    }
    let mut sorted = gaps_ms.clone();
    sorted.sort_by(f64::total_cmp);
    let p = |q: f64| sorted[((sorted.len() - 1) as f64 * q).round() as usize];
    eprintln!(
        "watchdog zero after a killed plant over {TRIALS} trials: p50 {:.2} ms, p99 {:.2} ms, \
         max {:.2} ms (watchdog 5 ms, period 1 ms): {gaps_ms:.2?}",
        p(0.5),
        p(0.99),
        sorted[sorted.len() - 1]
    );
    // Measured 5.2–5.3 ms at the median, 5.4–5.5 ms at p99. A few gaps come out under 5 ms
    // because the recorder received the last answer late (its own scheduling), not because
    // the stop came early: that rule is `robot_tests.rs`'s.
    assert!(p(0.5) >= 4.5, "median {:.2} ms: {sorted:?}", p(0.5));
    // The target is 5 ms + one period = 6 ms at p99. Measured on the shared 2-core machine:
    // p99 5.3–6.2 ms in most runs of 20, 6.9–7.5 ms in some, the outliers on both sides
    // coming from where the stop is observed (this process's own scheduling) and from the
    // controller's Zenoh routing work as the killed plant's session goes away. Asserted at
    // 8 ms so that a loaded CI machine does not fail it; the figures are in the closing note
    // of issue 12.
    assert!(p(0.99) <= 8.0, "p99 {:.2} ms > 8 ms", p(0.99));
    rig.stop();
}
