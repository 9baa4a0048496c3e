//! One controller process serves two robots at once, each with its own plant, scenario and
//! state; each run meets its thresholds and is bit-identical to its one-process evaluation.

use std::time::Duration;

use wmr_tests::*;

#[test]
fn one_controller_serves_two_robots_at_once() {
    let dir = scratch_dir("two-robots");
    let circle = scenario("paper-circle-slip");
    let unicycle = scenario("unicycle-slip");
    let eval_a = run_eval(&circle, "fwnn-smo", &dir.join("eval-a.csv"));
    let eval_b = run_eval(&unicycle, "fwnn-smo", &dir.join("eval-b.csv"));
    // Both scenarios use the default controller, so one configuration serves both.
    let config = service_config(&dir, &circle, "fwnn-smo", "robots = [\"alpha\", \"beta\"]");
    let endpoint = free_endpoint();
    let ctrl = ControllerProc::start(&endpoint, &["--config", config.to_str().unwrap()]);
    let csv_a = dir.join("plant-a.csv");
    let csv_b = dir.join("plant-b.csv");
    let a = spawn_plant(
        &endpoint,
        &[
            "--robot",
            "alpha",
            "--scenario",
            circle.to_str().unwrap(),
            "--csv",
            csv_a.to_str().unwrap(),
        ],
    );
    let b = spawn_plant(
        &endpoint,
        &[
            "--robot",
            "beta",
            "--scenario",
            unicycle.to_str().unwrap(),
            "--csv",
            csv_b.to_str().unwrap(),
        ],
    );
    let ra = finish_plant(a, Duration::from_secs(300));
    let rb = finish_plant(b, Duration::from_secs(300));
    assert!(ctrl.stop().success());
    assert!(
        ra.status.success() && rb.status.success(),
        "{}\n{}",
        ra.stdout,
        rb.stdout
    );
    let (sa, sb) = (ra.summary.unwrap(), rb.summary.unwrap());
    // The control core's thresholds for paper-circle-slip, and the unicycle's own run.
    assert!(
        num(&sa, "max_abs.x_e") <= 5e-5 && num(&sa, "max_abs.y_e") <= 1e-4,
        "{sa}"
    );
    assert!(
        num(&sa, "max_abs.theta_e") <= 3e-4 && num(&sa, "slip.max_err_l") <= 5e-3,
        "{sa}"
    );
    assert!(
        num(&sb, "max_abs.y_e") <= 1e-4 && num(&sb, "max_abs.theta_e") <= 3e-4,
        "{sb}"
    );
    for (eval, plant, csv_e, csv_p) in [
        (&eval_a, &sa, "eval-a.csv", &csv_a),
        (&eval_b, &sb, "eval-b.csv", &csv_b),
    ] {
        assert_eq!(num(eval, "max_abs.y_e"), num(plant, "max_abs.y_e"));
        assert_eq!(torque_bits(&dir.join(csv_e)), torque_bits(csv_p), "{csv_e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
