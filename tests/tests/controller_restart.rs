//! kill -9 the controller mid-run and start it again: the lockstep plant keeps re-sending the
//! sample it waits for, the new controller picks the run up, and the run finishes on track.
//! With a checkpoint (warm start) the errors right after the restart are far smaller than
//! without (cold start).

use std::time::Duration;

use wmr_protocol::{CommandKind, ControllerMode};
use wmr_tests::*;

const KILL_AT_SEQ: u64 = 9_000;
const WINDOW: usize = 3_000;

struct Restarted {
    summary: serde_json::Value,
    kill_seq: u64,
    /// max |y_e|, max |θ_e| over the WINDOW periods after the kill.
    after: (f64, f64),
}

fn run_with_restart(tag: &str, warm: bool) -> Restarted {
    let ckpt = std::env::temp_dir().join(format!("wmr-ckpt-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&ckpt);
    let mut rig = Rig::start(
        &format!("restart-{tag}"),
        "paper-circle-slip",
        "fwnn-smo",
        &format!(
            "robots = [\"r1\"]\ncheckpoint_dir = {:?}\ncheckpoint_period_s = 0.05",
            ckpt.to_str().unwrap()
        ),
        &[("r1", "paper-circle-slip")],
        "r1",
    );
    let plant = rig.plant("r1", "paper-circle-slip", &["--timeout-s", "30"]);
    assert!(
        rig.rec.wait_torques(Duration::from_secs(60), |t| t
            .last()
            .is_some_and(|(_, c)| c.seq >= KILL_AT_SEQ)),
        "the run reaches the kill point"
    );
    // Kill right after a checkpoint of the kill point is on disk. The periodic write (every
    // 0.05 s of wall time, fsync'ed) lags the lockstep run, which goes several times faster
    // than real time: on a loaded machine the newest checkpoint at the kill was seconds of
    // robot time old (before the left wheel's slip began at 6 s) and the warm start was
    // no better than a cold one. The test is about restarting from a checkpoint, so it waits
    // for one (the plant keeps running meanwhile; `kill_seq` below is the real kill point).
    let file = ckpt.join("r1.fwnn.json");
    let dated = |f: &std::path::Path| -> Option<u64> {
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(f).ok()?).ok()?;
        v["t_ns"].as_u64()
    };
    let deadline = std::time::Instant::now() + Duration::from_secs(30);
    while dated(&file).is_none_or(|t| t < KILL_AT_SEQ * 1_000_000) {
        assert!(
            std::time::Instant::now() < deadline,
            "a checkpoint of t ≥ {KILL_AT_SEQ} ms within 30 s (newest: {:?} ns)",
            dated(&file)
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    rig.controller.take().expect("controller").kill();
    let kill_seq = rig
        .rec
        .torques()
        .iter()
        .rev()
        .find(|(_, c)| c.kind == CommandKind::Answer)
        .expect("answers")
        .1
        .seq;
    assert!(
        ckpt.join("r1.fwnn.json").exists(),
        "a periodic checkpoint was written before the crash"
    );
    if !warm {
        std::fs::remove_dir_all(&ckpt).unwrap();
    }
    rig.restart_controller("r1");
    let run = finish_plant(plant, Duration::from_secs(240));
    assert!(
        run.success(),
        "plant run failed after restart ({:?}): {}",
        run.status,
        run.stdout
    );
    let plant_json = run.summary.clone().expect("plant JSON");
    assert!(
        num(&plant_json, "loop.retransmits") >= 1.0,
        "the waiting sample was sent again"
    );
    let not_tracking = rig
        .rec
        .torques()
        .iter()
        .filter(|(_, c)| c.kind == CommandKind::Answer && c.mode != ControllerMode::Tracking)
        .count();
    assert_eq!(
        not_tracking, 0,
        "the restarted controller waited for the planner's window before taking samples"
    );
    let (summary, eval) = rig.evaluator("r1", "paper-circle-slip", "fwnn-smo", &run);
    let errors = eval.errors();
    let after = errors
        .iter()
        .skip(kill_seq as usize)
        .take(WINDOW)
        .fold((0.0f64, 0.0f64), |m, e| {
            (m.0.max(e.y_e.abs()), m.1.max(e.theta_e.abs()))
        });
    rig.stop();
    let _ = std::fs::remove_dir_all(&ckpt);
    Restarted {
        summary: json(&summary),
        kill_seq,
        after,
    }
}

#[test]
fn a_killed_controller_restarts_and_the_run_finishes_on_track() {
    let warm = run_with_restart("warm", true);
    let cold = run_with_restart("cold", false);
    for r in [&warm, &cold] {
        let s = &r.summary;
        assert_eq!(s["diverged"], false);
        assert_eq!(num(s, "steps"), 20_000.0);
        // The cold restart is the worse: measured x_e 1.0e-4 m, y_e 7.3e-5 m and θ_e
        // 1.04e-3 rad (its torque ramps in over the 0.2 s soft start; before the soft start:
        // 1.0e-3 m, 2.0e-5 m, 3.0e-4 rad); ~3×.
        assert!(num(s, "max_abs.x_e") <= 3e-3, "{s}");
        assert!(num(s, "max_abs.y_e") <= 2.2e-4, "{s}");
        assert!(num(s, "max_abs.theta_e") <= 3e-3, "{s}");
    }
    eprintln!(
        "restart at seq {} (warm) / {} (cold): max |y_e| after {:.3e} / {:.3e} m, max |θ_e| after {:.3e} / {:.3e} rad",
        warm.kill_seq, cold.kill_seq, warm.after.0, cold.after.0, warm.after.1, cold.after.1
    );
    assert!(
        warm.after.0 * 5.0 < cold.after.0 && warm.after.1 * 5.0 < cold.after.1,
        "warm restart not better than cold: y_e {:.3e} / {:.3e}, θ_e {:.3e} / {:.3e}",
        warm.after.0,
        cold.after.0,
        warm.after.1,
        cold.after.1
    );
}
