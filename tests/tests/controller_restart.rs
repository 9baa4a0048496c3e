//! `kill -9` the controller mid-run and start it again: the plant's lockstep run picks up
//! (it sends the waiting sample again), finishes within the tracking thresholds, and the
//! restarted controller reloads the checkpoint (FWNN weights, slip prior, e_I prior when fresh:
//! docs/control.md, "Checkpoint and warm start"). The tracking error after a restart from the
//! checkpoint is lower than after a cold restart.

use std::path::Path;
use std::time::Duration;

use wmr_tests::*;

/// Step at which the controller is killed: t = 9 s, both wheels slipping.
const KILL_AT_SEQ: u64 = 9_000;
/// Window after the restart over which errors are compared [steps].
const WINDOW: usize = 3_000;

struct Restarted {
    summary: serde_json::Value,
    kill_seq: u64,
    /// max |y_e|, max |θ_e| over the window after the restart.
    after: (f64, f64),
}

fn errors_after(csv: &Path, from: usize) -> (f64, f64) {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let (y, th) = (col("y_e"), col("theta_e"));
    let mut m = (0.0f64, 0.0f64);
    for line in lines.skip(from).take(WINDOW) {
        let f: Vec<f64> = line.split(',').map(|s| s.parse().unwrap_or(0.0)).collect();
        m.0 = m.0.max(f[y].abs());
        m.1 = m.1.max(f[th].abs());
    }
    m
}

fn run_with_restart(tag: &str, warm: bool) -> Restarted {
    let dir = scratch_dir(&format!("restart-{tag}"));
    let file = scenario("paper-circle-slip");
    let ckpt = dir.join("checkpoints");
    let config = service_config(
        &dir,
        &file,
        "fwnn-smo",
        &format!(
            "robots = [\"r1\"]\ncheckpoint_dir = {:?}\ncheckpoint_period_s = 0.05",
            ckpt.to_str().unwrap()
        ),
    );
    let endpoint = free_endpoint();
    let csv = dir.join("plant.csv");
    let ctrl = ControllerProc::start(&endpoint, &["--config", config.to_str().unwrap()]);
    let obs = Observer::connect(&endpoint, "r1");
    let plant = spawn_plant(
        &endpoint,
        &[
            "--scenario",
            file.to_str().unwrap(),
            "--csv",
            csv.to_str().unwrap(),
            "--timeout-s",
            "30",
        ],
    );
    assert!(
        obs.wait_torques(Duration::from_secs(60), |t| t
            .last()
            .is_some_and(|(_, c)| c.seq >= KILL_AT_SEQ)),
        "the run reaches the kill point"
    );
    ctrl.kill9();
    let kill_seq = obs.torques.lock().unwrap().last().unwrap().1.seq;
    let file_ckpt = ckpt.join("r1.fwnn.json");
    assert!(
        file_ckpt.exists(),
        "a periodic checkpoint was written before the crash"
    );
    if !warm {
        std::fs::remove_dir_all(&ckpt).unwrap();
    }
    std::thread::sleep(Duration::from_millis(200));
    let ctrl = ControllerProc::start(&endpoint, &["--config", config.to_str().unwrap()]);
    let run = finish_plant(plant, Duration::from_secs(240));
    assert!(
        run.status.success(),
        "plant run failed after restart: {}",
        run.stdout
    );
    assert!(ctrl.stop().success());
    let summary = run.summary.unwrap();
    assert!(
        num(&summary, "loop.retransmits") >= 1.0,
        "the waiting sample was sent again"
    );
    let after = errors_after(&csv, kill_seq as usize);
    let _ = std::fs::remove_dir_all(&dir);
    Restarted {
        summary,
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
        // The restart costs a transient (observer and integrators start again), but the
        // run stays within the noisy-sensor thresholds of the control core.
        assert!(
            num(s, "max_abs.x_e").max(num(s, "max_abs.y_e")) <= 5e-3,
            "{s}"
        );
        assert!(num(s, "max_abs.theta_e") <= 5e-3, "{s}");
    }
    eprintln!(
        "restart at seq {} (warm) / {} (cold): max |y_e| after {:.3e} / {:.3e} m, max |θ_e| after {:.3e} / {:.3e} rad",
        warm.kill_seq, cold.kill_seq, warm.after.0, cold.after.0, warm.after.1, cold.after.1
    );
    // The slip prior puts the restarted observer on the right sliding surface at once; a cold
    // one starts from "no slip" while both wheels slip. Measured over 5 runs: y_e 6.4-7.4e-7
    // vs 2.05e-5 m (≥ 28×), θ_e 2.05-2.16e-6 vs 3.04e-4 rad (≥ 140×); asserted with margin.
    assert!(
        warm.after.0 * 5.0 < cold.after.0 && warm.after.1 * 5.0 < cold.after.1,
        "warm restart not better than cold: y_e {:.3e} / {:.3e}, θ_e {:.3e} / {:.3e}",
        warm.after.0,
        cold.after.0,
        warm.after.1,
        cold.after.1
    );
}
