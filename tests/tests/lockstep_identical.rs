//! A lockstep run across two processes over Zenoh gives the torque sequence of the one-process
//! `wmr-eval` bit for bit, and the same metrics.

use std::time::Duration;

use wmr_tests::*;

fn check(scenario_name: &str, controller: &str) {
    let dir = scratch_dir(&format!("identical-{scenario_name}-{controller}"));
    let file = scenario(scenario_name);
    let eval_csv = dir.join("eval.csv");
    let plant_csv = dir.join("plant.csv");
    let eval = run_eval(&file, controller, &eval_csv);

    let endpoint = free_endpoint();
    let config = service_config(&dir, &file, controller, "robots = [\"r1\"]");
    let ctrl = ControllerProc::start(&endpoint, &["--config", config.to_str().unwrap()]);
    let run = run_plant(
        &endpoint,
        &[
            "--scenario",
            file.to_str().unwrap(),
            "--csv",
            plant_csv.to_str().unwrap(),
        ],
        Duration::from_secs(240),
    );
    assert!(ctrl.stop().success(), "controller exits 0 on SIGTERM");
    assert!(run.status.success(), "plant failed: {}", run.stdout);
    let plant = run.summary.expect("plant JSON");

    let a = torque_bits(&eval_csv);
    let b = torque_bits(&plant_csv);
    assert_eq!(a.len(), 20_000);
    assert_eq!(a.len(), b.len());
    let first_diff = a.iter().zip(&b).position(|(x, y)| x != y);
    assert_eq!(
        first_diff, None,
        "{scenario_name}/{controller}: torques differ"
    );
    for key in [
        "max_abs.x_e",
        "max_abs.y_e",
        "max_abs.theta_e",
        "torque.peak",
        "torque.chatter_rms",
    ] {
        assert_eq!(num(&eval, key), num(&plant, key), "{key}");
    }
    assert_eq!(plant["controller"], controller);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn lockstep_over_zenoh_is_bit_identical_to_wmr_eval() {
    // The full paper controller with noisy sensors (estimator + observer + FWNN), and a
    // baseline without observer.
    check("paper-circle-slip-lab", "fwnn-smo");
    check("paper-circle-slip", "asmc");
}
