//! A lockstep run across three processes (controller, planner, plant) over Zenoh gives the
//! torque sequence of the one-process `wmr-eval` bit for bit, and the same metrics — also
//! when an answer is lost on purpose: the plant sends the sample again, the controller
//! answers the repeat with the same command (counted as a duplicate, not a rejection), and
//! nothing guesses; and on a base with lost samples, a transport delay, wheels off the model's
//! radius and motors that clip and report it (the plant publishes nothing for a lost sample and
//! holds the last torque, as `wmr-eval` does).

use std::time::Duration;

use wmr_tests::*;

fn check(scenario_name: &str, controller: &str, drop_answer_to: Option<u64>) {
    let tag = format!("identical-{scenario_name}-{controller}");
    let rig = Rig::start(
        &tag,
        scenario_name,
        controller,
        "robots = [\"r1\"]",
        &[("r1", scenario_name)],
        "r1",
    );
    let eval_csv = rig.dir.join("eval.csv");
    let eval = run_eval(&scenario(scenario_name), controller, &eval_csv);
    let drop_arg = drop_answer_to.map(|s| s.to_string());
    let mut extra = vec![];
    if let Some(d) = &drop_arg {
        extra = vec!["--drop-answer-to", d.as_str(), "--retry-ms", "2"];
    }
    let run = finish_plant(
        rig.plant("r1", scenario_name, &extra),
        Duration::from_secs(240),
    );
    assert!(run.success(), "plant failed: {}", run.stdout);
    let plant = run.summary.clone().expect("plant JSON");
    let reply = rig.rec.query_config("r1").expect("config reply");
    let counters = reply["counters"].clone();
    let summary = json(&rig.evaluate("r1", scenario_name, controller, &run));

    let a = torque_bits(&eval_csv);
    let b = torque_bits(&rig.trace("r1"));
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
        assert_eq!(num(&eval, key), num(&summary, key), "{key}");
    }
    if drop_answer_to.is_some() {
        assert_eq!(num(&plant, "loop.dropped_on_purpose"), 1.0, "{plant}");
        assert!(num(&plant, "loop.retransmits") >= 1.0, "{plant}");
        assert!(num(&counters, "sensor_duplicate") >= 1.0, "{counters}");
    }
    assert_eq!(num(&counters, "stale_sequence"), 0.0, "{counters}");
    let accepted = num(&counters, "sensor_accepted");
    if scenario_name == "circle-slip-base-faults" {
        // 2 % lost (and the first period's sample is still in flight under the delay).
        assert!((19_400.0..19_800.0).contains(&accepted), "{counters}");
        // (Wall-clock watchdog trips are not asserted: in lockstep on a loaded machine a slow
        // plant trips it without any consequence, and the torques above are identical.)
        let _ = &reply;
    } else {
        assert_eq!(accepted, 20_000.0, "{counters}");
    }
    rig.stop();
}

#[test]
fn lockstep_over_zenoh_is_bit_identical_to_wmr_eval() {
    // The full paper controller with noisy sensors (estimator + observer + FWNN), and a
    // baseline without observer.
    check("paper-circle-slip-lab", "fwnn-smo", None);
    check("paper-circle-slip", "asmc", None);
}

#[test]
fn a_base_with_lost_samples_delay_wrong_wheels_and_clipping_stays_bit_identical() {
    check("circle-slip-base-faults", "fwnn-smo", None);
}

#[test]
fn a_lost_answer_is_resent_and_the_run_stays_bit_identical() {
    check("paper-circle-slip", "fwnn-smo", Some(7_000));
}
