//! `Controller::step` allocates nothing: a counting global allocator sees zero allocations
//! across thousands of steps of every controller kind, including missing signals, saturation
//! and a numerical-fault reset.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use wmr_control::{Controller, ControllerConfig, ControllerKind, OutputMode};
use wmr_model::{measured as sensor_valid, Measurement, Reference};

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
fn step_allocates_nothing() {
    for (kind, mode) in ControllerKind::ALL
        .into_iter()
        .map(|k| (k, OutputMode::Torque))
        .chain([(ControllerKind::FwnnSmo, OutputMode::Velocity)])
    {
        for rules in [3usize, 15] {
            let mut cfg = ControllerConfig {
                kind,
                mode,
                torque_limit: 2.0,
                speed_limit: Some(1.5),
                ..Default::default()
            };
            cfg.fwnn.rules = rules;
            let mut c = Controller::new(&cfg).unwrap();
            // Build every input before counting.
            let inputs: Vec<(Measurement, Reference)> = (0..3000u64)
                .map(|k| {
                    let t = k as f64 * 1e-3;
                    let mut valid = sensor_valid::ALL;
                    if k % 7 == 3 {
                        valid &= !sensor_valid::POSITION;
                    }
                    if k % 11 == 5 {
                        valid &= !sensor_valid::ENCODERS;
                    }
                    let s = Measurement {
                        t_ns: k * 1_000_000,
                        omega_l: 17.0 + (t * 3.0).sin(),
                        omega_r: 23.0 + (t * 2.0).cos(),
                        yaw_rate: 1.0,
                        x: 0.9 * t.cos(),
                        y: 0.9 * t.sin(),
                        theta: t + 1.5,
                        v: if k == 2000 { f64::NAN } else { 1.0 },
                        valid,
                        ..Default::default()
                    };
                    let r = Reference {
                        t_ns: k * 1_000_000,
                        x_r: t.cos(),
                        y_r: t.sin(),
                        theta_r: t + std::f64::consts::FRAC_PI_2,
                        v_r: 1.0,
                        w_r: if k == 2500 { f64::NAN } else { 1.0 },
                        ..Default::default()
                    };
                    (s, r)
                })
                .collect();
            let mut outs = Vec::with_capacity(inputs.len());
            let before = allocs();
            for (s, r) in &inputs {
                outs.push(c.step(s, r));
            }
            let after = allocs();
            assert_eq!(
                after - before,
                0,
                "{kind:?} ({mode:?}) with {rules} rules allocated in step"
            );
            if mode == OutputMode::Torque {
                assert!(
                    outs.iter().any(|o| o.saturated != 0),
                    "the test should exercise saturation"
                );
            } else {
                assert!(
                    outs.iter().any(|o| o.wheel_limited != 0),
                    "the test should exercise the wheel-speed caps"
                );
                assert!(outs.iter().all(|o| o.tau == [0.0; 2]), "no torque");
            }
            assert!(
                outs.iter().any(|o| o.numerical_fault),
                "the NaN reference should trip a reset"
            );
            assert!(outs
                .iter()
                .all(|o| o.tau.iter().chain(&o.omega_d).all(|v| v.is_finite())));
        }
    }
}
