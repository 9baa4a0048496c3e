//! Bounded soak: one `wmr-controller` process (with its planner: a [`Rig`]) drives
//! the paper's circle (`paper-circle-slip`: an `arc` path, defined for all time, with the
//! slip schedule in the first 14 s and the disturbance torque all along) for 600 s of
//! simulated time with a lockstep `wmr-plant` at 1 kHz, then — the same controller and
//! planner, the base restarted from seq 0 — 120 s with a real-time plant at 1 kHz.
//!
//! Every second the test reads the controller's and the planner's resident memory (`VmRSS`
//! of `/proc/<pid>/status`) and the controller's CPU time (`utime + stime` of
//! `/proc/<pid>/stat`). The runs are cut into windows of robot time (lockstep: 20 of 30 s;
//! real time: 10 s each), and per window it measures the loop's speed (steps/s, from the
//! `seq` and arrival times of the status stream), the controller's CPU time per step, its own
//! step time (median `status.compute_ns`) and, in real time, the answers' lag behind the
//! plant's schedule (median of arrival − seq·period, less the smallest seen: round trip plus
//! wake-up lateness). Asserted: both runs complete, no divergence, nothing rejected, every
//! torque within the torque limit; tracking holds to the end (in real time only when the
//! plant was scheduled on time: a plant thread starved by other work on the two cores is not
//! the controller's doing, and the test says so instead); the controller's memory after the
//! warm-up (the first 60 s of robot time) grows by less than 4 MiB and 10 %; and the last three
//! windows' latency figures (median) are within a small factor of the first three's after
//! the warm-up: other tests share the cores, so speed is judged loosely (3×), CPU per step
//! and step time more tightly (2×, 3×).
//!
//! ```text
//! cargo test --release -p wmr-tests --test soak -- --nocapture                  # ~3.5 min
//! WMR_SOAK_S=3600 cargo test --release -p wmr-tests --test soak -- --nocapture  # 1 h of robot time in lockstep + 12 min real time
//! ```
//! `WMR_SOAK_S` is the lockstep part in simulated seconds (default 600, at least 300); the
//! real-time part is a fifth of it; the windows and every timeout scale with the two.

use std::time::{Duration, Instant};

use serde_json::Value;
use wmr_protocol::{CommandKind, ControllerMode, ModeReason};
use wmr_tests::*;

const SCENARIO: &str = "paper-circle-slip";
const ROBOT: &str = "r1";
const PERIOD_US: f64 = 1_000.0;
/// Windows compared at each end of a run.
const ENDS: usize = 3;
/// `sysconf(_SC_CLK_TCK)` on Linux.
const CLK_TCK: f64 = 100.0;

/// Resident memory of a process [KiB].
fn rss_kib(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

/// CPU time (user + system) of a process [s].
fn cpu_s(pid: u32) -> Option<f64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name (which may hold spaces): state is field 3, utime 14.
    let rest = &s[s.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / CLK_TCK)
}

fn load1() -> f64 {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse().ok())
        .unwrap_or(f64::NAN)
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// What one window of robot time saw.
#[derive(Debug, Default, Clone)]
struct Window {
    /// Steps per second (status seq over arrival time).
    steps_per_s: f64,
    /// Controller CPU time per step [µs].
    cpu_us: f64,
    /// Median controller step time [µs].
    compute_us: f64,
    /// Median of arrival − seq·period of the answers [µs, from the run's start].
    lag_us: f64,
    /// Smallest of the same.
    lag_min_us: f64,
    /// Largest |x_e|, |y_e|, |θ_e| in the statuses while tracking.
    max_err: [f64; 3],
    /// Largest |τ| answered.
    max_tau: f64,
    /// Answers seen.
    answers: usize,
    /// Statuses not in mode Tracking.
    not_tracking: usize,
    /// Largest controller RSS sampled [KiB].
    rss_kib: u64,
    /// 1-minute load average at the last sample.
    load: f64,
    /// Controller stalls (its process starved ≥ `service.stall_s`) noticed in the window.
    stalls: u64,
    /// Watchdog trips in the window.
    trips: u64,
    /// Statuses saying the reference was stale or missing.
    ref_stale: usize,
}

/// Accumulates one window.
#[derive(Default)]
struct Acc {
    status: Vec<(f64, u64)>,
    compute: Vec<f64>,
    lag: Vec<f64>,
    /// (seq, controller CPU [s]) at each sample of the window.
    cpu: Vec<(u64, f64)>,
    w: Window,
}

impl Acc {
    fn close(mut self) -> Window {
        let mut w = self.w;
        if let (Some(a), Some(b)) = (self.status.first(), self.status.last()) {
            if b.0 > a.0 && b.1 > a.1 {
                w.steps_per_s = (b.1 - a.1) as f64 / (b.0 - a.0);
            }
        }
        w.cpu_us = match (self.cpu.first(), self.cpu.last()) {
            (Some(a), Some(b)) if b.0 > a.0 => (b.1 - a.1) / (b.0 - a.0) as f64 * 1e6,
            _ => f64::NAN,
        };
        w.compute_us = median(&mut self.compute);
        w.lag_us = median(&mut self.lag);
        w.lag_min_us = self.lag.first().copied().unwrap_or(f64::NAN);
        w
    }
}

/// The windows of one run, by robot time.
struct Windows {
    win_ns: u64,
    acc: Vec<Acc>,
}

impl Windows {
    fn at(&mut self, t_ns: u64) -> &mut Acc {
        let i = (t_ns / self.win_ns) as usize;
        if self.acc.len() <= i {
            self.acc.resize_with(i + 1, Acc::default);
        }
        &mut self.acc[i]
    }
}

/// One plant run and what was sampled meanwhile.
struct Phase {
    run: PlantRun,
    windows: Vec<Window>,
    /// (robot time [s], controller KiB, planner KiB), every second of wall time.
    rss: Vec<(f64, u64, u64)>,
    /// The controller's config reply after the run (counters).
    reply: Value,
}

/// Runs a `clock` plant for `duration_s` (simulated) in windows of `window_s` of robot time,
/// sampling every second, and returns once it has exited (killed after `timeout`).
fn phase(rig: &Rig, clock: &str, duration_s: f64, window_s: f64, timeout: Duration) -> Phase {
    let ctrl = rig.controller.as_ref().expect("controller").pid();
    let planner = rig.planners[0].pid();
    let file = scenario(SCENARIO);
    let dur = duration_s.to_string();
    rig.rec.clear();
    let start = Instant::now();
    let mut plant = start_plant(
        &rig.endpoint,
        &[
            "--robot",
            ROBOT,
            "--scenario",
            file.to_str().unwrap(),
            "--clock",
            clock,
            "--duration-s",
            &dur,
        ],
    );
    let deadline = start + timeout;
    let mut win = Windows {
        win_ns: (window_s * 1e9) as u64,
        acc: vec![],
    };
    let mut rss = vec![];
    let (mut seq, mut t_ns) = (0u64, 0u64);
    let end_ns = (duration_s * 1e9) as u64;
    let counts = |r: &Value| (num(r, "stalls") as u64, num(r, "watchdog_trips") as u64);
    let mut last_counts = counts(&rig.rec.query_config(ROBOT).expect("config reply"));
    let mut tick = start;
    let mut take = |win: &mut Windows, seq: &mut u64, t_ns: &mut u64| {
        let torques = rig.rec.torques();
        let statuses = rig.rec.statuses();
        // (What arrives between the copy and the clear is not seen: a handful of messages;
        // clearing keeps the recorder's memory bounded over an hour.)
        rig.rec.clear();
        // (The stop after the previous run carries that run's clock: left out.)
        for (at, c) in &torques {
            if c.kind != CommandKind::Answer || c.t_ns > end_ns {
                continue;
            }
            let a = win.at(c.t_ns);
            let t_us = at.duration_since(start).as_secs_f64() * 1e6;
            a.lag.push(t_us - c.seq as f64 * PERIOD_US);
            a.w.max_tau = a.w.max_tau.max(c.tau_l.abs()).max(c.tau_r.abs());
            a.w.answers += 1;
        }
        for (at, s) in statuses.iter().filter(|(_, s)| s.t_ns <= end_ns) {
            (*seq, *t_ns) = (s.seq, s.t_ns);
            let a = win.at(s.t_ns);
            a.status
                .push((at.duration_since(start).as_secs_f64(), s.seq));
            a.compute.push(s.compute_ns as f64 / 1e3);
            if matches!(
                s.reason,
                ModeReason::ReferenceStale | ModeReason::NoReference
            ) {
                a.w.ref_stale += 1;
            }
            if s.mode == ControllerMode::Tracking {
                for (m, e) in a.w.max_err.iter_mut().zip([s.x_e, s.y_e, s.theta_e]) {
                    *m = m.max(e.abs());
                }
            } else {
                a.w.not_tracking += 1;
            }
        }
        let kib = rss_kib(ctrl).expect("controller alive");
        rss.push((
            *t_ns as f64 / 1e9,
            kib,
            rss_kib(planner).expect("planner alive"),
        ));
        let cpu = cpu_s(ctrl).expect("controller alive");
        let a = win.at(*t_ns);
        a.cpu.push((*seq, cpu));
        a.w.rss_kib = a.w.rss_kib.max(kib);
        a.w.load = load1();
        if let Some(r) = rig.rec.query_config(ROBOT) {
            let now = counts(&r);
            a.w.stalls += now.0 - last_counts.0;
            a.w.trips += now.1 - last_counts.1;
            last_counts = now;
        }
    };
    loop {
        // The sampling period (not a wait for an event: the plant's exit below is the event).
        tick += Duration::from_secs(1);
        std::thread::sleep(tick.saturating_duration_since(Instant::now()));
        take(&mut win, &mut seq, &mut t_ns);
        if !plant.is_running() {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "{clock} plant still running after {timeout:?}"
        );
    }
    let run = finish_plant(plant, UP);
    take(&mut win, &mut seq, &mut t_ns);
    let reply = rig.rec.query_config(ROBOT).expect("config reply");
    Phase {
        run,
        windows: win.acc.into_iter().map(Acc::close).collect(),
        rss,
        reply,
    }
}

/// Median of `f` over the first [`ENDS`] windows from index `from` and over the last
/// [`ENDS`].
fn ends(windows: &[Window], from: usize, f: impl Fn(&Window) -> f64) -> (f64, f64) {
    assert!(
        windows.len() >= from + 2 * ENDS,
        "only {} windows",
        windows.len()
    );
    let mut first: Vec<f64> = windows[from..from + ENDS].iter().map(&f).collect();
    let mut last: Vec<f64> = windows[windows.len() - ENDS..].iter().map(&f).collect();
    (median(&mut first), median(&mut last))
}

fn print(name: &str, p: &Phase, window_s: f64, lag0: f64) {
    eprintln!(
        "\n{name}: | window [s robot time] | steps/s | ctrl CPU µs/step | step µs | answer lag µs | max |x_e| m | max |y_e| m | max |θ_e| rad | max |τ| N·m | answers | not tracking | ctrl RSS KiB | load | stalls | watchdog trips | ref stale |"
    );
    for (i, w) in p.windows.iter().enumerate() {
        eprintln!(
            "| {:.0}–{:.0} | {:.0} | {:.1} | {:.2} | {:.1} | {:.2e} | {:.2e} | {:.2e} | {:.3} | {} | {} | {} | {:.2} | {} | {} | {} |",
            i as f64 * window_s,
            (i + 1) as f64 * window_s,
            w.steps_per_s,
            w.cpu_us,
            w.compute_us,
            w.lag_us - lag0,
            w.max_err[0],
            w.max_err[1],
            w.max_err[2],
            w.max_tau,
            w.answers,
            w.not_tracking,
            w.rss_kib,
            w.load,
            w.stalls,
            w.trips,
            w.ref_stale
        );
    }
    let r = &p.reply;
    eprintln!(
        "{name}: controller after the run: watchdog_trips {} stalls {} reference_rate_limited {} counters {}",
        r["watchdog_trips"], r["stalls"], r["reference_rate_limited"], r["counters"]
    );
    eprintln!("{name}: plant {}", p.run.stdout.trim_end());
}

#[test]
fn soak_lockstep_then_real_time_memory_and_latency_do_not_drift() {
    let soak_s: f64 = std::env::var("WMR_SOAK_S")
        .ok()
        .map(|s| s.parse().expect("WMR_SOAK_S: seconds"))
        .unwrap_or(600.0);
    assert!(soak_s >= 300.0, "WMR_SOAK_S must be at least 300 s");
    let rt_s = (soak_s / 5.0).round();
    let (lock_win, rt_win) = (soak_s / 20.0, rt_s / 12.0);
    // Memory warm-up: the first 60 s of robot time (at 600 s), in lockstep.
    let warmup_s = soak_s / 10.0;
    let sc = Scenario::load(&scenario(SCENARIO)).expect("scenario");
    let limit = sc.controller_config(ControllerKind::FwnnSmo).torque_limit;

    // Log level error: a lockstep plant trips the 5 ms wall-clock watchdog whenever it is
    // descheduled; the counts are printed from the controller's config reply instead.
    // The default reference budget (4 per accepted sample) follows the robot's clock: a first
    // version counted 5 000/s of wall time, below what a lockstep run at 5–10 k steps/s
    // sends, and the robot lost the path for lack of references (docs/performance.md, "Soak").
    let rig = Rig::start_with_log(
        "soak",
        SCENARIO,
        "fwnn-smo",
        "robots = [\"r1\"]",
        &[(ROBOT, SCENARIO)],
        ROBOT,
        "error",
    );
    let t0 = Instant::now();
    // Lockstep runs at ≥ 1 000 steps/s even on a loaded machine (3 000–8 000 measured).
    let lock = phase(
        &rig,
        "lockstep",
        soak_s,
        lock_win,
        Duration::from_secs_f64(soak_s + 120.0),
    );
    let t1 = Instant::now();
    let real = phase(
        &rig,
        "realtime",
        rt_s,
        rt_win,
        Duration::from_secs_f64(rt_s + 60.0),
    );
    eprintln!(
        "wall time: lockstep {:.1} s, real time {:.1} s",
        (t1 - t0).as_secs_f64(),
        t1.elapsed().as_secs_f64()
    );

    let lag0 = real
        .windows
        .iter()
        .map(|w| w.lag_min_us)
        .fold(f64::INFINITY, f64::min);
    print("lockstep", &lock, lock_win, f64::NAN);
    print("realtime", &real, rt_win, lag0);

    // Both runs complete, no divergence, nothing rejected, torques within the limit.
    for (name, p, secs) in [("lockstep", &lock, soak_s), ("realtime", &real, rt_s)] {
        assert!(p.run.success(), "{name} plant failed: {}", p.run.stdout);
        let s = p.run.summary.as_ref().expect("plant JSON");
        assert_eq!(s["diverged"], false, "{name}: {s}");
        assert_eq!(num(s, "loop.steps"), (secs * 1e3).round(), "{name}: {s}");
        assert_eq!(num(s, "loop.rejected"), 0.0, "{name}: {s}");
        let tau = p.windows.iter().map(|w| w.max_tau).fold(0.0, f64::max);
        assert!(tau <= limit, "{name}: |τ| {tau} > limit {limit}");
        assert!(tau > 0.0, "{name}: no torque seen");
        let c = &p.reply["counters"];
        for key in ["non_finite", "out_of_range", "malformed", "bad_magic"] {
            assert_eq!(num(c, key), 0.0, "{name} {key}: {c}");
        }
    }
    // (`stale_sequence` is not asserted: it counts references refused, printed above.)
    let c = &lock.reply["counters"];
    assert_eq!(
        num(c, "sensor_accepted"),
        soak_s * 1e3,
        "lockstep: every sample stepped once: {c}"
    );

    // Tracking holds to the end: after the warm-up (the slip schedule ends at 14 s) every
    // window's largest error stays ≤ 1 mm / 1 mrad (measured: 7.5e-7 m, 6.5e-7 rad) — except
    // windows in which or shortly after which the controller stalled (its process starved
    // ≥ `service.stall_s` by other work: it restarts its dynamic state by design, and the
    // transient is printed, not judged) and, in real time, windows in which the plant could
    // not run its periods (fewer than 99 % answered: the plant thread was starved).
    let lock_from = (warmup_s / lock_win).ceil() as usize;
    let judge = |name: &str, p: &Phase, from: usize, periods: f64| {
        let mut judged = 0;
        for (i, w) in p.windows.iter().enumerate().skip(from) {
            let stalled = p.windows[i.saturating_sub(2)..=i]
                .iter()
                .any(|w| w.stalls > 0);
            if stalled || (w.answers as f64) < 0.99 * periods {
                eprintln!(
                    "{name}: window {i} not judged (stalls nearby: {stalled}, answers {}): max |y_e| {:.2e} m",
                    w.answers, w.max_err[1]
                );
                continue;
            }
            judged += 1;
            for (e, v) in ["x_e", "y_e", "theta_e"].iter().zip(w.max_err) {
                assert!(v <= 1e-3, "{name}: window {i}: max |{e}| {v:.3e}");
            }
        }
        eprintln!(
            "{name}: tracking judged in {judged} of {} windows",
            p.windows.len() - from
        );
        judged
    };
    let judged = judge("lockstep", &lock, lock_from, lock_win * 1e3);
    assert!(judged > 0, "lockstep: no window without a stall");
    judge("realtime", &real, 1, rt_win * 1e3);

    // Memory: after the warm-up the controller's RSS stays within a bound of its value then,
    // within each run (samples up to 95 % of its robot time: the plant's exit and the next
    // plant's session are steps, not drift), and over both runs together.
    let span = |p: &Phase, from_s: f64, to_s: f64, f: fn(&(f64, u64, u64)) -> u64| {
        let v: Vec<u64> = p
            .rss
            .iter()
            .filter(|r| r.0 >= from_s && r.0 <= to_s)
            .map(f)
            .collect();
        (v[0], *v.iter().max().unwrap())
    };
    let ctrl = |r: &(f64, u64, u64)| r.1;
    let plan = |r: &(f64, u64, u64)| r.2;
    let (lb, lm) = span(&lock, warmup_s, 0.95 * soak_s, ctrl);
    let (rb, rm) = span(&real, rt_win, 0.95 * rt_s, ctrl);
    let all = real.rss.iter().map(ctrl).max().unwrap().max(lm);
    let (pb, _) = span(&lock, warmup_s, 0.95 * soak_s, plan);
    let pm = real
        .rss
        .iter()
        .chain(&lock.rss)
        .filter(|r| r.0 >= warmup_s)
        .map(plan)
        .max()
        .unwrap();
    eprintln!(
        "controller RSS: lockstep {lb} → max {lm} KiB (+{}), real time {rb} → max {rm} KiB \
         (+{}), overall {lb} → max {all} KiB (+{}, {:.1} %); planner {pb} → max {pm} KiB",
        lm - lb,
        rm - rb,
        all - lb,
        (all - lb) as f64 / lb as f64 * 100.0
    );
    for (name, base, max) in [("lockstep", lb, lm), ("real time", rb, rm)] {
        assert!(
            max - base < 1024 && ((max - base) as f64) < 0.05 * base as f64,
            "{name}: controller RSS grew {base} → {max} KiB"
        );
    }
    assert!(all - lb < 4 * 1024, "controller RSS grew {lb} → {all} KiB");
    assert!(
        pm.saturating_sub(pb) < 4 * 1024,
        "planner RSS {pb} → {pm} KiB"
    );
    // No drift: the last windows within a factor of the first ones of the same run (the
    // baseline), not against a figure of this machine. A leak or a growing queue would raise
    // the cost per step steadily over the run; load from outside moves both ends alike when
    // it is steady and is why the factors are 2–3× (measured 0.9–1.3× on the quiet machine,
    // `docs/performance.md`, "Soak"), with 100 µs of absolute slack on the answer lag, whose
    // first windows can be a few µs.
    let (s0, s1) = ends(&lock.windows, lock_from, |w| w.steps_per_s);
    let (u0, u1) = ends(&lock.windows, lock_from, |w| w.cpu_us);
    let (c0, c1) = ends(&lock.windows, lock_from, |w| w.compute_us);
    let (ru0, ru1) = ends(&real.windows, 1, |w| w.cpu_us);
    let (rc0, rc1) = ends(&real.windows, 1, |w| w.compute_us);
    let (l0, l1) = ends(&real.windows, 1, |w| w.lag_us - lag0);
    eprintln!(
        "first → last windows (medians of {ENDS}): lockstep {s0:.0} → {s1:.0} steps/s, \
         controller CPU {u0:.1} → {u1:.1} µs/step, step {c0:.2} → {c1:.2} µs; real time \
         CPU {ru0:.1} → {ru1:.1} µs/step, step {rc0:.2} → {rc1:.2} µs, answer lag {l0:.1} → {l1:.1} µs"
    );
    assert!(
        s1 >= s0 / 3.0,
        "lockstep slowed down: {s0:.0} → {s1:.0} steps/s"
    );
    assert!(
        u1 <= 2.0 * u0,
        "lockstep controller CPU {u0:.1} → {u1:.1} µs/step"
    );
    assert!(c1 <= 3.0 * c0, "lockstep step time {c0:.2} → {c1:.2} µs");
    assert!(
        ru1 <= 2.0 * ru0,
        "real-time controller CPU {ru0:.1} → {ru1:.1} µs/step"
    );
    assert!(
        rc1 <= 3.0 * rc0,
        "real-time step time {rc0:.2} → {rc1:.2} µs"
    );
    assert!(
        l1 <= 3.0 * l0 + 100.0,
        "real-time answer lag {l0:.1} → {l1:.1} µs"
    );
    rig.stop();
}
