//! A period of the traction model allocates nothing (`sample` + `apply`, with floor patches,
//! a payload switch, lab sensor noise and a torque limit), nor one of either model with every
//! fault of `docs/sim-faults.md` on (loss, jitter, latency, radius scale, torque report, a
//! sinusoidal slip): a counting global allocator sees zero allocations after
//! `Simulation::new`.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use wmr_sim::{PlantSpec, Simulation};

struct Counting;
thread_local! {
    static COUNT: Cell<u64> = const { Cell::new(0) };
}
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(p, l, n) }
    }
}
#[global_allocator]
static A: Counting = Counting;

fn allocs() -> u64 {
    COUNT.with(|c| c.get())
}

#[test]
fn a_traction_period_allocates_nothing() {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    for name in [
        "wet-patch-circle-lab",
        "payload-step",
        "figure-eight-mixed-floor",
    ] {
        let (_, mut s) = PlantSpec::load_scenario(&dir.join(format!("{name}.toml"))).unwrap();
        s.duration_s = 10.0;
        s.actuator.torque_limit = Some(1.0);
        let mut sim = Simulation::new(&s).unwrap();
        let before = allocs();
        let mut k = 0.0f64;
        while !sim.is_done() {
            let m = sim.sample().measurement;
            k += 1.0;
            sim.apply([0.3 * (k * 1e-3).sin() - 0.1 * m.omega_l * 1e-2, 0.4]);
        }
        assert_eq!(allocs() - before, 0, "{name}");
        assert_eq!(sim.trace().rows().len(), 10_000);
    }
}

#[test]
fn a_period_with_every_fault_allocates_nothing() {
    let faults =
        "[link]\nloss_prob = 0.05\nburst_max = 4\njitter_s = 0.0003\nlatency_periods = 5\n\
                  [wheels]\nradius_scale = [1.05, 0.97]\n\
                  [actuator]\ntorque_limit = 0.6\nreport_torque = true\ntorque_sigma = 0.01\n\
                  [sensors]\nprofile = \"lab\"\n";
    let slip = "[[slip.left]]\nfrom_s = 1.0\nto_s = 4.0\nvalue = 0.2\nto_value = 0.3\n\
                sine_amplitude = 0.1\nsine_period_s = 0.5\n";
    let floor = "[floor]\nmu = 0.5\n";
    for extra in [slip, floor] {
        let mut s: PlantSpec =
            toml::from_str(&format!("duration_s = 5.0\n{faults}{extra}")).unwrap();
        s.resolve(None).unwrap();
        let mut sim = Simulation::new(&s).unwrap();
        let before = allocs();
        let mut tau = [0.0; 2];
        let mut sent = 0;
        while !sim.is_done() {
            if let Some(m) = sim.sample().sent {
                sent += 1;
                tau = [0.3 - 0.01 * m.omega_l, 0.4 - 0.01 * m.omega_r];
            }
            sim.apply(tau);
        }
        assert_eq!(allocs() - before, 0, "{extra}");
        assert_eq!(sim.trace().rows().len(), 5_000);
        assert!(sent > 4000 && sent < 5000, "{sent}");
    }
}
