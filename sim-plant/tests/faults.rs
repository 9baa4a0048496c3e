//! What real bases do to a controller, played by the simulator: sample loss in bursts,
//! timestamp jitter, latency, wheels larger than the controller's model, a ground-speed bias,
//! the torque report after clipping, a sinusoidal slip — and the defaults, which change
//! nothing (`docs/sim-faults.md`).

use std::path::PathBuf;
use wmr_model::{measured, Measurement};
use wmr_sim::{PlantSpec, PlantStep, Simulation};

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

fn spec(text: &str) -> PlantSpec {
    let mut s: PlantSpec = toml::from_str(text).expect("plant table");
    s.resolve(None).expect("valid plant");
    s
}

fn invalid(text: &str) -> String {
    let mut s: PlantSpec = toml::from_str(text).expect("plant table parses");
    s.resolve(None).expect_err("must be refused").to_string()
}

/// Runs to the end with a torque that depends on what was sent (a stand-in controller that
/// holds its last torque when nothing arrives); returns every period's step.
fn run(s: &PlantSpec) -> (Simulation, Vec<PlantStep>) {
    let mut sim = Simulation::new(s).unwrap();
    let mut steps = Vec::with_capacity(sim.steps_total() as usize);
    let mut tau = [0.0; 2];
    while !sim.is_done() {
        let st = sim.sample();
        if let Some(m) = &st.sent {
            tau = [
                0.2 - 0.01 * (m.omega_l - 20.0),
                0.3 - 0.01 * (m.omega_r - 20.0),
            ];
        }
        sim.apply(tau);
        steps.push(st);
    }
    (sim, steps)
}

/// Lengths of the runs of consecutive lost samples.
fn loss_runs(steps: &[PlantStep]) -> Vec<usize> {
    let mut runs = Vec::new();
    let mut cur = 0;
    for st in steps {
        if st.sent.is_none() {
            cur += 1;
        } else if cur > 0 {
            runs.push(cur);
            cur = 0;
        }
    }
    if cur > 0 {
        runs.push(cur);
    }
    runs
}

#[test]
fn loss_fraction_and_burst_lengths_match_the_configuration() {
    let (p, b) = (0.02, 5u32);
    let s = spec(&format!(
        "duration_s = 200.0\n[disturbance]\namplitude = [0.0, 0.0]\n\
         [link]\nloss_prob = {p:?}\nburst_max = {b}\n"
    ));
    let (_, steps) = run(&s);
    assert_eq!(steps.len(), 200_000);
    let lost = steps.iter().filter(|st| st.sent.is_none()).count() as f64;
    let frac = lost / steps.len() as f64;
    // Renewal: E[L] lost per cycle of (1 − p)/p delivered + E[L] lost.
    let el = (b as f64 + 1.0) / 2.0;
    let expected = el / ((1.0 - p) / p + el);
    println!("lost fraction {frac:.5}, expected {expected:.5}");
    assert!((frac / expected - 1.0).abs() < 0.06, "{frac} vs {expected}");

    // Observed runs: bursts, chained when a new one starts right after (probability p).
    let runs = loss_runs(&steps);
    let n = runs.len() as f64;
    let mean = runs.iter().sum::<usize>() as f64 / n;
    println!("{} runs, mean length {mean:.3}", runs.len());
    assert!(n > 3000.0, "{n} runs");
    assert!(
        (mean / (el / (1.0 - p)) - 1.0).abs() < 0.05,
        "mean run {mean}"
    );
    for len in 1..=b as usize {
        let f = runs.iter().filter(|&&r| r == len).count() as f64 / n;
        // Uniform 1..=b: ≈ (1 − p)/b each (± 4.5 σ).
        assert!((f - (1.0 - p) / b as f64).abs() < 0.03, "length {len}: {f}");
    }
    let longer = runs.iter().filter(|&&r| r > b as usize).count() as f64 / n;
    assert!(
        longer < 2.0 * p + 0.01,
        "runs longer than burst_max: {longer}"
    );
    assert!(runs.iter().all(|&r| r <= 3 * b as usize));

    // What is delivered is the fresh measurement itself, and the plant ran every period.
    for st in &steps {
        if let Some(m) = st.sent {
            assert_eq!(m, st.measurement);
            assert_eq!(st.sent_k, st.k);
        }
    }
}

#[test]
fn single_losses_by_default_burst_length() {
    let s = spec("duration_s = 50.0\n[link]\nloss_prob = 0.1\n");
    let (_, steps) = run(&s);
    let runs = loss_runs(&steps);
    let frac = steps.iter().filter(|st| st.sent.is_none()).count() as f64 / steps.len() as f64;
    // burst_max = 1: every period lost independently with probability p/(1 − p + p) = p.
    assert!((frac / 0.1 - 1.0).abs() < 0.05, "{frac}");
    let mean = runs.iter().sum::<usize>() as f64 / runs.len() as f64;
    assert!((mean - 1.0 / 0.9).abs() < 0.03, "{mean}");
}

#[test]
fn loss_and_jitter_do_not_change_the_noise_or_each_other() {
    let (_, base) = PlantSpec::load_scenario(&dir().join("paper-circle-slip-lab.toml")).unwrap();
    let mut lossy = base.clone();
    lossy.link.loss_prob = 0.05;
    lossy.link.burst_max = 4;
    let mut both = lossy.clone();
    both.link.jitter_s = 2e-4;
    let steps = |s: &PlantSpec| {
        let mut sim = Simulation::new(s).unwrap();
        let mut out = Vec::new();
        for _ in 0..5000 {
            out.push(sim.sample());
            sim.apply([0.1, 0.12]);
        }
        out
    };
    let (a, b, c) = (steps(&base), steps(&lossy), steps(&both));
    let strip_t = |m: &Measurement| Measurement { t_ns: 0, ..*m };
    for k in 0..a.len() {
        assert_eq!(
            a[k].measurement, b[k].measurement,
            "loss changed the noise at {k}"
        );
        assert_eq!(
            strip_t(&a[k].measurement),
            strip_t(&c[k].measurement),
            "jitter changed the noise at {k}"
        );
        assert_eq!(
            b[k].sent.is_none(),
            c[k].sent.is_none(),
            "jitter changed which samples are lost at {k}"
        );
    }
    assert!(b.iter().any(|st| st.sent.is_none()));
}

/// Stamp errors [ns] of every period, checked bounded and strictly increasing.
fn check_stamps(s: &PlantSpec) -> Vec<i64> {
    let (sim, steps) = run(s);
    let dt_ns = s.dt_ns() as i64;
    let j_ns = (s.link.jitter_s * 1e9).round() as i64;
    let mut errs = Vec::new();
    let mut last = None;
    for st in &steps {
        assert_eq!(st.truth.t_ns, st.k * s.dt_ns(), "true instants stay k·dt");
        let stamp = st.measurement.t_ns;
        let e = stamp as i64 - st.k as i64 * dt_ns;
        assert!(e.abs() <= j_ns + 1, "period {}: stamp error {e} ns", st.k);
        if let Some(l) = last {
            assert!(stamp > l, "period {}: stamp {stamp} after {l}", st.k);
        }
        last = Some(stamp);
        errs.push(e);
    }
    // The trace keeps the true instants.
    for (row, st) in sim.trace().rows().iter().zip(&steps) {
        assert_eq!(row.t_ns, st.truth.t_ns);
    }
    errs
}

#[test]
fn jitter_is_bounded_spread_and_stamps_strictly_increase() {
    let s = spec("duration_s = 20.0\n[sensors]\nprofile = \"lab\"\n[link]\njitter_s = 0.0004\n");
    let errs = check_stamps(&s);
    let n = errs.len() as f64;
    let mean = errs.iter().sum::<i64>() as f64 / n;
    let max = errs.iter().map(|e| e.abs()).max().unwrap();
    let rms = (errs.iter().map(|&e| (e as f64).powi(2)).sum::<f64>() / n).sqrt();
    println!("jitter: mean {mean:.0} ns, rms {rms:.0} ns, max {max} ns");
    assert!(mean.abs() < 8_000.0, "mean {mean}");
    assert!(max > 390_000, "the errors use the whole bound: {max}");
    // Uniform on ±J: rms J/√3.
    assert!(
        (rms / (400_000.0 / 3f64.sqrt()) - 1.0).abs() < 0.03,
        "rms {rms}"
    );

    // Jitter beyond half a period: the clamp keeps the stamps increasing (and within ±J).
    let wide = spec("duration_s = 5.0\n[link]\njitter_s = 0.0009\n");
    check_stamps(&wide);
    // At 100 Hz.
    let slow = spec("duration_s = 20.0\ndt_s = 0.01\n[link]\njitter_s = 0.004\n");
    assert_eq!(check_stamps(&slow).len(), 2000);
}

#[test]
fn latency_delivers_exactly_the_sample_of_k_minus_n() {
    for (dt, n) in [(0.001, 3u64), (0.01, 7)] {
        let s = spec(&format!(
            "duration_s = 2.0\ndt_s = {dt:?}\n[sensors]\nprofile = \"lab\"\n\
             [actuator]\nreport_torque = true\n[link]\nlatency_periods = {n}\njitter_s = {:?}\n",
            dt * 0.3
        ));
        let (sim, steps) = run(&s);
        assert_eq!(steps.len() as u64, sim.steps_total());
        for st in &steps {
            assert_eq!(st.sent_k, st.k.saturating_sub(n));
            if st.k < n {
                assert_eq!(st.sent, None, "nothing due at period {}", st.k);
            } else {
                let then = &steps[(st.k - n) as usize];
                assert_eq!(st.sent, Some(then.measurement), "period {}", st.k);
            }
        }
        // The plant integrated every period with the torque it was last given.
        let rows = sim.trace().rows();
        assert_eq!(rows.len(), steps.len());
        assert!(rows[..n as usize].iter().all(|r| r.tau == [0.0; 2]));
        assert_ne!(rows[n as usize].tau, [0.0; 2]);
    }
}

#[test]
fn larger_wheels_read_slower_encoders_with_zero_true_slip() {
    // Scheduled model, no slip, no disturbance, a torque that turns the robot.
    let text = |scale: f64| {
        format!(
            "duration_s = 2.0\n[disturbance]\namplitude = [0.0, 0.0]\n\
             [wheels]\nradius_scale = [{scale:?}, {scale:?}]\n"
        )
    };
    let big = spec(&text(1.05));
    let r = big.robot.r;
    let mut sim = Simulation::new(&big).unwrap();
    while !sim.is_done() {
        let st = sim.sample();
        let s = sim.state();
        let m = st.sent.unwrap();
        // Ground speed of wheel k is r η_k; the encoder reads it over r·1.05.
        for (omega, eta) in [(m.omega_l, s[3]), (m.omega_r, s[4])] {
            assert!(((omega * r) / (eta * r) - 1.0 / 1.05).abs() < 1e-12);
        }
        assert_eq!(st.truth.slip, [0.0, 0.0]);
        sim.apply([0.3, 0.5]);
    }
    assert!(sim.trace().rows().iter().all(|row| row.slip == [0.0; 2]));

    // The η dynamics see τ/1.05: the same motion as nominal wheels driven with τ/1.05.
    let nominal = spec(&text(1.0));
    let mut a = Simulation::new(&big).unwrap();
    let mut b = Simulation::new(&nominal).unwrap();
    while !a.is_done() {
        a.sample();
        b.sample();
        a.apply([0.3, 0.5]);
        b.apply([0.3 / 1.05, 0.5 / 1.05]);
    }
    let (sa, sb) = (a.state(), b.state());
    for i in 0..5 {
        assert!((sa[i] - sb[i]).abs() < 1e-9, "{sa:?} vs {sb:?}");
    }
}

#[test]
fn larger_wheels_in_the_traction_model_roll_on_the_true_radius() {
    let s = spec(
        "duration_s = 2.0\n[disturbance]\namplitude = [0.0, 0.0]\n\
         [initial]\nx = 0.0\ny = 0.0\ntheta = 0.0\nv = 1.0\nw = 0.0\n\
         [floor]\nmu = 0.8\n[wheels]\nradius_scale = [1.05, 1.05]\n",
    );
    let r = s.robot.r;
    let mut sim = Simulation::new(&s).unwrap();
    let mut worst_slip = 0.0f64;
    while !sim.is_done() {
        let st = sim.sample();
        let (m, s) = (st.measurement, sim.state());
        // Encoder speed × nominal r ≈ the wheel's ground speed r η / 1.05 (rolling freely).
        for (omega, eta) in [(m.omega_l, s[3]), (m.omega_r, s[4])] {
            assert!(
                (omega * r / (eta * r) - 1.0 / 1.05).abs() < 1e-6,
                "{omega} at η {eta}"
            );
        }
        worst_slip = worst_slip.max(st.truth.slip[0].abs().max(st.truth.slip[1].abs()));
        sim.apply([0.0, 0.0]);
    }
    assert!(worst_slip < 1e-6, "true slip {worst_slip}");
    // Driven: a torque accelerates it with the slip the tyre needs, relative to r·1.05.
    let mut sim = Simulation::new(&s).unwrap();
    while !sim.is_done() {
        sim.sample();
        sim.apply([0.2, 0.2]);
    }
    let st = sim.sample();
    let apparent = 1.0 - sim.state()[3] / st.measurement.omega_l;
    println!(
        "driven: true slip {:?}, apparent (nominal r) {apparent:.4}",
        st.truth.slip
    );
    assert!(st.truth.slip[0] > 0.0 && st.truth.slip[0] < 0.02);
    assert!((apparent - (1.0 - 1.05 * (1.0 - st.truth.slip[0]))).abs() < 1e-9);
}

#[test]
fn the_ground_speed_bias_shows_in_the_measurement() {
    let s = spec("duration_s = 0.5\n[sensors.ground_speed]\nbias = 0.05\n");
    let mut sim = Simulation::new(&s).unwrap();
    while !sim.is_done() {
        let st = sim.sample();
        let m = st.sent.unwrap();
        assert_ne!(m.valid & measured::GROUND_SPEED, 0);
        assert!((m.v - st.truth.v - 0.05).abs() < 1e-12);
        sim.apply([0.1, 0.1]);
    }
}

#[test]
fn the_torque_report_carries_the_clipped_torque_of_the_previous_period() {
    let s = spec("duration_s = 0.5\n[actuator]\ntorque_limit = 0.5\nreport_torque = true\n");
    let mut sim = Simulation::new(&s).unwrap();
    let mut prev = [0.0; 2];
    let mut clipped = 0;
    let mut k = 0.0f64;
    while !sim.is_done() {
        let m = sim.sample().sent.unwrap();
        assert_ne!(m.valid & measured::MEASURED_TORQUE, 0);
        assert_eq!([m.tau_meas_l, m.tau_meas_r], prev);
        k += 1.0;
        let asked = [(k * 0.05).sin(), -0.8];
        prev = sim.apply(asked);
        if asked[0].abs() > 0.5 {
            assert_eq!(prev[0].abs(), 0.5);
            clipped += 1;
        }
    }
    assert!(clipped > 50);

    // Not told: a limit without the report leaves the bit clear.
    let quiet = spec("duration_s = 0.1\n[actuator]\ntorque_limit = 0.5\n");
    let mut sim = Simulation::new(&quiet).unwrap();
    while !sim.is_done() {
        let m = sim.sample().sent.unwrap();
        assert_eq!(m.valid & measured::MEASURED_TORQUE, 0);
        assert_eq!([m.tau_meas_l, m.tau_meas_r], [0.0; 2]);
        sim.apply([1.0, 1.0]);
    }

    // Noisy report: σ as configured, the sensor noise unchanged.
    let (_, lab) = PlantSpec::load_scenario(&dir().join("paper-circle-slip-lab.toml")).unwrap();
    let mut noisy = lab.clone();
    noisy.actuator.report_torque = true;
    noisy.actuator.torque_sigma = 0.02;
    let (mut a, mut b) = (
        Simulation::new(&lab).unwrap(),
        Simulation::new(&noisy).unwrap(),
    );
    let mut sq = 0.0;
    for _ in 0..4000 {
        let (ma, mb) = (a.sample().measurement, b.sample().measurement);
        let applied = b.trace().rows().last().map_or([0.0; 2], |r| r.tau);
        sq += (mb.tau_meas_l - applied[0]).powi(2) + (mb.tau_meas_r - applied[1]).powi(2);
        let strip = |m: Measurement| Measurement {
            tau_meas_l: 0.0,
            tau_meas_r: 0.0,
            valid: m.valid & !measured::MEASURED_TORQUE,
            ..m
        };
        assert_eq!(strip(ma), strip(mb));
        a.apply([0.2, 0.3]);
        b.apply([0.2, 0.3]);
    }
    let sd = (sq / 8000.0).sqrt();
    assert!((sd / 0.02 - 1.0).abs() < 0.05, "report σ {sd}");
}

#[test]
fn a_sinusoidal_slip_segment_adds_to_its_value_or_ramp() {
    let s = spec(
        "duration_s = 10.0\n\
         [[slip.left]]\nfrom_s = 2.0\nto_s = 6.0\nvalue = 0.3\nsine_amplitude = 0.1\nsine_period_s = 2.0\n\
         [[slip.right]]\nfrom_s = 0.0\nto_s = 4.0\nvalue = 0.1\nto_value = 0.5\nsine_amplitude = 0.2\nsine_period_s = 4.0\n\
         [[slip.right]]\nfrom_s = 5.0\nto_s = 9.0\nvalue = 0.85\nsine_amplitude = 0.3\nsine_period_s = 4.0\n",
    );
    let at = |t: f64| s.slip.at(t);
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
    assert!(close(at(2.0)[0], 0.3));
    assert!(close(at(2.5)[0], 0.4), "{:?}", at(2.5));
    assert!(close(at(3.5)[0], 0.2));
    assert!(close(at(1.99)[0], 0.0) && close(at(6.0)[0], 0.0));
    // Ramp 0.1 → 0.5 over 4 s plus 0.2 sin(2π t/4).
    assert!(close(at(1.0)[1], 0.2 + 0.2));
    assert!(close(at(3.0)[1], 0.4 - 0.2));
    // The clamp: 0.85 + 0.3 at t = 6, 0.85 − 0.3 at t = 8.
    assert!(close(at(6.0)[1], 0.95));
    assert!(close(at(8.0)[1], 0.55));
    assert!(close(at(7.0)[1], 0.85));
    // Steps only at the segment boundaries.
    assert_eq!(s.slip.change_times(), vec![0.0, 2.0, 4.0, 5.0, 6.0, 9.0]);

    // The simulation's truth and encoders follow it.
    let mut sim = Simulation::new(&s).unwrap();
    while !sim.is_done() {
        let st = sim.sample();
        let t = st.truth.t_ns as f64 * 1e-9;
        assert_eq!(st.truth.slip, s.slip.at(sim.time()));
        if (t - 2.5).abs() < 1e-9 {
            let eta = sim.state()[3];
            assert!((st.measurement.omega_l - eta / 0.6).abs() < 1e-9);
        }
        sim.apply([0.0, 0.0]);
    }

    let e = invalid("[[slip.left]]\nfrom_s = 0.0\nto_s = 1.0\nvalue = 0.1\nsine_amplitude = 0.1\n");
    assert!(e.contains("together"), "{e}");
    let e = invalid(
        "[[slip.left]]\nfrom_s = 0.0\nto_s = 1.0\nvalue = 0.1\nsine_amplitude = 0.1\nsine_period_s = 0.0\n",
    );
    assert!(e.contains("sine_period_s"), "{e}");
}

#[test]
fn bad_fault_values_are_refused_with_their_key() {
    for (text, key) in [
        ("[link]\nloss_prob = 1.0\n", "loss_prob"),
        ("[link]\nloss_prob = -0.1\n", "loss_prob"),
        ("[link]\nburst_max = 0\n", "burst_max"),
        ("[link]\njitter_s = 0.001\n", "jitter_s"),
        ("dt_s = 0.01\n[link]\njitter_s = -1e-3\n", "jitter_s"),
        ("[link]\nlatency_periods = 20000\n", "latency_periods"),
        ("[wheels]\nradius_scale = [1.0, 0.0]\n", "radius_scale"),
        ("[wheels]\nradius_scale = [3.0, 1.0]\n", "radius_scale"),
        (
            "[actuator]\ntorque_sigma = -1.0\nreport_torque = true\n",
            "torque_sigma",
        ),
        ("[actuator]\ntorque_sigma = 0.1\n", "report_torque"),
        ("[actuator]\ntorque_limit = 0.0\n", "torque_limit"),
    ] {
        let e = invalid(text);
        assert!(e.contains(key), "{text:?}: {e}");
    }
    for text in ["[link]\nbogus = 1\n", "[wheels]\nscale = [1.0, 1.0]\n"] {
        assert!(toml::from_str::<PlantSpec>(text).is_err(), "{text}");
    }
    // At 100 Hz a jitter up to the period is fine.
    spec("dt_s = 0.01\n[link]\njitter_s = 0.009\n");
}

#[test]
fn explicit_defaults_give_bit_identical_runs() {
    let defaults =
        "\n[plant.link]\nloss_prob = 0.0\nburst_max = 1\njitter_s = 0.0\nlatency_periods = 0\n\
                    [plant.wheels]\nradius_scale = [1.0, 1.0]\n";
    for name in [
        "paper-circle-slip-lab",
        "wet-patch-circle-lab",
        "payload-circle-slip",
    ] {
        let path = dir().join(format!("{name}.toml"));
        let text = std::fs::read_to_string(&path).unwrap();
        // Appending to the file: the [plant.actuator] key goes where the table is.
        let with = if text.contains("[plant.actuator]") {
            text.replace(
                "[plant.actuator]",
                "[plant.actuator]\nreport_torque = false\ntorque_sigma = 0.0",
            ) + defaults
        } else {
            text.clone() + defaults + "[plant.actuator]\nreport_torque = false\n"
        };
        let tmp =
            std::env::temp_dir().join(format!("wmr-faults-{}-{name}.toml", std::process::id()));
        std::fs::write(&tmp, with).unwrap();
        let (_, mut a) = PlantSpec::load_scenario(&path).unwrap();
        let (_, mut b) = PlantSpec::load_scenario(&tmp).unwrap();
        let _ = std::fs::remove_file(&tmp);
        a.duration_s = 5.0;
        b.duration_s = 5.0;
        assert_eq!(a, b, "{name}: the explicit defaults are the defaults");
        let (sa, ta) = run(&a);
        let (sb, tb) = run(&b);
        assert_eq!(ta, tb, "{name}: steps differ");
        let bits = |s: &Simulation| {
            s.trace()
                .rows()
                .iter()
                .flat_map(|r| {
                    r.state
                        .into_iter()
                        .chain(r.omega)
                        .chain(r.slip)
                        .chain(r.tau)
                        .map(f64::to_bits)
                })
                .collect::<Vec<u64>>()
        };
        assert_eq!(bits(&sa), bits(&sb), "{name}: traces differ");
        assert_eq!(sa.trace(), sb.trace());
        for st in &ta {
            assert_eq!(st.sent, Some(st.measurement), "{name}: no faults, all sent");
            assert_eq!(st.sent_k, st.k);
            assert_eq!(st.measurement.t_ns, st.truth.t_ns);
            assert_eq!(st.measurement.valid & measured::MEASURED_TORQUE, 0);
        }
    }
}

#[test]
fn a_100_hz_base_with_every_fault_runs() {
    let s = spec(
        "duration_s = 20.0\ndt_s = 0.01\n[sensors]\nprofile = \"lab\"\n\
         [sensors.position]\nrate_hz = 30.0\nsigma = 0.001\n\
         [link]\nloss_prob = 0.05\nburst_max = 3\njitter_s = 0.002\nlatency_periods = 2\n\
         [wheels]\nradius_scale = [1.03, 0.98]\n\
         [actuator]\ntorque_limit = 0.4\nreport_torque = true\ntorque_sigma = 0.01\n\
         [[slip.left]]\nfrom_s = 5.0\nto_s = 15.0\nvalue = 0.2\nsine_amplitude = 0.1\nsine_period_s = 3.0\n",
    );
    let (sim, steps) = run(&s);
    assert!(!sim.diverged());
    assert_eq!(steps.len(), 2000);
    // Lab sensors at 1 kHz are sampled every 100 Hz period, the 30 Hz position every 3rd.
    for st in &steps {
        let v = st.measurement.valid;
        assert_ne!(v & measured::ENCODERS, 0);
        assert_ne!(v & measured::MEASURED_TORQUE, 0);
        assert_eq!(
            v & measured::POSITION != 0,
            st.k % 3 == 0,
            "period {}",
            st.k
        );
    }
    let sent = steps.iter().filter(|st| st.sent.is_some()).count();
    assert!(sent > 1700 && sent < 1950, "{sent} delivered");
}

#[test]
fn the_example_of_the_doc_is_a_valid_plant() {
    let doc = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../docs/sim-faults.md");
    let text = std::fs::read_to_string(doc).unwrap();
    let block = text
        .split("```toml\n")
        .nth(1)
        .and_then(|b| b.split("```").next())
        .expect("a toml block");
    let tmp = std::env::temp_dir().join(format!("wmr-faults-doc-{}.toml", std::process::id()));
    std::fs::write(&tmp, block).unwrap();
    let loaded = PlantSpec::load_scenario(&tmp);
    let _ = std::fs::remove_file(&tmp);
    let (_, s) = loaded.expect("the doc's example loads");
    assert_eq!(s.link.latency_periods, 1);
    assert_eq!(s.wheels.radius_scale, [1.05, 1.05]);
    let (sim, steps) = run(&s);
    assert!(!sim.diverged());
    assert_eq!(steps.len(), 2000);
}
