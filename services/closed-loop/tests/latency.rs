//! Runs `wmr-latency` for a few hundred samples against real `wmr-controller` and
//! `wmr-planner` processes (and its own `--pong` process) over real Zenoh sessions, and checks
//! the JSON it prints. No timing is asserted: this is a benchmark tool, the test only proves
//! it measures. Needs the release binaries (`cargo build --release --workspace --bins`).

use std::process::{Command, Stdio};
use std::time::Duration;

use wmr_loop::procs::{bin, Proc};

/// One bench at a time: they are measurements, and the test harness runs tests in parallel.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn run(extra: &[&str]) -> serde_json::Value {
    run_n(300, extra)
}

fn run_n(samples: u64, extra: &[&str]) -> serde_json::Value {
    let _one = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    // The bench starts these from beside itself: fail here, with the hint, if they are missing.
    bin("wmr-controller");
    bin("wmr-planner");
    let n = samples.to_string();
    let bench = Proc::spawn(
        "wmr-latency",
        Command::new(env!("CARGO_BIN_EXE_wmr-latency"))
            .args(["--samples", &n, "--warmup", "200", "--json"])
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit()),
    );
    let (status, stdout) = bench.output(Duration::from_secs(120));
    assert!(
        status.is_some_and(|s| s.success()),
        "wmr-latency failed ({status:?}; its stderr is above)\nstdout:\n{stdout}"
    );
    let last = stdout.lines().last().expect("some output");
    serde_json::from_str(last).unwrap_or_else(|e| panic!("last line is not JSON ({e}): {last}"))
}

fn check_shape(v: &serde_json::Value) {
    for side in ["loop", "raw"] {
        let s = &v[side];
        for k in ["p50_us", "p90_us", "p99_us", "p999_us", "max_us"] {
            let x = s[k]
                .as_f64()
                .unwrap_or_else(|| panic!("{side}.{k} missing: {v}"));
            assert!(x > 0.0, "{side}.{k} = {x}");
        }
        assert!(s["p50_us"].as_f64() <= s["p99_us"].as_f64(), "{side}: {s}");
        assert!(s["p99_us"].as_f64() <= s["max_us"].as_f64(), "{side}: {s}");
        let n = s["n"].as_u64().expect("n");
        let lost = s["lost"].as_u64().expect("lost");
        assert_eq!(
            n + lost,
            300,
            "{side}: every measured sample is counted once: {s}"
        );
        assert_eq!(lost, 0, "{side}: no answer lost on loopback: {s}");
    }
    for k in ["ratio_p50", "ratio_p99"] {
        assert!(v[k].as_f64().is_some_and(|r| r > 0.0), "{k}: {v}");
    }
    assert_eq!(v["controller"], "fwnn-smo", "{v}");
    assert_eq!(v["scenario"], "paper-circle-slip", "{v}");
}

#[test]
fn tcp_loop_and_raw_ping_pong_report_every_sample() {
    let v = run(&["--kernel"]);
    check_shape(&v);
    assert_eq!(v["transport"], "tcp");
    assert_eq!(v["kernel"]["n"], 300, "{v}");
}

#[test]
fn unix_sockets_work_too() {
    let v = run(&["--transport", "unix"]);
    check_shape(&v);
    assert_eq!(v["transport"], "unix");
    assert!(
        v.get("kernel").is_none(),
        "no kernel side without --kernel: {v}"
    );
}

/// The low-latency profile measured beside the default one in the same run (each profile's
/// controller, planner, echo and this bench's session all on it, ticks interleaved): both
/// report every sample, and the ratio of the low-latency loop's median to the default's is
/// the one the JSON reports (measured 0.76× with 5 000 samples; `docs/performance.md`).
#[test]
fn both_profiles_report_every_sample_and_their_ratio() {
    const N: u64 = 3000;
    let v = run_n(N, &["--profiles", "default,lowlatency"]);
    for p in ["default", "lowlatency"] {
        let r = &v["profiles"][p];
        assert_eq!(r["profile"], p, "{v}");
        for side in ["loop", "raw"] {
            let (n, lost) = (r[side]["n"].as_u64(), r[side]["lost"].as_u64());
            let (n, lost) = (n.expect("n"), lost.expect("lost"));
            assert_eq!(n + lost, N, "{p} {side}: {v}");
            // A sample delayed past the controller's max_sample_age_s (20 ms) by a stall of
            // this shared machine is dropped, not answered: at most 1 %.
            assert!(lost <= N / 100, "{p} {side}: {lost} lost");
        }
        for k in ["ratio_p50", "ratio_p99"] {
            assert!(r[k].as_f64().is_some_and(|x| x > 0.0), "{p} {k}: {v}");
        }
    }
    let (d, l) = (
        v["profiles"]["default"]["loop"]["p50_us"].as_f64().unwrap(),
        v["profiles"]["lowlatency"]["loop"]["p50_us"]
            .as_f64()
            .unwrap(),
    );
    let ratio = v["lowlatency_over_default_p50"].as_f64().expect("ratio");
    assert!((ratio - l / d).abs() < 1e-9, "{v}");
    // Which profile is faster is this machine's figure, not the code's: printed, and kept in
    // `docs/performance.md` ("Low-latency profile") with its same-run baseline.
    eprintln!("loop p50: default {d:.1} µs, lowlatency {l:.1} µs ({ratio:.2}x)");
}
