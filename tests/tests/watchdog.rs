//! Kill the plant mid-run: the controller enters safe-stop (zero torque, status saying why)
//! within the watchdog time; start a plant again: control resumes.

use std::time::Duration;

use wmr_protocol::{ControllerMode, ModeReason};
use wmr_tests::*;

#[test]
fn plant_loss_trips_the_watchdog_and_a_new_plant_resumes_control() {
    let dir = scratch_dir("watchdog");
    let file = scenario("paper-circle-slip");
    let endpoint = free_endpoint();
    let config = service_config(
        &dir,
        &file,
        "fwnn-smo",
        "robots = [\"r1\"]\nwatchdog_periods = 5",
    );
    let ctrl = ControllerProc::start(&endpoint, &["--config", config.to_str().unwrap()]);
    let obs = Observer::connect(&endpoint, "r1");

    let mut plant = spawn_plant(&endpoint, &["--scenario", file.to_str().unwrap()]);
    assert!(
        obs.wait_torques(Duration::from_secs(30), |t| t.len() > 3000),
        "the plant runs"
    );
    let _ = plant.kill(); // SIGKILL: the base vanishes without a word.
    let _ = plant.wait();
    assert!(
        obs.wait_torques(Duration::from_secs(2), |t| t
            .last()
            .is_some_and(|(_, c)| c.mode == ControllerMode::SafeStop)),
        "a safe-stop torque follows"
    );
    let (gap, zero) = {
        let t = obs.torques.lock().unwrap();
        // On a loaded machine a slow lockstep plant may trip the watchdog during the run too;
        // the trip that matters is the one after the last tracking torque.
        let last_tracking = t
            .iter()
            .rposition(|(_, c)| c.mode == ControllerMode::Tracking)
            .unwrap();
        let stop = last_tracking + 1;
        let (last_at, last) = t[stop - 1];
        let (stop_at, cmd) = t[stop];
        assert_eq!(last.mode, ControllerMode::Tracking);
        assert_eq!(cmd.seq, last.seq, "the safe-stop answers the last sample");
        (stop_at - last_at, (cmd.tau_l, cmd.tau_r))
    };
    assert_eq!(zero, (0.0, 0.0));
    eprintln!(
        "watchdog: safe-stop {:.1} ms after the last torque (watchdog 5 ms)",
        gap.as_secs_f64() * 1e3
    );
    // 5 ms watchdog, checked every 1 ms period; the rest is scheduling on a shared machine.
    assert!(gap < Duration::from_millis(30), "safe-stop after {gap:?}");
    std::thread::sleep(Duration::from_millis(100));
    {
        let s = obs.statuses.lock().unwrap();
        let (_, last) = s.last().expect("status");
        assert_eq!(last.mode, ControllerMode::SafeStop);
        assert_eq!(last.reason, ModeReason::SensorTimeout);
        assert!(last.watchdog_trips >= 1);
    }

    // A new plant (a restarted base: sequence numbers and time from zero again).
    let before = obs.torques.lock().unwrap().len();
    let run = run_plant(
        &endpoint,
        &["--scenario", file.to_str().unwrap(), "--duration-s", "4"],
        Duration::from_secs(120),
    );
    assert!(run.status.success(), "second plant failed: {}", run.stdout);
    let s = run.summary.unwrap();
    assert_eq!(s["diverged"], false);
    assert!(num(&s, "max_abs.y_e") < 1e-4, "{s}");
    assert!(num(&s, "max_abs.theta_e") < 3e-4, "{s}");
    let t = obs.torques.lock().unwrap();
    assert!(
        t[before..]
            .iter()
            .filter(|(_, c)| c.mode == ControllerMode::Tracking)
            .count()
            >= 4000
    );
    drop(t);
    assert!(ctrl.stop().success());
    let _ = std::fs::remove_dir_all(&dir);
}
