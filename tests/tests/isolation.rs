//! One robot's garbage cannot slow another robot's loop. One controller serves `r1` and `r2`;
//! `r2` runs against a real-time plant while a peer floods `r1` with garbage sensor payloads,
//! a 20 kHz stream of references and config queries. `r2`'s deadline-miss ratio and round
//! trip are compared with runs under the same CPU load without the storm in the same test
//! (interleaved, so the machine's background load affects both alike).
//!
//! What keeps them apart: each robot has its own lock; garbage is rejected before the lock
//! is taken for long (decode fails in microseconds); references and queries pass a token
//! bucket before taking the robot's lock at all; the log lines they trigger are rate-limited.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use wmr_protocol::{encode, keys, ReferenceSample};
use wmr_tests::*;
use zenoh::Wait;

/// A storm against robot `r1` until `stop`: garbage on its sensors, references at 20 kHz,
/// config queries at 1 kHz. Returns the number of payloads sent.
fn storm(endpoint: String, stop: Arc<AtomicBool>, sent: Arc<AtomicU64>) {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .expect("tokio runtime");
    let args = wmr_link::ZenohArgs {
        zenoh_connect: vec![endpoint],
        ..Default::default()
    };
    let session = rt
        .block_on(wmr_link::open_session(&args, wmr_link::Role::Client))
        .expect("attacker session");
    let sensors = keys::sensors("r1");
    let reference = keys::reference("r1");
    let config = keys::config("r1");
    let start = Instant::now();
    let mut k = 0u64;
    while !stop.load(Ordering::Relaxed) {
        // Pace at 20 kHz (50 µs per round).
        let due = start + Duration::from_micros(50 * k);
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
        let garbage: Vec<u8> = (0..64).map(|i| (k.wrapping_mul(31) + i) as u8).collect();
        let _ = session.put(&sensors, garbage).wait();
        let r = ReferenceSample {
            seq: k,
            t_ns: k * 50_000,
            ..Default::default()
        };
        let _ = session.put(&reference, encode(&r)).wait();
        if k % 20 == 0 {
            let _ = session
                .get(&config)
                .timeout(Duration::from_millis(100))
                .wait();
        }
        sent.fetch_add(2, Ordering::Relaxed);
        k += 1;
    }
}

/// One real-time run of `r2`: (deadline-miss ratio, round-trip p50 [µs], p99 [µs]).
fn run_r2(rig: &Rig) -> (f64, f64, f64) {
    let run = finish_plant(
        rig.plant(
            "r2",
            "paper-circle-slip",
            &["--clock", "realtime", "--duration-s", "3"],
        ),
        Duration::from_secs(60),
    );
    assert!(run.success(), "r2 plant failed: {}", run.stdout);
    let s = run.summary.expect("plant JSON");
    (
        num(&s, "loop.deadline_miss_ratio"),
        num(&s, "loop.rtt.p50_us"),
        num(&s, "loop.rtt.p99_us"),
    )
}

#[test]
fn a_storm_on_one_robot_does_not_raise_the_other_robots_deadline_misses() {
    let rig = Rig::start(
        "isolation",
        "paper-circle-slip",
        "fwnn-smo",
        "robots = [\"r1\", \"r2\"]",
        &[("r1", "paper-circle-slip"), ("r2", "paper-circle-slip")],
        "r1",
    );
    let mut quiet = Vec::new();
    let mut stormy = Vec::new();
    let mut sent_total = 0;
    for round in 0..2 {
        // The baseline carries the storm's CPU load without the storm: one spinning thread,
        // as the attacker's sender keeps about one thread busy (the controller's rejecting
        // costs microseconds a payload). On a machine with no idle core (the two hogs of
        // `scripts/test.sh --under-load`) any added work delays r2; what isolation must show
        // is that the storm costs r2 no more than its CPU does, not that CPU is free. (Two
        // spinning threads were too strong a baseline: 69–73 % misses against the storm's
        // 20–21 % under the two hogs.)
        quiet.push({
            let _load = wmr_tests::hog::CpuHog::start(1);
            run_r2(&rig)
        });
        let stop = Arc::new(AtomicBool::new(false));
        let sent = Arc::new(AtomicU64::new(0));
        let attacker = {
            let (ep, stop, sent) = (rig.endpoint.clone(), stop.clone(), sent.clone());
            std::thread::spawn(move || storm(ep, stop, sent))
        };
        // The storm is on before the run starts (its first payloads rejected).
        let before = Instant::now();
        // A wait on an event (2 000 payloads sent), not a timing bound: UP (30 s) only keeps a
        // storm that never starts from hanging the test.
        while sent.load(Ordering::Relaxed) < 2000 {
            assert!(before.elapsed() < UP, "round {round}: the storm runs");
            std::thread::sleep(Duration::from_millis(5));
        }
        stormy.push(run_r2(&rig));
        stop.store(true, Ordering::Relaxed);
        attacker.join().expect("attacker");
        sent_total += sent.load(Ordering::Relaxed);
    }
    // The storm spent r1's query budget (20/s): a query may go unanswered until it refills.
    let deadline = Instant::now() + UP;
    let reply = loop {
        if let Some(r) = rig.rec.query_config("r1") {
            break r;
        }
        assert!(Instant::now() < deadline, "r1 config reply");
        std::thread::sleep(Duration::from_millis(200));
    };
    let c = &reply["counters"];
    eprintln!(
        "r2 without storm, one thread spinning (miss ratio, rtt p50 µs, p99 µs): {quiet:?}\n\
         r2 with storm on r1: {stormy:?}\n\
         storm: {sent_total} payloads; r1 rejected {} , references rate-limited {}, queries \
         rate-limited {}",
        c["truncated"].as_u64().unwrap_or(0)
            + c["bad_magic"].as_u64().unwrap_or(0)
            + c["malformed"].as_u64().unwrap_or(0),
        reply["reference_rate_limited"],
        reply["query_rate_limited"],
    );
    let median_miss = |v: &[(f64, f64, f64)]| {
        let mut m: Vec<f64> = v.iter().map(|r| r.0).collect();
        m.sort_by(f64::total_cmp);
        m[m.len() / 2]
    };
    let (q, s) = (median_miss(&quiet), median_miss(&stormy));
    // Not measurably raised: within 1 percentage point of the quiet runs, or within 2× of
    // them (shared machine).
    assert!(
        s <= (2.0 * q).max(q + 0.01),
        "r2 deadline misses {:.3} % with the storm against {:.3} % without",
        s * 100.0,
        q * 100.0
    );
    assert!(
        reply["reference_rate_limited"].as_u64().unwrap_or(0) > 0,
        "the reference flood met the rate limit: {reply}"
    );
    rig.stop();
}
