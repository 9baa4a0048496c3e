//! SIGTERM stops the controller cleanly: a final `ShutdownStop` zero torque (nothing after
//! it), a status saying why, its liveliness token withdrawn, exit code 0; the lockstep plant
//! then gives up with an error instead of hanging.

use std::time::Duration;

use wmr_protocol::{keys, CommandKind, ControllerMode, ModeReason};
use wmr_tests::*;

#[test]
fn sigterm_publishes_a_final_zero_torque_and_exits_zero() {
    let mut rig = Rig::start(
        "shutdown",
        "paper-circle-slip",
        "fwnn-smo",
        "robots = [\"r1\"]\nwatchdog_periods = 1000",
        &[("r1", "paper-circle-slip")],
        "r1",
    );
    let mut plant = rig.plant("r1", "paper-circle-slip", &["--timeout-s", "2"]);
    assert!(
        rig.rec
            .wait_torques(Duration::from_secs(30), |t| t.len() > 2000),
        "running"
    );
    let status = rig.controller.take().expect("controller").stop(UP);
    assert!(
        status.is_some_and(|s| s.success()),
        "exit status {status:?}"
    );
    assert!(
        rig.rec.wait_torques(Duration::from_secs(2), |t| t
            .iter()
            .any(|(_, c)| c.kind == CommandKind::ShutdownStop)),
        "a shutdown stop was published"
    );
    let t = rig.rec.torques();
    let (_, last) = *t.last().expect("torques");
    assert_eq!(
        last.kind,
        CommandKind::ShutdownStop,
        "nothing after the final zero"
    );
    assert_eq!(last.mode, ControllerMode::SafeStop);
    assert_eq!((last.tau_l, last.tau_r), (0.0, 0.0));
    let deadline = std::time::Instant::now() + Duration::from_secs(2);
    loop {
        let s = rig.rec.statuses();
        if s.last()
            .is_some_and(|(_, st)| st.reason == ModeReason::Shutdown)
        {
            assert_eq!(s.last().unwrap().1.mode, ControllerMode::SafeStop);
            break;
        }
        assert!(std::time::Instant::now() < deadline, "a shutdown status");
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(
        !rig.rec
            .wait_alive(&keys::controllers_alive("r1"), Duration::from_millis(300)),
        "liveliness token withdrawn"
    );
    let status = plant.wait(Duration::from_secs(30)).expect("plant gives up");
    assert!(!status.success());
    rig.stop();
}
