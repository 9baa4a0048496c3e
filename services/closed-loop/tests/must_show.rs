//! Every "Must show" line of the paper reproduction (docs/control.md §11) that is a closed-loop
//! number, with the default gain set.
//! Each 20 s run takes well under a second in release.

use std::path::PathBuf;
use wmr_control::ControllerKind;
use wmr_loop::{run_closed_loop, EvalSummary, Scenario};

fn scenario(name: &str) -> Scenario {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../sim-plant/scenarios")
        .join(format!("{name}.toml"));
    Scenario::load(&p).unwrap()
}

fn run(name: &str, kind: ControllerKind) -> EvalSummary {
    let (s, _) = run_closed_loop(&scenario(name), kind);
    eprintln!("{}", serde_json::to_string(&s).unwrap());
    assert_eq!(s.scenario, name);
    assert_eq!(s.controller, kind.name());
    s
}

#[test]
fn noslip_fwnn_smo() {
    let s = run("paper-circle-noslip", ControllerKind::FwnnSmo);
    assert!(!s.diverged);
    assert_eq!(s.steps, 20_000);
    // Measured 2.3e-7 m, 6.0e-6 m, 6.9e-6 rad, 0.68 N·m: about 3× margins. (Before the
    // 0.2 s soft start: 1.8e-7, 1.5e-6, 2.3e-6; its ramp leaves a transient decaying past 2 s.)
    assert!(s.max_abs.x_e <= 7e-7, "x_e {}", s.max_abs.x_e);
    assert!(s.max_abs.y_e <= 1.8e-5, "y_e {}", s.max_abs.y_e);
    assert!(s.max_abs.theta_e <= 2e-5, "θ_e {}", s.max_abs.theta_e);
    assert!(s.torque.peak <= 1.5, "peak {}", s.torque.peak);
    assert!(
        s.torque.chatter_rms <= 1e-3,
        "chatter {}",
        s.torque.chatter_rms
    );
}

#[test]
fn slip_fwnn_smo() {
    let s = run("paper-circle-slip", ControllerKind::FwnnSmo);
    assert!(!s.diverged);
    // Measured 4.2e-6 m, 4.3e-6 m, 4.3e-5 rad; slip 2.3e-4 / 1.9e-4; 0.69 N·m.
    assert!(s.max_abs.x_e <= 1.3e-5, "x_e {}", s.max_abs.x_e);
    assert!(s.max_abs.y_e <= 1.3e-5, "y_e {}", s.max_abs.y_e);
    assert!(s.max_abs.theta_e <= 1.3e-4, "θ_e {}", s.max_abs.theta_e);
    let sl = s.slip.expect("fwnn-smo reports slip");
    assert!(sl.max_err_l <= 7e-4 && sl.max_err_r <= 6e-4, "slip {sl:?}");
    assert!(s.torque.peak <= 2.0, "peak {}", s.torque.peak);
}

#[test]
fn slip_without_observer_reproduces_paper_deviation() {
    // The paper's baseline as the paper has it: no model feedforward, χ = 0.3, no bound for a
    // wheel that lost grip (this repository's defaults add all three for real floors, and
    // then fwnn's deviation is 2.7e-2 m / 2.6e-2 rad).
    let (s, _) = run_closed_loop(
        &scenario("paper-circle-slip")
            .with_controller_overrides(
                "loop_gain_max = 1e9\n[robust]\nchi = 0.3\nmodel_feedforward = false\n",
            )
            .unwrap(),
        ControllerKind::Fwnn,
    );
    eprintln!("{}", serde_json::to_string(&s).unwrap());
    assert!(!s.diverged);
    assert!(s.slip.is_none());
    assert!(
        (0.018..=0.032).contains(&s.max_abs.y_e),
        "y_e {}",
        s.max_abs.y_e
    );
    assert!(
        (0.028..=0.045).contains(&s.max_abs.theta_e),
        "θ_e {}",
        s.max_abs.theta_e
    );
}

#[test]
fn slip_lab_sensors() {
    let smo = run("paper-circle-slip-lab", ControllerKind::FwnnSmo);
    let direct = run("paper-circle-slip-lab", ControllerKind::Fwnn);
    assert!(!smo.diverged && !direct.diverged);
    let pos = smo.max_abs.x_e.max(smo.max_abs.y_e);
    // Measured 2.4e-4 m, 7.9e-4 rad, chatter 0.69 N·m.
    assert!(pos <= 7e-4, "position {pos}");
    assert!(smo.max_abs.theta_e <= 2.4e-3, "θ_e {}", smo.max_abs.theta_e);
    let pos_direct = direct.max_abs.x_e.max(direct.max_abs.y_e);
    assert!(pos <= 0.5 * pos_direct, "{pos} vs no-observer {pos_direct}");
    assert!(smo.max_abs.theta_e <= 0.5 * direct.max_abs.theta_e);
    assert!(
        smo.torque.chatter_rms <= 1.0,
        "chatter {}",
        smo.torque.chatter_rms
    );
}

#[test]
fn origin_limited_no_divergence() {
    for kind in ControllerKind::ALL {
        let s = run("paper-origin-slip-limited", kind);
        assert!(!s.diverged, "{kind:?} diverged");
        assert_eq!(s.eval_from_s, 10.0);
        assert!(s.torque.peak <= 5.0 + 1e-12);
        if kind == ControllerKind::FwnnSmo {
            // Measured 2.4e-6 m, 1.8e-5 m, 2.2e-5 rad.
            assert!(
                s.max_abs.x_e <= 1e-5 && s.max_abs.y_e <= 6e-5 && s.max_abs.theta_e <= 6.6e-5,
                "{:?}",
                s.max_abs
            );
        }
    }
}

#[test]
fn unicycle_slip_runs() {
    let smo = run("unicycle-slip", ControllerKind::FwnnSmo);
    let direct = run("unicycle-slip", ControllerKind::Fwnn);
    assert!(!smo.diverged && !direct.diverged);
    assert!(smo.max_abs.y_e < direct.max_abs.y_e);
}

/// Not in the issue: slow localisation (50 Hz pose, 100 Hz ground speed) must not turn the
/// sample-and-hold staircase into torque chatter (the estimator dead-reckons between samples).
#[test]
fn slow_pose_lab_sensors() {
    let s = run("paper-circle-slip-lab-slowpose", ControllerKind::FwnnSmo);
    assert!(!s.diverged);
    // Measured 1.75e-3 m, 1.5e-3 rad, chatter 0.58 N·m.
    assert!(
        s.max_abs.x_e.max(s.max_abs.y_e) <= 5e-3 && s.max_abs.theta_e <= 4.5e-3,
        "{:?}",
        s.max_abs
    );
    assert!(
        s.torque.chatter_rms <= 1.0,
        "chatter {}",
        s.torque.chatter_rms
    );
}
