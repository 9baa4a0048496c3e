//! The controller on a third-party physics plant: the MuJoCo robot (`sim-plant/mujoco`, in the
//! repository's `.venv`, installed by `dashboards/install.sh`) across processes, lockstep,
//! against the real `wmr-controller` and `wmr-planner`, with lab-grade sensor noise, on the
//! issue's floors: the paper's circle across a wet patch under the inner wheel and an icy
//! strip (`wet-patch-circle-lab`), a straight line accelerating across 1 m of ice
//! (`ice-strip-line-lab`), and the same line asking 2.2× what the ice gives
//! (`ice-strip-line-steep-lab`: the reference is slowed, status `TractionLimited`). Every
//! controller keeps the path; fwnn-smo keeps it best, or within a stated tie (the wet patch
//! since the gyro-noise fix of docs/control.md §16.6: 1.2×); no wheel spins, no sample is
//! refused, no watchdog trips. Without the MuJoCo plant the test is skipped on a developer's
//! machine and fails in CI (env `CI` set). Measured values are printed.

use std::path::Path;

use wmr_control::ControllerKind;
use wmr_loop::across::{run_across, AcrossRun, PlantExe};
use wmr_loop::procs::{free_endpoint, scenario, scratch_dir};
use wmr_loop::remote::WireRecorder;
use wmr_loop::Scenario;

fn mujoco_present() -> bool {
    if PlantExe::Mujoco.path().exists() {
        return true;
    }
    let msg = format!(
        "{} missing: run dashboards/install.sh",
        PlantExe::Mujoco.path().display()
    );
    assert!(std::env::var_os("CI").is_none(), "{msg}");
    eprintln!("skipped: {msg}");
    false
}

/// One MuJoCo run at a time: on two cores, parallel lockstep runs would only slow each other.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The trace's columns `names`, row by row.
fn columns(trace: &Path, names: &[&str]) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(trace).expect("trace");
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().expect("header").split(',').collect();
    let idx: Vec<usize> = names
        .iter()
        .map(|n| head.iter().position(|h| h == n).expect("column"))
        .collect();
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            idx.iter().map(|&i| f[i].parse().expect("number")).collect()
        })
        .collect()
}

/// On the paper's circle (radius 1 m about the origin): the time the robot first leaves the
/// icy strip (μ 0.08 under a wheel) [s] and its largest distance to the circle from 2 s after
/// that until the next patch [m].
fn after_the_ice(trace: &Path) -> (f64, f64) {
    let rows = columns(trace, &["t", "x", "y", "mu_l", "mu_r"]);
    let on_ice = |r: &Vec<f64>| r[3] == 0.08 || r[4] == 0.08;
    let first = rows
        .iter()
        .position(on_ice)
        .expect("the robot crosses the ice");
    let exit = first
        + rows[first..]
            .iter()
            .position(|r| !on_ice(r))
            .expect("and leaves it");
    let t_exit = rows[exit][0];
    let worst = rows[exit..]
        .iter()
        .take_while(|r| r[3] != 0.3 && r[4] != 0.3 && !on_ice(r))
        .filter(|r| r[0] >= t_exit + 2.0)
        .map(|r| (r[1].hypot(r[2]) - 1.0).abs())
        .fold(0.0, f64::max);
    (t_exit, worst)
}

fn run_all(name: &str) -> Vec<(ControllerKind, AcrossRun)> {
    let _one = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    let file = scenario(name);
    let sc = Scenario::load(&file).expect("scenario");
    let dir = scratch_dir(&format!("mujoco-{name}"));
    let endpoint = free_endpoint();
    let recorder = WireRecorder::connect(&endpoint, "r1");
    let runs = ControllerKind::ALL
        .iter()
        .map(|&kind| {
            let run = run_across(PlantExe::Mujoco, &endpoint, Path::new(&file), &sc, kind, &dir, &recorder)
                .unwrap_or_else(|e| panic!("{name} with {kind}: {e}"));
            let (s, w) = (&run.summary, &run.wire);
            eprintln!(
                "{name} {kind}: diverged {}, cross-track {:.3e} m, max position {:.3e} m, spin {:.3} s, \
                 peak τ {:.2} N·m, refused {}, watchdog trips {}",
                s.diverged, s.traction.max_cross_track, s.traction.max_position,
                s.traction.max_spin_s, s.torque.peak, w.refused, w.watchdog_trips
            );
            (kind, run)
        })
        .collect();
    runs
}

/// The conditions for every controller, and fwnn-smo's cross-track bound [m]; fwnn-smo
/// no worse than fwnn than by the factor `tie` (1: strictly better or equal).
fn check(
    name: &str,
    runs: &[(ControllerKind, AcrossRun)],
    smo_max: f64,
    others_max: f64,
    tie: f64,
) {
    for (kind, run) in runs {
        let (s, w) = (&run.summary, &run.wire);
        assert!(!s.diverged, "{name} {kind} diverged");
        let bound = if *kind == ControllerKind::FwnnSmo {
            smo_max
        } else {
            others_max
        };
        assert!(
            s.traction.max_cross_track <= bound,
            "{name} {kind}: cross-track {} > {bound}",
            s.traction.max_cross_track
        );
        assert!(
            s.traction.max_spin_s <= 0.2,
            "{name} {kind}: spin {} s",
            s.traction.max_spin_s
        );
        assert_eq!(w.refused, 0, "{name} {kind}: refused samples");
        assert_eq!(w.watchdog_trips, 0, "{name} {kind}: watchdog trips");
    }
    if let Some(dir) = runs.first().and_then(|(_, r)| r.trace.parent()) {
        let _ = std::fs::remove_dir_all(dir);
    }
    let x = |k: ControllerKind| {
        runs.iter()
            .find(|(kind, _)| *kind == k)
            .map(|(_, r)| r.summary.traction.max_cross_track)
            .unwrap()
    };
    assert!(
        x(ControllerKind::FwnnSmo) <= tie * x(ControllerKind::Fwnn),
        "{name}: fwnn-smo {} worse than fwnn {}",
        x(ControllerKind::FwnnSmo),
        x(ControllerKind::Fwnn)
    );
}

#[test]
fn a_wet_patch_and_an_icy_strip_on_the_circle() {
    if !mujoco_present() {
        return;
    }
    // Measured: cross-track fwnn-smo 1.72e-2 m, fwnn 1.52e-2, asmc 1.44e-2 (required:
    // fwnn-smo ≤ 5 cm on the ice). Until the gyro-noise fix (docs/control.md §16.6) the
    // baselines were at 2.24e-2 and fwnn-smo (1.75e-2) led; that fix helped the two
    // encoder-fed baselines most, and on this floor fwnn-smo is now up to 15 % behind fwnn: a
    // tie bound of 1.2 (the Rust traction model still has fwnn-smo ahead, 2.1 vs 3.2 cm).
    let runs = run_all("wet-patch-circle-lab");
    let (t_exit, worst) = after_the_ice(&runs[0].1.trace);
    check("wet-patch-circle-lab", &runs, 0.05, 0.07, 1.2);
    eprintln!(
        "fwnn-smo leaves the ice at {t_exit:.2} s; from 2 s later, {worst:.2e} m off the circle"
    );
    // Measured 6.7e-4 m (the ice left at 4.81 s); the issue asks ≤ 5 mm within 2 s.
    assert!(worst <= 2e-3, "{worst} m off the circle 2 s after the ice");
}

#[test]
fn a_straight_line_accelerating_across_ice() {
    if !mujoco_present() {
        return;
    }
    // Measured: cross-track 6.46e-4 m (fwnn-smo), 6.39e-4 (fwnn), 6.42e-4 (asmc): a tie at
    // the pose noise's own level, so fwnn-smo may be up to 10 % behind fwnn here.
    check(
        "ice-strip-line-lab",
        &run_all("ice-strip-line-lab"),
        2e-3,
        2e-3,
        1.1,
    );
}

#[test]
fn a_line_asking_more_than_the_ice_gives_is_slowed_and_caught_up() {
    if !mujoco_present() {
        return;
    }
    let runs = run_all("ice-strip-line-steep-lab");
    // Measured: cross-track 6.4e-4 m (fwnn-smo), 2.8e-3 (fwnn), 1.9e-3 (asmc); 17 % of the
    // statuses TractionLimited, the reference up to 0.29 s behind its path.
    check("ice-strip-line-steep-lab", &runs, 2e-3, 8e-3, 1.0);
    for (kind, run) in &runs {
        let w = &run.wire;
        assert!(
            w.traction_limited > 0.05 && w.max_ref_delay_s > 0.1,
            "{kind}: the reference was not slowed: {w:?}"
        );
    }
}
