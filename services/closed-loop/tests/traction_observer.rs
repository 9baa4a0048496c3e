//! The slip observer against slip that emerges from the floor (the traction model, not the
//! prescribed schedule it was derived from): on a straight line onto a wet patch (μ 0.3), an
//! acceleration gives a traction slip and a deceleration a braking skid; fwnn-smo's published
//! estimate follows the true slip of both signs, ideal sensors. Measured values are printed
//! (`--nocapture`); thresholds are 2–3× them.

use wmr_control::{Controller, ControllerKind};
use wmr_loop::Scenario;
use wmr_planner::Planner;
use wmr_sim::Simulation;

/// A straight line along +x: dry μ 0.8 for x < 0.5 m, wet μ 0.3 beyond; the path runs at v0
/// until 1.5 s, then changes speed at `accel` [m/s²] to v1.
fn line(v0: f64, v1: f64, accel: f64) -> Scenario {
    Scenario::from_toml_str(
        &format!(
            "name = \"wet-line\"\neval_from_s = 1.0\n\
             [plant]\nduration_s = 4.0\n\
             [plant.initial]\nx = 0.0\ny = 0.0\ntheta = 0.0\nv = {v0:?}\nw = 0.0\n\
             [plant.disturbance]\namplitude = [0.0, 0.0]\n\
             [plant.floor]\nmu = 0.8\n\
             [[plant.floor.patches]]\nname = \"wet\"\nmu = 0.3\nx = [0.5, 1000.0]\ny = [-10.0, 10.0]\n\
             [planner.path]\nkind = \"line\"\nx0 = 0.0\ny0 = 0.0\ntheta0 = 0.0\nv0 = {v0:?}\n\
             accel_from_s = 1.5\naccel = {accel:?}\nv1 = {v1:?}\n"
        ),
        None,
    )
    .expect("scenario")
}

/// (RMS of î − i on the patch, mean true slip there, mean î there), both wheels pooled, over
/// the speed change.
fn observe(s: &Scenario) -> (f64, f64, f64) {
    let mut sim = Simulation::new(&s.plant).unwrap();
    let planner = Planner::new(s.planner.clone());
    let mut c = Controller::new(&s.controller_config(ControllerKind::FwnnSmo)).unwrap();
    let (mut sq, mut sum_i, mut sum_ih, mut n) = (0.0, 0.0, 0.0, 0usize);
    while !sim.is_done() {
        let st = sim.sample();
        let o = c.step(&st.measurement, &planner.reference_at(st.truth.t_ns));
        let t = st.truth.t_ns as f64 * 1e-9;
        if st.truth.mu == [0.3, 0.3] && (1.6..2.6).contains(&t) {
            for k in 0..2 {
                let e = o.i_hat[k] - st.truth.slip[k];
                sq += e * e;
                sum_i += st.truth.slip[k];
                sum_ih += o.i_hat[k];
                n += 1;
            }
        }
        sim.apply(o.tau);
    }
    assert!(n > 1000, "too few samples on the patch: {n}");
    let n = n as f64;
    ((sq / n).sqrt(), sum_i / n, sum_ih / n)
}

#[test]
fn the_observer_tracks_a_traction_slip_on_a_wet_patch() {
    let (rms, mean_i, mean_ih) = observe(&line(0.5, 1.5, 1.0));
    eprintln!(
        "accelerating on μ 0.3: true slip {mean_i:.4}, estimate {mean_ih:.4}, RMS error {rms:.2e}"
    );
    assert!(
        mean_i > 0.005,
        "the acceleration should make the wheels slip: {mean_i}"
    );
    assert!(rms <= 0.012, "RMS error {rms}"); // measured 3.5e-3 (skid), 4.5e-3 (traction); issue: 0.02
}

#[test]
fn a_braking_skid_is_estimated_with_its_sign() {
    let (rms, mean_i, mean_ih) = observe(&line(1.5, 0.3, 1.0));
    eprintln!(
        "braking on μ 0.3: true slip {mean_i:.4}, estimate {mean_ih:.4}, RMS error {rms:.2e}"
    );
    assert!(
        mean_i < -0.005,
        "the deceleration should make the wheels skid: {mean_i}"
    );
    assert!(
        mean_ih < 0.0,
        "a skid is a negative slip estimate: {mean_ih}"
    );
    assert!(rms <= 0.012, "RMS error {rms}"); // measured 3.5e-3 (skid), 4.5e-3 (traction); issue: 0.02
}
