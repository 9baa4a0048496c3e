//! Warm start from a checkpoint, in process with the simulated plant: a controller "killed" at
//! t = 9 s on `paper-circle-slip` (both wheels slipping) is replaced by a fresh one that either
//! starts cold or loads a checkpoint taken `age` earlier; the plant just continues (as the
//! lockstep plant does). Deterministic: no wall clock, no RNG beyond the scenario's seed.

use std::path::PathBuf;

use wmr_control::{Controller, ControllerKind, Learned};
use wmr_loop::Scenario;
use wmr_model::tracking_error;
use wmr_planner::Planner;
use wmr_sim::Simulation;

const KILL_AT: u64 = 9_000;
const WINDOW: u64 = 3_000;

fn scenario(name: &str) -> Scenario {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../sim-plant/scenarios")
        .join(format!("{name}.toml"));
    Scenario::load(&p).unwrap()
}

/// What the restarted controller loads.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Warm {
    Cold,
    /// Only the learned parameters (FWNN weights / ASMC gains), as before the warm start.
    LearnedOnly,
    /// Learned parameters and the slip prior.
    Slip,
    /// Learned parameters and the e_I prior.
    Integral,
    /// Everything `Controller::learned` returns.
    Full,
}

fn strip(l: &Learned, w: Warm) -> Learned {
    let mut l = l.clone();
    match w {
        Warm::LearnedOnly => {
            l.slip = None;
            l.e_i = None;
        }
        Warm::Slip => l.e_i = None,
        Warm::Integral => l.slip = None,
        Warm::Cold | Warm::Full => {}
    }
    l
}

/// Max |y_e| [m], max |θ_e| [rad] of the true pose over the window after the restart; the
/// checkpoint is the one `age_steps` steps before the kill (its `t_ns` is then `age_steps + 1`
/// periods before the first step of the restarted controller).
fn restart(sc: &Scenario, kind: ControllerKind, age_steps: u64, warm: Warm) -> (f64, f64) {
    restart_with(sc, kind, age_steps, |l| strip(l, warm), warm == Warm::Cold)
}

fn restart_with(
    sc: &Scenario,
    kind: ControllerKind,
    age_steps: u64,
    edit: impl Fn(&Learned) -> Learned,
    cold: bool,
) -> (f64, f64) {
    let cfg = sc.controller_config(kind);
    let mut sim = Simulation::new(&sc.plant).unwrap();
    let planner = Planner::new(sc.planner.clone());
    let mut ctrl = Controller::new(&cfg).unwrap();
    let mut ckpt = None;
    while sim.step_index() < KILL_AT {
        if sim.step_index() == KILL_AT - age_steps {
            ckpt = ctrl.learned();
        }
        let st = sim.sample();
        let r = planner.reference_at(st.truth.t_ns);
        sim.apply(ctrl.step(&st.measurement, &r).tau);
    }
    if age_steps == 0 {
        ckpt = ctrl.learned();
    }
    let mut ctrl = Controller::new(&cfg).unwrap();
    if !cold {
        ctrl.load_learned(&edit(&ckpt.unwrap())).unwrap();
    }
    let mut worst = (0.0f64, 0.0f64);
    for _ in 0..WINDOW {
        let st = sim.sample();
        let r = planner.reference_at(st.truth.t_ns);
        sim.apply(ctrl.step(&st.measurement, &r).tau);
        let [x, y, theta] = st.truth.pose;
        let e = tracking_error(x, y, theta, &r);
        worst = (worst.0.max(e.y_e.abs()), worst.1.max(e.theta_e.abs()));
    }
    assert!(!sim.diverged());
    worst
}

/// The numbers behind docs/control.md, "Checkpoint and warm start"
/// (`cargo test --release -p wmr-loop --test warm_start -- --ignored --nocapture`).
#[test]
#[ignore]
fn table() {
    for (name, kind) in [
        ("paper-circle-slip", ControllerKind::FwnnSmo),
        ("paper-circle-slip-lab", ControllerKind::FwnnSmo),
        ("figure-eight-slip", ControllerKind::FwnnSmo),
        ("paper-circle-slip", ControllerKind::Asmc),
    ] {
        let sc = scenario(name);
        for age in [0u64, 50, 100, 300, 900, 1001] {
            for w in [
                Warm::Cold,
                Warm::LearnedOnly,
                Warm::Slip,
                Warm::Integral,
                Warm::Full,
            ] {
                if w == Warm::Cold && age > 0 {
                    continue;
                }
                let (y, th) = restart(&sc, kind, age, w);
                eprintln!(
                    "| {name} | {kind} | {age} ms | {w:?} | {y:.3e} | {th:.3e} |",
                    kind = kind.name()
                );
            }
        }
    }
}

#[test]
fn a_warm_restart_while_slipping_has_a_much_smaller_transient_than_a_cold_one() {
    let sc = scenario("paper-circle-slip");
    let kind = ControllerKind::FwnnSmo;
    let cold = restart(&sc, kind, 0, Warm::Cold);
    // The FWNN weights alone do not help reliably (docs/control.md §12); the slip prior does.
    for age in [0, 50, 300] {
        let warm = restart(&sc, kind, age, Warm::Full);
        assert!(
            warm.0 * 10.0 < cold.0 && warm.1 * 10.0 < cold.1,
            "age {age} ms: warm {warm:?} vs cold {cold:?}"
        );
    }
    // Measured (docs/control.md): cold 2.05e-5 m / 3.04e-4 rad, warm ≤ 8.4e-7 m / 2.1e-6 rad.
    assert!(cold.0 > 1e-5 && cold.1 > 1e-4, "{cold:?}");
}

#[test]
fn a_stale_or_future_checkpoint_restores_only_the_learned_parameters() {
    let sc = scenario("paper-circle-slip");
    let kind = ControllerKind::FwnnSmo;
    // Older than warm_start_max_age_s (1 s): exactly the learned-only restart.
    assert_eq!(
        restart(&sc, kind, 1001, Warm::Full),
        restart(&sc, kind, 1001, Warm::LearnedOnly)
    );
    // From the future (a robot whose clock restarted): ignored as well.
    let future = |l: &Learned| Learned {
        t_ns: l.t_ns.map(|t| t + 10_000_000_000),
        ..l.clone()
    };
    assert_eq!(
        restart_with(&sc, kind, 0, future, false),
        restart(&sc, kind, 0, Warm::LearnedOnly)
    );
    // warm_start_max_age_s = 0 disables the priors.
    let off = sc
        .clone()
        .with_controller_overrides("warm_start_max_age_s = 0.0")
        .unwrap();
    assert_eq!(
        restart(&off, kind, 0, Warm::Full),
        restart(&off, kind, 0, Warm::LearnedOnly)
    );
}

#[test]
fn the_integral_prior_is_used_only_from_a_checkpoint_younger_than_one_over_lambda() {
    let sc = scenario("paper-circle-slip");
    let kind = ControllerKind::FwnnSmo;
    // Λ = 10 s⁻¹: at 300 ms the integral is dropped, so Full = Slip exactly; at 50 ms it is used.
    assert_eq!(
        restart(&sc, kind, 300, Warm::Full),
        restart(&sc, kind, 300, Warm::Slip)
    );
    assert_ne!(
        restart(&sc, kind, 50, Warm::Full),
        restart(&sc, kind, 50, Warm::Slip)
    );
}

#[test]
fn checkpoint_json_round_trips_and_the_fwnn_only_format_still_loads() {
    let sc = scenario("paper-circle-slip");
    let cfg = sc.controller_config(ControllerKind::FwnnSmo);
    let planner = Planner::new(sc.planner.clone());
    let mut sim = Simulation::new(&sc.plant).unwrap();
    let mut c = Controller::new(&cfg).unwrap();
    for _ in 0..7_000 {
        let st = sim.sample();
        let r = planner.reference_at(st.truth.t_ns);
        sim.apply(c.step(&st.measurement, &r).tau);
    }
    let l = c.learned().unwrap();
    let slip = l.slip.unwrap();
    assert!(slip[0] > 0.25 && slip[1] > 0.15, "{slip:?}");
    assert_eq!(l.t_ns, Some(6_999_000_000));
    let text = serde_json::to_string(&l).unwrap();
    let back: Learned = serde_json::from_str(&text).unwrap();
    assert_eq!(back, l);
    // The earlier checkpoint file held only the FWNN weights, at the top level.
    let old = serde_json::to_string(l.fwnn.as_ref().unwrap()).unwrap();
    let back: Learned = serde_json::from_str(&old).unwrap();
    assert_eq!(back.fwnn, l.fwnn);
    assert!(back.slip.is_none() && back.e_i.is_none() && back.t_ns.is_none());
    let mut fresh = Controller::new(&cfg).unwrap();
    fresh.load_learned(&back).unwrap();
    assert_eq!(fresh.learned().unwrap().fwnn, l.fwnn);
    // ASMC checkpoints its adaptive gains.
    let cfg = sc.controller_config(ControllerKind::Asmc);
    let mut a = Controller::new(&cfg).unwrap();
    let mut sim = Simulation::new(&sc.plant).unwrap();
    for _ in 0..5_000 {
        let st = sim.sample();
        let r = planner.reference_at(st.truth.t_ns);
        sim.apply(a.step(&st.measurement, &r).tau);
    }
    let k = a.learned().unwrap();
    assert!(k.fwnn.is_none() && k.slip.is_none());
    let mut b = Controller::new(&cfg).unwrap();
    b.load_learned(&serde_json::from_str(&serde_json::to_string(&k).unwrap()).unwrap())
        .unwrap();
    assert_eq!(b.learned().unwrap().asmc_k_hat, k.asmc_k_hat);
}
