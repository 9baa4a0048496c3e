//! SIGTERM stops the controller cleanly: a final zero torque (mode safe-stop) and a status
//! saying why are published, the liveliness token goes away, the process exits 0.

use std::time::Duration;

use wmr_protocol::{ControllerMode, ModeReason};
use wmr_tests::*;
use zenoh::Wait;

#[test]
fn sigterm_publishes_a_final_zero_torque_and_exits_zero() {
    let dir = scratch_dir("shutdown");
    let file = scenario("paper-circle-slip");
    let endpoint = free_endpoint();
    let config = service_config(
        &dir,
        &file,
        "fwnn-smo",
        "robots = [\"r1\"]\nwatchdog_periods = 1000",
    );
    let ctrl = ControllerProc::start(&endpoint, &["--config", config.to_str().unwrap()]);
    let obs = Observer::connect(&endpoint, "r1");
    let alive = |obs: &Observer| {
        obs.rt.block_on(async {
            let replies = obs
                .session
                .liveliness()
                .get(wmr_protocol::keys::controller_alive("r1"))
                .timeout(Duration::from_millis(500))
                .await
                .unwrap();
            replies.recv_async().await.is_ok()
        })
    };
    let mut plant = spawn_plant(
        &endpoint,
        &["--scenario", file.to_str().unwrap(), "--timeout-s", "2"],
    );
    assert!(
        obs.wait_torques(Duration::from_secs(30), |t| t.len() > 2000),
        "running"
    );
    assert!(alive(&obs), "liveliness token present while serving");
    let status = ctrl.stop();
    assert!(status.success(), "exit status {status:?}");
    std::thread::sleep(Duration::from_millis(200));
    let (_, last) = *obs.torques.lock().unwrap().last().unwrap();
    assert_eq!(last.mode, ControllerMode::SafeStop);
    assert_eq!((last.tau_l, last.tau_r), (0.0, 0.0));
    let (_, s) = *obs.statuses.lock().unwrap().last().unwrap();
    assert_eq!(
        (s.mode, s.reason),
        (ControllerMode::SafeStop, ModeReason::Shutdown)
    );
    assert!(!alive(&obs), "liveliness token withdrawn");
    // The plant, left without a controller, ends with a clear error instead of hanging.
    let status = wait_timeout(&mut plant, Duration::from_secs(30)).expect("plant gives up");
    assert!(!status.success());
    let _ = obs.session.close().wait();
    let _ = std::fs::remove_dir_all(&dir);
}
