//! `Path::at` and `Planner::reference_at` allocate nothing, for every path kind: a counting
//! global allocator sees zero allocations across many evaluations (the waypoint spline's
//! tables are built once, when the path is).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use wmr_planner::path::{WaypointPath, WaypointSpec};
use wmr_planner::{Path, Planner, PlannerSpec};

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
fn evaluating_a_path_allocates_nothing() {
    // A long closed loop: 200 points on a wavy circle.
    let ring: Vec<[f64; 2]> = (0..200)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / 200.0;
            let r = 5.0 + 0.3 * (7.0 * a).sin();
            [r * a.cos(), r * a.sin()]
        })
        .collect();
    let paths = [
        Path::default(),
        Path::FigureEight {
            cx: 0.0,
            cy: 0.0,
            amplitude: 1.0,
            omega: 0.5,
        },
        Path::Lemniscate {
            cx: 0.0,
            cy: 0.0,
            a: 1.0,
            omega: 0.5,
            rotation: 0.2,
        },
        Path::Waypoints(
            WaypointPath::new(WaypointSpec {
                points: vec![[0.0, 0.0], [1.0, 0.3], [2.0, 1.5], [3.0, 1.0]],
                v: 0.5,
                closed: false,
            })
            .unwrap(),
        ),
        Path::Waypoints(
            WaypointPath::new(WaypointSpec {
                points: ring,
                v: 1.0,
                closed: true,
            })
            .unwrap(),
        ),
    ];
    for path in paths {
        let planner = Planner::new(PlannerSpec {
            path: path.clone(),
            ..PlannerSpec::default()
        });
        let before = allocs();
        let mut sum = 0.0;
        for k in 0..20_000u64 {
            let t = k as f64 * 7.3e-3 - 1.0;
            let p = path.at(t);
            sum += p.x + p.theta + p.w_dot;
            sum += planner.reference_at(k * 7_300_000).x_r;
        }
        assert_eq!(allocs() - before, 0, "{path:?} allocated");
        assert!(sum.is_finite());
    }
}
