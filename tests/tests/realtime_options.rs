//! The real-time options (`[service.realtime]` of the controller, `--rt-*` of the plant:
//! `SCHED_FIFO`, `mlockall`) against a bounded CPU hog on every core, measured with and
//! without them in the same test: one real-time plant run of the paper's circle each, real
//! controller and planner processes, the hog started here (one spinning thread per core, for
//! as long as the runs last). Reports the deadline-miss ratio, the round trip p99.9 / max
//! and the wake-up jitter of both runs.
//!
//! `WMR_RT_BENCH_S` sets each run's length (default 15 s in CI; the figures in
//! `docs/performance.md` are from `WMR_RT_BENCH_S=600`). Asserted: with the options the
//! threads really are `SCHED_FIFO` (read back from `/proc`), and the run misses at most a
//! fifth of the deadlines the same run misses without the options (the miss ratios
//! themselves are printed: they are this machine's). Needs the privilege to set `SCHED_FIFO`
//! (root, or `CAP_SYS_NICE`) — the processes would only warn without it, so the test checks
//! the policy and fails, with that reason, where it is missing.

use std::time::Duration;

use wmr_tests::*;

/// Scheduling policy of every thread of process `pid` (`/proc/PID/task/TID/stat`, field 41).
fn policies(pid: u32) -> Vec<u32> {
    let Ok(dir) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return vec![];
    };
    dir.filter_map(|e| {
        let stat = std::fs::read_to_string(e.ok()?.path().join("stat")).ok()?;
        let rest = &stat[stat.rfind(')')? + 2..];
        rest.split_whitespace().nth(38)?.parse().ok()
    })
    .collect()
}

struct Measured {
    miss: f64,
    p999_us: f64,
    max_us: f64,
    jitter_p999_us: f64,
    steps: f64,
    controller_fifo: usize,
    controller_threads: usize,
}

fn run(dir: &std::path::Path, rt: bool, seconds: &str) -> Measured {
    let config = dir.join(if rt { "rt.toml" } else { "plain.toml" });
    let base = std::fs::read_to_string(
        wmr_loop::procs::workspace_root().join("services/controller/config/default.toml"),
    )
    .unwrap();
    let text = if rt {
        // The default file with the real-time table switched on, set as TOML values (the
        // generated file has each key's unit and range beside it).
        let mut t: toml::Table = toml::from_str(&base).unwrap();
        let realtime = t["service"]["realtime"].as_table().cloned();
        let mut realtime = realtime.expect("the realtime table is in the default file");
        realtime.insert("priority".into(), toml::Value::Integer(50));
        realtime.insert("mlockall".into(), toml::Value::Boolean(true));
        t.get_mut("service")
            .and_then(|v| v.as_table_mut())
            .unwrap()
            .insert("realtime".into(), toml::Value::Table(realtime));
        toml::to_string(&t).unwrap()
    } else {
        base.clone()
    };
    assert!(!rt || text != base, "the realtime options are switched on");
    std::fs::write(&config, text).unwrap();
    let ep = free_endpoint();
    let ctrl = start_controller(&ep, &["--config", config.to_str().unwrap()], "warn");
    let rec = WireRecorder::connect(&ep, "r1");
    let file = scenario("paper-circle-slip");
    let planner = start_planner(&ep, &file, "r1");
    assert!(
        rec.wait_controller_and_planner("r1", UP),
        "controller and planner up"
    );
    let mut args = vec![
        "--robot",
        "r1",
        "--scenario",
        file.to_str().unwrap(),
        "--clock",
        "realtime",
        "--duration-s",
        seconds,
    ];
    if rt {
        args.extend(["--rt-priority", "60", "--rt-mlockall"]);
    }
    let secs: f64 = seconds.parse().unwrap();
    let plant = finish_plant(
        start_plant(&ep, &args),
        Duration::from_secs_f64(secs * 2.0 + 60.0),
    );
    assert!(plant.success(), "plant failed: {}", plant.stdout);
    // Read back after the run: the options are applied once the service runs, and threads
    // created later (for the plant's link) inherit them.
    let pol = policies(ctrl.pid());
    let s = plant.summary.clone().expect("plant JSON");
    drop(rec);
    let st = ctrl.stop(UP);
    assert!(st.is_some_and(|s| s.success()), "controller exit {st:?}");
    planner.stop(UP);
    Measured {
        miss: num(&s, "loop.deadline_miss_ratio"),
        p999_us: num(&s, "loop.rtt.p999_us"),
        max_us: num(&s, "loop.rtt.max_us"),
        jitter_p999_us: num(&s, "loop.wake_jitter.p999_us"),
        steps: num(&s, "loop.steps"),
        controller_fifo: pol.iter().filter(|&&p| p == 1).count(),
        controller_threads: pol.len(),
    }
}

#[test]
fn the_realtime_options_hold_the_deadlines_under_a_cpu_hog() {
    let seconds = std::env::var("WMR_RT_BENCH_S").unwrap_or_else(|_| "15".into());
    let dir = scratch_dir("realtime-options");
    let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
    let hog = wmr_tests::hog::CpuHog::start(cores);
    let plain = run(&dir, false, &seconds);
    let rt = run(&dir, true, &seconds);
    drop(hog);
    for (name, m) in [("without", &plain), ("with", &rt)] {
        eprintln!(
            "{name} the real-time options, {cores} hog threads, {} steps: deadline misses {:.4} %, \
             round trip p99.9 {:.0} µs, max {:.0} µs, wake-up jitter p99.9 {:.0} µs, \
             controller threads SCHED_FIFO {}/{}",
            m.steps,
            m.miss * 100.0,
            m.p999_us,
            m.max_us,
            m.jitter_p999_us,
            m.controller_fifo,
            m.controller_threads
        );
    }
    assert!(
        rt.controller_fifo == rt.controller_threads && rt.controller_threads > 0,
        "with the options every controller thread is SCHED_FIFO ({} of {}): does this \
         process have the privilege (root / CAP_SYS_NICE)?",
        rt.controller_fifo,
        rt.controller_threads
    );
    assert!(
        plain.controller_fifo <= 1,
        "without the options only the watchdog is SCHED_FIFO"
    );
    // The miss ratio itself is this machine's figure (0.626 % over 10 minutes with the
    // options here: docs/performance.md, "Real-time options"): printed, not asserted. What the
    // options must do is asserted against the same run without them: at least 5× fewer misses
    // (measured 9.3–9.4 % without, 24–200× fewer with; the misses with the options come in
    // rare bursts, 15 s: 0.39 %, 40 s: 0.045 %).
    eprintln!(
        "deadline misses over {seconds} s: {:.4} % with the options, {:.4} % without",
        rt.miss * 100.0,
        plain.miss * 100.0
    );
    assert!(
        rt.miss * 5.0 <= plain.miss,
        "the options cut the misses at least 5×: {:.4} % vs {:.4} % without",
        rt.miss * 100.0,
        plain.miss * 100.0
    );
    let _ = std::fs::remove_dir_all(&dir);
}
