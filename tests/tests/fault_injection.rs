//! Fault injection with real processes and real Zenoh: a real `wmr-controller`,
//! `wmr-planner` and `wmr-plant` (robot r1, the paper's circle with the paper's slip,
//! fwnn-smo), and faults done to them from outside, as they happen on a robot:
//!
//! 1. the controller frozen (SIGSTOP) for 1 s and resumed (SIGCONT) under a real-time plant;
//!    and the same with a second 60 ms stall at once after SIGCONT, while the controller
//!    drains the backlog of the first (a loaded machine stalls a process more than once);
//! 2. the controller killed (SIGKILL) and restarted under a real-time plant;
//! 3. the plant frozen for 200 ms and resumed (real time);
//! 4. the orders of kill and freeze not covered by `watchdog.rs` (plant killed, new plant)
//!    and `controller_restart.rs` (controller killed, restarted), lockstep: the controller
//!    killed while the plant is frozen, the plant resumed, the controller restarted; and the
//!    plant killed while the controller is frozen, the controller resumed, a new plant;
//! 5. the link cut: a real `zenohd` 1.10.2 router between the three (all Zenoh clients,
//!    plain TCP on loopback, fast reconnection) killed mid-run and restarted on the same port
//!    0.5 s later;
//! 6. a CPU hog (a busy thread in this process) beside a real-time run, after the same run
//!    without it.
//!
//! Each case asserts that nothing was decoded wrong (the plant rejected no command and saw
//! no foreign one; the controller's decoding and validation counters are zero: only
//! `stale_sequence`, a real-time sample that arrived more than `max_sample_age_s` late and
//! was dropped as a backlog, may count, where the case or a loaded machine causes it), that
//! no torque went beyond `controller.torque_limit` (every command on the wire and every
//! torque the plant applied), that the robot was stopped while its controller or its link
//! was gone (a `WatchdogStop`, or the real-time plant's own command timeout: zero torque),
//! and that control resumed cleanly (answers applied again, tracking within a bound). The
//! numbers are printed (`--nocapture`); the tracking bounds are ~3× those measured on this
//! 2-core machine without other load: real-time runs on a machine saturated by other work
//! track worse, fault or not. Cases run one at a time.

use std::net::{SocketAddr, TcpListener};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use serde_json::Value;
use wmr_loop::procs::start_planner_with;
use wmr_protocol::{CommandKind, ControllerMode, TorqueCommand};
use wmr_tests::secure::{rejections, start_zenohd, wait_listening};
use wmr_tests::*;

const SCENARIO: &str = "paper-circle-slip";
const KIND: &str = "fwnn-smo";
const SERVICE: &str = "robots = [\"r1\"]";
const ROBOT: &str = "r1";
/// The plant's period [s] (the scenario's `dt_s`).
const PERIOD_S: f64 = 0.001;
/// `wmr-plant --command-timeout-ms` default [s].
const COMMAND_TIMEOUT_S: f64 = 0.020;
/// `wmr-plant --max-answer-age` default.
const MAX_ANSWER_AGE: f64 = 2.0;

/// One case at a time: real-time runs on two shared cores.
static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|p| p.into_inner())
}

/// `controller.torque_limit` of a service config written by `service_config` (the
/// `[controller]` table's own key, not one of its sub-tables').
fn torque_limit(config: &Path) -> f64 {
    let text = std::fs::read_to_string(config).expect("read service config");
    let mut section = String::new();
    for line in text.lines() {
        let line = line.trim();
        if line.starts_with('[') {
            section = line.trim_matches(['[', ']']).trim().to_string();
        } else if section == "controller" {
            if let Some((k, v)) = line.split_once('=') {
                if k.trim() == "torque_limit" {
                    return v.trim().parse().expect("torque_limit is a number");
                }
            }
        }
    }
    panic!("no controller.torque_limit in {}", config.display())
}

/// One period of a plant trace.
#[derive(Debug, Clone, Copy)]
struct Row {
    k: u64,
    t: f64,
    tau: [f64; 2],
}

impl Row {
    fn zero(&self) -> bool {
        self.tau == [0.0, 0.0]
    }
}

fn read_trace(path: &Path) -> Vec<Row> {
    let text = std::fs::read_to_string(path).expect("read trace");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("no column {name}"))
    };
    let (k, t, l, r) = (col("step"), col("t"), col("tau_l"), col("tau_r"));
    lines
        .map(|line| {
            let f: Vec<&str> = line.split(',').collect();
            let p = |i: usize| f[i].parse::<f64>().expect("number");
            Row {
                k: f[k].parse().expect("step"),
                t: p(t),
                tau: [p(l), p(r)],
            }
        })
        .collect()
}

/// Runs of consecutive zero-torque periods: (index of the first, length).
fn zero_runs(rows: &[Row]) -> Vec<(usize, usize)> {
    let mut runs = vec![];
    let mut start = None;
    for (i, r) in rows.iter().enumerate() {
        match (r.zero(), start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                runs.push((s, i - s));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        runs.push((s, rows.len() - s));
    }
    runs
}

/// The longest zero-torque run starting at or after period `from`.
fn longest_zero_run_from(rows: &[Row], from: u64) -> (usize, usize) {
    zero_runs(rows)
        .into_iter()
        .filter(|(s, _)| rows[*s].k >= from)
        .max_by_key(|(_, n)| *n)
        .unwrap_or((0, 0))
}

fn max_abs_tau(t: &[f64; 2]) -> f64 {
    t[0].abs().max(t[1].abs())
}

/// Asserts every torque the recorder saw and every torque the plant applied is within
/// `limit`; returns the largest of each.
fn assert_within_limit(torques: &[(Instant, TorqueCommand)], rows: &[Row], limit: f64) -> [f64; 2] {
    let wire = torques
        .iter()
        .map(|(_, c)| [c.tau_l, c.tau_r])
        .fold(0.0f64, |m, t| m.max(max_abs_tau(&t)));
    let applied = rows.iter().fold(0.0f64, |m, r| m.max(max_abs_tau(&r.tau)));
    assert!(
        wire.is_finite() && wire <= limit,
        "a command on the wire beyond the torque limit {limit}: {wire}"
    );
    assert!(
        applied.is_finite() && applied <= limit,
        "the plant applied a torque beyond the limit {limit}: {applied}"
    );
    [wire, applied]
}

/// Answers (kind `Answer`) in the recording.
fn answers(torques: &[(Instant, TorqueCommand)]) -> Vec<(Instant, TorqueCommand)> {
    torques
        .iter()
        .filter(|(_, c)| c.kind == CommandKind::Answer)
        .copied()
        .collect()
}

/// Waits until the recorder has seen an answer to sample `seq` or later.
fn wait_answer_seq(rec: &WireRecorder, seq: u64, timeout: Duration) -> bool {
    rec.wait_torques(timeout, |t| {
        t.iter()
            .rev()
            .take(64)
            .any(|(_, c)| c.kind == CommandKind::Answer && c.seq >= seq)
    })
}

/// The newest answer seen so far.
fn last_answer(rec: &WireRecorder) -> TorqueCommand {
    rec.torques()
        .iter()
        .rev()
        .find(|(_, c)| c.kind == CommandKind::Answer)
        .expect("answers")
        .1
}

/// The controller's counters, asked on its config queryable.
fn config_reply(rec: &WireRecorder) -> Value {
    rec.query_config(ROBOT).expect("config reply")
}

/// Asserts no rejection counter other than those in `allowed` is non-zero.
fn assert_rejections_only(counters: &Value, allowed: &[&str]) {
    let mut other = counters.clone();
    for k in allowed {
        other[*k] = Value::from(0);
    }
    assert_eq!(
        rejections(&other),
        0,
        "the controller rejected input beyond {allowed:?}: {counters}"
    );
}

/// The plant's own checks of what it received: nothing rejected, nothing foreign.
fn assert_plant_decoded_all(summary: &Value) {
    assert_eq!(
        num(summary, "loop.rejected"),
        0.0,
        "plant rejected: {summary}"
    );
    assert_eq!(
        num(summary, "loop.foreign"),
        0.0,
        "plant foreign: {summary}"
    );
}

fn start_rig(tag: &str) -> Rig {
    Rig::start(tag, SCENARIO, KIND, SERVICE, &[(ROBOT, SCENARIO)], ROBOT)
}

fn realtime_plant(rig: &Rig, duration_s: &str) -> Proc {
    rig.plant(
        ROBOT,
        SCENARIO,
        &["--clock", "realtime", "--duration-s", duration_s],
    )
}

fn lockstep_plant(rig: &Rig, duration_s: &str) -> Proc {
    rig.plant(
        ROBOT,
        SCENARIO,
        &[
            "--clock",
            "lockstep",
            "--duration-s",
            duration_s,
            "--timeout-s",
            "30",
        ],
    )
}

/// Max position error |(x_e, y_e)| [m] and |θ_e| [rad] over the periods with `from_s` ≤ t
/// < `to_s`.
fn max_errors(eval: &Evaluator, rows: &[Row], from_s: f64, to_s: f64) -> (f64, f64) {
    let errors = eval.errors();
    assert_eq!(errors.len(), rows.len(), "one error per trace row");
    errors
        .iter()
        .zip(rows)
        .filter(|(_, r)| r.t >= from_s && r.t < to_s)
        .fold((0.0f64, 0.0f64), |m, (e, _)| {
            (m.0.max(e.x_e.hypot(e.y_e)), m.1.max(e.theta_e.abs()))
        })
}

/// Max position error per 0.5 s window from `from_s` to the end, for the log.
fn error_profile(eval: &Evaluator, rows: &[Row], from_s: f64) -> String {
    let end = rows.last().map_or(0.0, |r| r.t);
    let mut out = vec![];
    let mut t = from_s;
    while t < end {
        let (p, _) = max_errors(eval, rows, t, t + 0.5);
        out.push(format!("{t:.1}s {p:.1e}"));
        t += 0.5;
    }
    out.join(", ")
}

fn summary_of(run: &PlantRun) -> Value {
    assert!(
        run.success(),
        "plant run failed ({:?}): {}",
        run.status,
        run.stdout
    );
    run.summary.clone().expect("plant JSON summary")
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

// ------------------------------------------------------------------------------------------
// 1. Controller frozen 1 s, real-time plant.

#[test]
fn controller_frozen_for_a_second_the_base_stops_and_control_resumes() {
    let _serial = serial();
    controller_freeze("fi-ctl-freeze", false);
}

/// Case 1 with a second, short stall (60 ms) while the controller drains the backlog of the
/// first, as a loaded machine does to a process: the backlog must still be dropped.
#[test]
fn controller_stalled_again_while_draining_its_backlog_still_drops_it() {
    let _serial = serial();
    controller_freeze("fi-ctl-freeze-twice", true);
}

/// Case 1: SIGSTOP at t ≈ 1.5 s, SIGCONT 1 s later (and, if `twice`, SIGSTOP again at once
/// for 60 ms), a 9 s run: 6.5 s after the freeze to see tracking recover.
fn controller_freeze(tag: &str, twice: bool) {
    let rig = start_rig(tag);
    let limit = torque_limit(&rig.config);
    let plant = realtime_plant(&rig, "9");
    assert!(wait_answer_seq(&rig.rec, 1500, UP), "the run is under way");
    let ctl = rig.controller.as_ref().expect("controller");
    ctl.signal("STOP");
    let frozen_at = Instant::now();
    // (`kill` has returned: the controller is stopped; let what was in flight arrive.)
    std::thread::sleep(Duration::from_millis(5));
    let frozen_seq = last_answer(&rig.rec).seq;
    std::thread::sleep(Duration::from_millis(995));
    // (Taken before: the controller may act before `kill -CONT` has returned.)
    let resumed_at = Instant::now();
    ctl.signal("CONT");
    if twice {
        ctl.signal("STOP");
        std::thread::sleep(Duration::from_millis(60));
        ctl.signal("CONT");
    }
    let run = finish_plant(plant, Duration::from_secs(60));
    let s = summary_of(&run);
    let reply = config_reply(&rig.rec);
    let counters = &reply["counters"];
    let rows = read_trace(&rig.trace(ROBOT));
    let torques = rig.rec.torques();
    let peak = assert_within_limit(&torques, &rows, limit);
    let (eval_s, eval) = rig.evaluator(ROBOT, SCENARIO, KIND, &run);
    let eval_s = json(&eval_s);

    let (z0, zn) = longest_zero_run_from(&rows, frozen_seq);
    let after: Vec<_> = answers(&torques)
        .into_iter()
        .filter(|(at, _)| *at > resumed_at)
        .collect();
    // (The answer to a sample in flight at SIGSTOP may come after SIGCONT: not counted.)
    let first_after = after
        .iter()
        .find(|(_, c)| c.seq > frozen_seq + 5)
        .map(|(at, c)| (*at - resumed_at, c.seq));
    // Answers to samples queued during the freeze (after the one in flight at SIGSTOP).
    let backlog_answered = after
        .iter()
        .filter(|(_, c)| c.seq > frozen_seq + 5 && c.seq < frozen_seq + 950)
        .count();
    let stops_after = torques
        .iter()
        .filter(|(at, c)| *at > frozen_at && c.kind == CommandKind::WatchdogStop)
        .count();
    let end = rows.last().expect("rows").t;
    let (pos_end, th_end) = max_errors(&eval, &rows, end - 1.0, end + 1.0);
    let (pos_pre, th_pre) = max_errors(&eval, &rows, 1.0, rows[z0].t);
    eprintln!(
        "case 1 (controller SIGSTOP 1 s{}, real time): frozen at \
         answer {frozen_seq}; {backlog_answered} backlog samples answered; plant \
         applied {} answers, too_old {}, max_applied_age {}, max_hold {:.4} s, stopped_periods \
         {}, longest zero-torque run {zn} periods from k = {} ({} periods after the last \
         answer before the freeze); first answer after SIGCONT {:?} (wall, seq); {} answers \
         after SIGCONT; {stops_after} watchdog stops after the freeze; controller counters \
         {counters}, stalls {}; peak |τ| wire {:.3} / applied {:.3} (limit {limit}); max \
         position / heading error before the freeze {pos_pre:.3e} m / {th_pre:.3e} rad, over \
         the last 1 s {pos_end:.3e} m / {th_end:.3e} rad; deadline misses {}",
        if twice {
            ", SIGCONT, SIGSTOP 60 ms"
        } else {
            ""
        },
        num(&s, "loop.applied"),
        num(&s, "loop.too_old"),
        num(&s, "loop.max_applied_age"),
        num(&s, "loop.max_hold_s"),
        num(&s, "loop.stopped_periods"),
        rows[z0].k,
        rows[z0].k as i64 - frozen_seq as i64,
        first_after.map(|(d, k)| (format!("{:.1} ms", ms(d)), k)),
        after.len(),
        reply["stalls"],
        peak[0],
        peak[1],
        s["loop"]["deadline_miss_ratio"],
    );
    eprintln!(
        "case 1{} max position error per 0.5 s: {}",
        if twice { " + 60 ms" } else { "" },
        error_profile(&eval, &rows, 1.0)
    );
    assert_plant_decoded_all(&s);
    assert_eq!(s["diverged"], false);
    assert_eq!(eval_s["diverged"], false, "{eval_s}");
    // Never an answer older than --max-answer-age samples, never a torque held beyond the
    // command timeout (plus the period it is checked in).
    assert!(
        num(&s, "loop.max_applied_age") <= MAX_ANSWER_AGE - 1.0,
        "{s}"
    );
    assert!(
        num(&s, "loop.max_hold_s") <= COMMAND_TIMEOUT_S + PERIOD_S + 0.5e-3,
        "{s}"
    );
    // Stopped during the freeze: 1000 periods minus the command timeout at least.
    assert!(num(&s, "loop.stopped_periods") >= 950.0, "{s}");
    assert!(zn >= 950, "zero torque over {zn} periods of the 1 s freeze");
    assert!(
        rows[z0].k <= frozen_seq + 1 + (COMMAND_TIMEOUT_S / PERIOD_S) as u64 + 30,
        "the torque went to zero at k = {} (last answer before the freeze {frozen_seq})",
        rows[z0].k
    );
    // The backlog of the freeze was dropped, not answered, and counted as stale_sequence.
    assert!(
        num(counters, "stale_sequence") > 0.0,
        "backlog not counted: {counters}"
    );
    assert_rejections_only(counters, &["stale_sequence"]);
    assert!(
        reply["stalls"].as_u64().unwrap_or(0) >= 1,
        "the freeze was noticed as a stall: {reply}"
    );
    // Resumed: answers applied again for the rest of the run (≥ 2 s of the 5).
    assert_eq!(
        backlog_answered, 0,
        "samples queued during the freeze were stepped and answered after SIGCONT"
    );
    let (_, first_seq) = first_after.expect("answers after SIGCONT");
    assert!(
        first_seq > frozen_seq + 900,
        "answer to {first_seq} after SIGCONT"
    );
    assert!(after.len() >= 1500, "{} answers after SIGCONT", after.len());
    let resumed_k = rows[z0].k + zn as u64;
    assert!(
        (rows.len() as u64).saturating_sub(resumed_k) >= 1500,
        "torque applied again only from k = {resumed_k}"
    );
    // Tracking recovered: the lag of the freeze (0.19 m) decays, measured ×0.6 per 0.5 s on
    // the quiet machine, to 2.2e-3–2.8e-3 m and 2.2e-3–2.9e-3 rad over the last 1 s (t 8–9 s):
    // over the ≥ 3 s between the freeze's peak and the last second that is 0.6⁶ ≈ 1/21. How
    // fast a real-time loop recovers depends on the deadlines this machine meets (measured
    // 6.4e-3 m under two CPU hogs), so the bound is the decay itself, relative to the same
    // run's peak after the freeze: at least 10×, half the quiet rate's margin.
    let (pos_peak, th_peak) = max_errors(&eval, &rows, rows[z0].t, end + 1.0);
    assert!(
        pos_end <= pos_peak / 10.0,
        "position error {pos_end} m over the last 1 s, peak {pos_peak} m after the freeze"
    );
    assert!(
        th_end <= th_peak / 10.0,
        "heading error {th_end} rad over the last 1 s, peak {th_peak} rad after the freeze"
    );
    rig.stop();
}

// ------------------------------------------------------------------------------------------
// 2. Controller killed and restarted, real-time plant.

#[test]
fn controller_killed_the_base_stops_within_its_timeout_and_a_restart_ramps_in() {
    let _serial = serial();
    let mut rig = start_rig("fi-ctl-kill");
    let limit = torque_limit(&rig.config);
    let plant = realtime_plant(&rig, "6");
    assert!(wait_answer_seq(&rig.rec, 1500, UP), "the run is under way");
    let killed_at = Instant::now();
    rig.controller.take().expect("controller").kill();
    let restart_at = Instant::now();
    rig.restart_controller(ROBOT);
    let restarted_up = restart_at.elapsed();
    let run = finish_plant(plant, Duration::from_secs(60));
    let s = summary_of(&run);
    let counters = config_reply(&rig.rec)["counters"].clone();
    let rows = read_trace(&rig.trace(ROBOT));
    let torques = rig.rec.torques();
    let peak = assert_within_limit(&torques, &rows, limit);
    let (_, eval) = rig.evaluator(ROBOT, SCENARIO, KIND, &run);

    // The old controller's last answer (none can follow its reaped kill) and the new one's
    // first.
    let a = answers(&torques);
    let gap = a
        .iter()
        .rposition(|(at, _)| *at < restart_at)
        .expect("answers before the kill");
    let (old_last_at, old_last) = a[gap];
    let (new_first_at, new_first) = *a.get(gap + 1).expect("answers after the restart");
    // (`old_last_at < restart_at` by the search above; the kill is reaped before the restart,
    // so no answer of the old controller can arrive after the new one's first.)
    let first_zero = rows
        .iter()
        .find(|r| r.k > old_last.seq && r.zero())
        .expect("zero torque after the kill")
        .k;
    let gap_rows: Vec<&Row> = rows
        .iter()
        .filter(|r| r.k >= first_zero && r.k < new_first.seq)
        .collect();
    let all_zero = gap_rows.iter().all(|r| r.zero());
    // The restarted controller's first 20 ms of answers, against the old one's steady state.
    let ramp = a[gap + 1..]
        .iter()
        .take_while(|(_, c)| c.seq < new_first.seq + 20)
        .fold(0.0f64, |m, (_, c)| m.max(max_abs_tau(&[c.tau_l, c.tau_r])));
    let ramp_200 = a[gap + 1..]
        .iter()
        .take_while(|(_, c)| c.seq < new_first.seq + 200)
        .fold(0.0f64, |m, (_, c)| m.max(max_abs_tau(&[c.tau_l, c.tau_r])));
    let steady = a[..=gap]
        .iter()
        .filter(|(_, c)| c.seq >= 1000)
        .fold(0.0f64, |m, (_, c)| m.max(max_abs_tau(&[c.tau_l, c.tau_r])));
    let first: Vec<String> = a[gap + 1..]
        .iter()
        .take(30)
        .map(|(_, c)| format!("{}:{:.3}/{:.3}", c.seq, c.tau_l, c.tau_r))
        .collect();
    eprintln!(
        "case 2: the restarted controller's first answers (seq:τ_l/τ_r) {}",
        first.join(" ")
    );
    let not_tracking = a[gap + 1..]
        .iter()
        .filter(|(_, c)| c.mode != ControllerMode::Tracking)
        .count();
    let end = rows.last().expect("rows").t;
    let (pos_end, th_end) = max_errors(&eval, &rows, end - 1.0, end + 1.0);
    let (pos_after, th_after) = max_errors(&eval, &rows, new_first.seq as f64 * PERIOD_S, end);
    eprintln!(
        "case 2 (controller SIGKILL + restart, real time): last answer {} ({:.2} ms before the \
         kill), torque zero from k = {first_zero} ({} periods after), zero for all {} periods \
         until the new controller's first answer {} ({:.0} ms after the kill; restart up in \
         {:.0} ms; all zero: {all_zero}); new controller's max |τ| over its first 20 ms \
         {ramp:.4} N·m, first 200 ms {ramp_200:.4} N·m, old steady state {steady:.4} N·m (limit \
         {limit}); {not_tracking} answers of the new controller not Tracking; plant applied {}, \
         too_old {}, max_applied_age {}, max_hold {:.4} s, stopped_periods {}; counters \
         {counters}; peak |τ| wire {:.3} / applied {:.3}; max position / heading error after \
         the restart {pos_after:.3e} m / {th_after:.3e} rad, last 1 s {pos_end:.3e} m / \
         {th_end:.3e} rad",
        old_last.seq,
        ms(killed_at.saturating_duration_since(old_last_at)),
        first_zero - old_last.seq,
        gap_rows.len(),
        new_first.seq,
        ms(new_first_at - killed_at),
        ms(restarted_up),
        num(&s, "loop.applied"),
        num(&s, "loop.too_old"),
        num(&s, "loop.max_applied_age"),
        num(&s, "loop.max_hold_s"),
        num(&s, "loop.stopped_periods"),
        peak[0],
        peak[1],
    );
    eprintln!(
        "case 2 max position error per 0.5 s: {}",
        error_profile(&eval, &rows, 1.0)
    );
    assert_plant_decoded_all(&s);
    assert_eq!(s["diverged"], false);
    // Zero torque within the command timeout (checked once per period).
    assert!(
        first_zero - old_last.seq <= (COMMAND_TIMEOUT_S / PERIOD_S) as u64 + 2,
        "torque held {} periods after the last answer",
        first_zero - old_last.seq
    );
    assert!(all_zero, "a torque applied while no controller ran");
    assert!(
        num(&s, "loop.max_applied_age") <= MAX_ANSWER_AGE - 1.0,
        "{s}"
    );
    assert!(
        num(&s, "loop.max_hold_s") <= COMMAND_TIMEOUT_S + PERIOD_S + 0.5e-3,
        "{s}"
    );
    // The new controller ramps in (0.2 s soft start): measured 0.35–0.37 N·m over its first
    // 20 ms (the first answer 0, then ~+0.018 N·m per period); bound: a fifth of the limit.
    assert!(ramp <= limit / 5.0, "restart's first 20 ms: {ramp} N·m");
    // A real-time sample that reached the controller more than `max_sample_age_s` (20 ms)
    // late is dropped as a backlog (`stale_sequence`): on a loaded machine that happens
    // without a fault injected. Every decoding and validation counter stays zero.
    assert_rejections_only(&counters, &["stale_sequence"]);
    // Measured 1.5e-6–5.1e-6 m, 1.8e-6–3.3e-5 rad over the last 1 s.
    assert!(
        pos_end < 2e-5,
        "position error {pos_end} m over the last 1 s"
    );
    assert!(
        th_end < 1e-4,
        "heading error {th_end} rad over the last 1 s"
    );
    rig.stop();
}

// ------------------------------------------------------------------------------------------
// 3. Plant frozen 200 ms, real time.

#[test]
fn plant_frozen_for_200_ms_trips_the_watchdog_and_control_resumes() {
    let _serial = serial();
    let rig = start_rig("fi-plant-freeze");
    let limit = torque_limit(&rig.config);
    let plant = realtime_plant(&rig, "4");
    assert!(wait_answer_seq(&rig.rec, 1500, UP), "the run is under way");
    plant.signal("STOP");
    let frozen_at = Instant::now();
    std::thread::sleep(Duration::from_millis(200));
    plant.signal("CONT");
    let resumed_at = Instant::now();
    let run = finish_plant(plant, Duration::from_secs(60));
    let s = summary_of(&run);
    let counters = config_reply(&rig.rec)["counters"].clone();
    let rows = read_trace(&rig.trace(ROBOT));
    let torques = rig.rec.torques();
    let peak = assert_within_limit(&torques, &rows, limit);
    let (_, eval) = rig.evaluator(ROBOT, SCENARIO, KIND, &run);

    let stop_i = torques
        .iter()
        .position(|(at, c)| *at > frozen_at && c.kind == CommandKind::WatchdogStop)
        .expect("a WatchdogStop after the plant froze");
    let (stop_at, stop) = torques[stop_i];
    let before = torques[..stop_i]
        .iter()
        .rev()
        .find(|(_, c)| c.kind == CommandKind::Answer)
        .expect("an answer before the stop");
    let resumed: Vec<_> = torques[stop_i + 1..]
        .iter()
        .filter(|(_, c)| c.kind == CommandKind::Answer && c.seq > stop.seq)
        .collect();
    let first_resumed = resumed.first().map(|(at, c)| (*at - resumed_at, c.seq));
    let (z0, zn) = longest_zero_run_from(&rows, stop.seq);
    let end = rows.last().expect("rows").t;
    let (pos_end, th_end) = max_errors(&eval, &rows, end - 1.0, end + 1.0);
    eprintln!(
        "case 3 (plant SIGSTOP 200 ms, real time): WatchdogStop {:.1} ms after the last \
         answer (seq {}, stop stamped {}), {:.1} ms after SIGSTOP; first answer after SIGCONT \
         {:?} (wall, seq), {} answers after the stop; longest zero-torque run {zn} periods \
         from k = {}; plant applied {}, too_old {}, missing {}, late {}, stopped_periods {}, \
         overruns {}; counters {counters}; peak |τ| wire {:.3} / applied {:.3} (limit {limit}); \
         max position / heading error over the last 1 s {pos_end:.3e} m / {th_end:.3e} rad",
        ms(stop_at - before.0),
        before.1.seq,
        stop.seq,
        ms(stop_at.saturating_duration_since(frozen_at)),
        first_resumed.map(|(d, k)| (format!("{:.1} ms", ms(d)), k)),
        resumed.len(),
        rows[z0].k,
        num(&s, "loop.applied"),
        num(&s, "loop.too_old"),
        num(&s, "loop.missing"),
        num(&s, "loop.late"),
        num(&s, "loop.stopped_periods"),
        num(&s, "loop.overruns"),
        peak[0],
        peak[1],
    );
    eprintln!(
        "case 3 max position error per 0.5 s: {}",
        error_profile(&eval, &rows, 1.0)
    );
    assert_plant_decoded_all(&s);
    assert_eq!(s["diverged"], false);
    assert_eq!(stop.mode, ControllerMode::SafeStop);
    assert_eq!((stop.tau_l, stop.tau_r), (0.0, 0.0));
    assert_eq!(stop.seq, before.1.seq, "the stop follows the last answer");
    assert!(
        stop_at - before.0 < Duration::from_millis(15),
        "the watchdog (5 ms) stopped {:?} after the last answer",
        stop_at - before.0
    );
    assert!(
        resumed.len() >= 1000,
        "{} answers after the stop",
        resumed.len()
    );
    assert!(
        num(&s, "loop.max_applied_age") <= MAX_ANSWER_AGE - 1.0,
        "{s}"
    );
    // The samples the plant sends late while it catches up after its freeze may be dropped
    // as a backlog (stale_sequence); nothing else is rejected.
    assert_rejections_only(&counters, &["stale_sequence"]);
    // Measured 1.8e-4–2.9e-4 m, 2.2e-4–3.1e-4 rad over the last 1 s.
    assert!(
        pos_end < 5e-4,
        "position error {pos_end} m over the last 1 s"
    );
    assert!(
        th_end < 6e-4,
        "heading error {th_end} rad over the last 1 s"
    );
    rig.stop();
}

// ------------------------------------------------------------------------------------------
// 4. Kill and freeze in the orders not covered elsewhere, lockstep.

/// A lockstep run of 4 s that completed: its summary, max errors after `from_s`.
fn judge_lockstep(rig: &Rig, run: &PlantRun, limit: f64, from_s: f64) -> (Value, f64, f64) {
    let s = summary_of(run);
    assert_plant_decoded_all(&s);
    assert_eq!(s["diverged"], false);
    assert_eq!(num(&s, "loop.steps"), 4000.0, "{s}");
    let rows = read_trace(&rig.trace(ROBOT));
    assert_within_limit(&rig.rec.torques(), &rows, limit);
    let (_, eval) = rig.evaluator(ROBOT, SCENARIO, KIND, run);
    let (p, th) = max_errors(&eval, &rows, from_s, f64::INFINITY);
    (s, p, th)
}

#[test]
fn controller_killed_while_the_plant_is_frozen_then_plant_resumed_then_controller_restarted() {
    let _serial = serial();
    let mut rig = start_rig("fi-ctl-kill-plant-frozen");
    let limit = torque_limit(&rig.config);
    let plant = lockstep_plant(&rig, "4");
    assert!(wait_answer_seq(&rig.rec, 1000, UP), "the run is under way");
    plant.signal("STOP");
    let frozen_seq = last_answer(&rig.rec).seq;
    rig.controller.take().expect("controller").kill();
    plant.signal("CONT");
    // The plant alone, re-sending the sample it waits for (every 20 ms).
    std::thread::sleep(Duration::from_millis(300));
    let t_restart = Instant::now();
    rig.restart_controller(ROBOT);
    let up = t_restart.elapsed();
    let run = finish_plant(plant, Duration::from_secs(120));
    let (s, pos, th) = judge_lockstep(&rig, &run, limit, frozen_seq as f64 * PERIOD_S);
    let counters = config_reply(&rig.rec)["counters"].clone();
    eprintln!(
        "case 4a (controller SIGKILL while the plant is frozen, plant SIGCONT, controller \
         restarted; lockstep): frozen at answer {frozen_seq}, restart up in {:.0} ms; plant \
         {} steps, {} retransmits, {} ignored; new controller counters {counters}; max \
         position / heading error after the restart {pos:.3e} m / {th:.3e} rad",
        ms(up),
        num(&s, "loop.steps"),
        num(&s, "loop.retransmits"),
        num(&s, "loop.ignored"),
    );
    assert!(num(&s, "loop.retransmits") >= 1.0, "{s}");
    assert_rejections_only(&counters, &[]);
    // A cold restart (soft start) mid-run: cf. controller_restart.rs (cold: y_e 7.3e-5 m,
    // θ_e 1.0e-3 rad measured there over the whole run).
    assert!(pos < 3e-4, "position error {pos} m after the restart");
    assert!(th < 3.6e-3, "heading error {th} rad after the restart");
    rig.stop();
}

#[test]
fn plant_killed_while_the_controller_is_frozen_then_controller_resumed_then_new_plant() {
    let _serial = serial();
    let rig = start_rig("fi-plant-kill-ctl-frozen");
    let limit = torque_limit(&rig.config);
    let plant = lockstep_plant(&rig, "4");
    assert!(wait_answer_seq(&rig.rec, 1000, UP), "the run is under way");
    let ctl = rig.controller.as_ref().expect("controller");
    ctl.signal("STOP");
    let frozen_seq = last_answer(&rig.rec).seq;
    plant.kill();
    std::thread::sleep(Duration::from_millis(300));
    // (Taken before: the controller may act before `kill -CONT` has returned.)
    let resumed_at = Instant::now();
    ctl.signal("CONT");
    // Resumed, the controller finds its base silent: safe-stop (waited for, not slept on).
    assert!(
        rig.rec.wait_torques(Duration::from_secs(5), |t| t
            .iter()
            .any(|(at, c)| *at > resumed_at && c.kind == CommandKind::WatchdogStop)),
        "a WatchdogStop after the controller resumed"
    );
    let stop_after = rig
        .rec
        .torques()
        .iter()
        .find(|(at, c)| *at > resumed_at && c.kind == CommandKind::WatchdogStop)
        .map(|(at, _)| *at - resumed_at)
        .expect("stop");
    let before = rig.rec.torques().len();
    let run = finish_plant(lockstep_plant(&rig, "4"), Duration::from_secs(120));
    // The new base's first 2 s include the controller's clock-restart transient, as in
    // watchdog.rs.
    let (s, pos, th) = judge_lockstep(&rig, &run, limit, 2.0);
    let reply = config_reply(&rig.rec);
    let counters = &reply["counters"];
    let new_answers = rig.rec.torques()[before..]
        .iter()
        .filter(|(_, c)| c.kind == CommandKind::Answer && c.mode == ControllerMode::Tracking)
        .count();
    eprintln!(
        "case 4b (plant SIGKILL while the controller is frozen, controller SIGCONT, new plant; \
         lockstep): frozen at answer {frozen_seq}; WatchdogStop {:.1} ms after SIGCONT; new \
         plant {} steps, {new_answers} answered while tracking, {} retransmits; counters \
         {counters}, stalls {}, watchdog trips {}; max position / heading error over t ≥ 2 s \
         {pos:.3e} m / {th:.3e} rad",
        ms(stop_after),
        num(&s, "loop.steps"),
        num(&s, "loop.retransmits"),
        reply["stalls"],
        reply["watchdog_trips"],
    );
    assert_rejections_only(counters, &[]);
    assert!(new_answers >= 3990, "{new_answers} tracking answers");
    // watchdog.rs measured 3.8e-6 m / 4.8e-6 rad (y_e, θ_e) over t ≥ 2 s.
    assert!(pos < 3e-5, "position error {pos} m");
    assert!(th < 3e-5, "heading error {th} rad");
    rig.stop();
}

// ------------------------------------------------------------------------------------------
// 5. The link cut: a zenohd router killed and restarted on the same port.

fn free_tcp_endpoint() -> (String, SocketAddr) {
    let l = TcpListener::bind("127.0.0.1:0").expect("bind a free port");
    let addr = l.local_addr().expect("address");
    (format!("tcp/127.0.0.1:{}", addr.port()), addr)
}

/// A minimal router: plain TCP on `endpoint`, no scouting.
fn router_config(dir: &Path, endpoint: &str) -> PathBuf {
    let path = dir.join("router.json5");
    let text = format!(
        r#"{{
  mode: "router",
  listen: {{ endpoints: ["{endpoint}"] }},
  scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }} }},
  transport: {{
    link: {{ tx: {{ queue: {{ size: {{ real_time: 16 }} }} }} }},
    shared_memory: {{ enabled: false }},
  }},
}}
"#
    );
    std::fs::write(&path, text).expect("write router config");
    path
}

/// A client of the router at `endpoint`, reconnecting fast when it comes back.
fn client_config(dir: &Path, endpoint: &str) -> PathBuf {
    let path = dir.join("client.json5");
    let text = format!(
        r#"{{
  mode: "client",
  connect: {{
    endpoints: ["{endpoint}"],
    timeout_ms: 10000,
    retry: {{ period_init_ms: 50, period_max_ms: 250, period_increase_factor: 2 }},
  }},
  listen: {{ endpoints: [] }},
  scouting: {{ multicast: {{ enabled: false }} }},
  transport: {{
    link: {{ tx: {{ queue: {{ size: {{ real_time: 16 }} }} }} }},
    shared_memory: {{ enabled: false }},
  }},
}}
"#
    );
    std::fs::write(&path, text).expect("write client config");
    path
}

#[test]
fn router_killed_and_restarted_the_base_stops_and_control_resumes() {
    let _serial = serial();
    let dir = scratch_dir("fi-router");
    let sc = Scenario::load(&scenario(SCENARIO)).expect("scenario");
    let config = service_config(&dir, &sc, KIND, SERVICE);
    let limit = torque_limit(&config);
    let (ep, addr) = free_tcp_endpoint();
    let router_cfg = router_config(&dir, &ep);
    let client = client_config(&dir, &ep);
    let client_s = client.to_str().unwrap();
    let router = start_zenohd(&[], &router_cfg, &[]);
    assert!(wait_listening(addr, UP), "zenohd listening on {ep}");
    let controller = Proc::spawn(
        "wmr-controller",
        Command::new(bin("wmr-controller"))
            .arg("--config")
            .arg(&config)
            .args(["--zenoh-config", client_s])
            .env("RUST_LOG", "warn")
            .stdout(Stdio::null())
            .stderr(Stdio::inherit()),
    );
    let rec = WireRecorder::connect(&ep, ROBOT);
    let planner = start_planner_with(
        &ep,
        &scenario(SCENARIO),
        ROBOT,
        &["--zenoh-config", client_s],
    );
    assert!(
        rec.wait_controller_and_planner(ROBOT, UP),
        "controller and planner up behind the router"
    );
    let trace = dir.join("plant-r1.csv");
    let plant = start_plant(
        &ep,
        &[
            "--zenoh-config",
            client_s,
            "--robot",
            ROBOT,
            "--clock",
            "realtime",
            "--duration-s",
            "5",
            "--scenario",
            scenario(SCENARIO).to_str().unwrap(),
            "--trace",
            trace.to_str().unwrap(),
        ],
    );
    assert!(wait_answer_seq(&rec, 1500, UP), "the run is under way");
    let cut_seq = last_answer(&rec).seq;
    router.kill();
    let cut_at = Instant::now();
    std::thread::sleep(Duration::from_millis(500));
    let router = start_zenohd(&[], &router_cfg, &[]);
    let restarted_at = Instant::now();
    assert!(wait_listening(addr, UP), "zenohd listening again on {ep}");
    let listening = restarted_at.elapsed();
    let answered = rec.wait_torques(Duration::from_secs(10), |t| {
        t.iter()
            .rev()
            .any(|(at, c)| *at > restarted_at && c.kind == CommandKind::Answer)
    });
    let run = finish_plant(plant, Duration::from_secs(60));
    let s = summary_of(&run);
    let counters = rec.query_config(ROBOT).expect("config reply")["counters"].clone();
    let rows = read_trace(&trace);
    let torques = rec.torques();
    let peak = assert_within_limit(&torques, &rows, limit);
    let (_, eval) = evaluate_trace(
        &sc,
        KIND.parse().expect("kind"),
        &trace,
        &rec.slip_estimates(),
        s["saturated_steps"].as_u64().unwrap_or(0),
        s["wall_s"].as_f64().unwrap_or(0.0),
    )
    .expect("trace");

    let first_back = torques
        .iter()
        .find(|(at, c)| *at > restarted_at && c.kind == CommandKind::Answer)
        .map(|(at, c)| (*at - restarted_at, c.seq));
    let after = torques
        .iter()
        .filter(|(at, c)| *at > restarted_at && c.kind == CommandKind::Answer)
        .count();
    let stops = torques
        .iter()
        .filter(|(at, c)| *at > cut_at && c.kind == CommandKind::WatchdogStop)
        .count();
    let (z0, zn) = longest_zero_run_from(&rows, cut_seq);
    // The plant's own view of the outage: zero torque for zn periods, of which the command
    // timeout and the 500 ms without a router; the rest is reconnection.
    let reconnect_s = zn as f64 * PERIOD_S - COMMAND_TIMEOUT_S - 0.5;
    let end = rows.last().expect("rows").t;
    let (pos_end, th_end) = max_errors(&eval, &rows, end - 1.0, end + 1.0);
    eprintln!(
        "case 5 (zenohd SIGKILL, restarted on the same port 0.5 s later, real time): cut at \
         answer {cut_seq}; router listening {:.0} ms after its restart; first answer seen \
         after the restart {:?} (wall, seq), {after} answers after; {stops} watchdog stops \
         seen after the cut; plant zero torque for {zn} periods from k = {} ({} after the last \
         answer before the cut): reconnection ≈ {:.0} ms beyond the 500 ms cut and the 20 ms \
         timeout; plant applied {}, too_old {}, missing {}, stopped_periods {}, rejected {}, \
         foreign {}; counters {counters}; peak |τ| wire {:.3} / applied {:.3} (limit {limit}); \
         max position / heading error over the last 1 s {pos_end:.3e} m / {th_end:.3e} rad",
        ms(listening),
        first_back.map(|(d, k)| (format!("{:.1} ms", ms(d)), k)),
        rows[z0].k,
        rows[z0].k as i64 - cut_seq as i64,
        reconnect_s * 1e3,
        num(&s, "loop.applied"),
        num(&s, "loop.too_old"),
        num(&s, "loop.missing"),
        num(&s, "loop.stopped_periods"),
        num(&s, "loop.rejected"),
        num(&s, "loop.foreign"),
        peak[0],
        peak[1],
    );
    assert!(answered, "no answer after the router came back");
    eprintln!(
        "case 5 max position error per 0.5 s: {}",
        error_profile(&eval, &rows, 1.0)
    );
    assert_plant_decoded_all(&s);
    assert_eq!(s["diverged"], false);
    // Safe-stop while cut: the base's command timeout.
    assert!(num(&s, "loop.stopped_periods") >= 500.0, "{s}");
    assert!(zn >= 500, "zero torque over only {zn} periods of the cut");
    assert!(
        rows[z0].k <= cut_seq + 1 + (COMMAND_TIMEOUT_S / PERIOD_S) as u64 + 30,
        "zero torque only from k = {} (cut at {cut_seq})",
        rows[z0].k
    );
    assert!(
        num(&s, "loop.max_applied_age") <= MAX_ANSWER_AGE - 1.0,
        "{s}"
    );
    // Resumed: torque applied again, and most of the remaining periods answered.
    let resumed_k = rows[z0].k + zn as u64;
    assert!(
        resumed_k < rows.len() as u64 - 1000,
        "torque applied again only from k = {resumed_k}"
    );
    // Measured 79–88 ms (the clients retry every 50 ms, backing off to 250 ms).
    assert!(reconnect_s < 0.6, "reconnection took {reconnect_s} s");
    // A real-time sample that reached the controller more than `max_sample_age_s` (20 ms)
    // late is dropped as a backlog (`stale_sequence`): on a loaded machine that happens
    // without a fault injected. Every decoding and validation counter stays zero.
    assert_rejections_only(&counters, &["stale_sequence"]);
    // The lag of the cut (46 mm) still decays: measured 8.4e-3–8.9e-3 m, 8.6e-3–9.1e-3 rad
    // over the last 1 s.
    assert!(
        pos_end < 2.5e-2,
        "position error {pos_end} m over the last 1 s"
    );
    assert!(
        th_end < 2.5e-2,
        "heading error {th_end} rad over the last 1 s"
    );
    let st = controller.stop(UP);
    assert!(st.is_some_and(|s| s.success()), "controller exit {st:?}");
    let st = planner.stop(UP);
    assert!(st.is_some_and(|s| s.success()), "planner exit {st:?}");
    drop(router);
    let _ = std::fs::remove_dir_all(&dir);
}

// ------------------------------------------------------------------------------------------
// 6. A CPU hog beside a real-time run.

/// A thread spinning on one core until stopped (or for at most `max`).
struct Hog {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<u64>>,
}

impl Hog {
    fn start(max: Duration) -> Hog {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            let until = Instant::now() + max;
            let mut spins = 0u64;
            while !flag.load(Ordering::Relaxed) && Instant::now() < until {
                for _ in 0..10_000 {
                    spins = std::hint::black_box(spins.wrapping_add(1));
                }
            }
            spins
        });
        Hog {
            stop,
            thread: Some(thread),
        }
    }

    fn stop(mut self) -> u64 {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.take().map_or(0, |t| t.join().unwrap_or(0))
    }
}

impl Drop for Hog {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[test]
fn a_cpu_hog_beside_a_realtime_run_does_not_break_control() {
    let _serial = serial();
    let rig = start_rig("fi-hog");
    let limit = torque_limit(&rig.config);
    let mut results = vec![];
    for hog in [false, true] {
        rig.rec.clear();
        let h = hog.then(|| Hog::start(Duration::from_secs(60)));
        let run = finish_plant(realtime_plant(&rig, "5"), Duration::from_secs(60));
        let spins = h.map(Hog::stop);
        let s = summary_of(&run);
        let rows = read_trace(&rig.trace(ROBOT));
        let peak = assert_within_limit(&rig.rec.torques(), &rows, limit);
        let (es, eval) = rig.evaluator(ROBOT, SCENARIO, KIND, &run);
        let es = json(&es);
        let (pos, th) = max_errors(&eval, &rows, 2.0, f64::INFINITY);
        eprintln!(
            "case 6 ({}): deadline miss ratio {}, late {}, missing {}, overruns {}, wake-up \
             lateness {}, round trip {}; stopped_periods {}, max_hold {:.4} s; peak |τ| wire \
             {:.3} / applied {:.3} (limit {limit}); max position / heading error over t ≥ 2 s \
             {pos:.3e} m / {th:.3e} rad; diverged {}",
            if hog {
                format!("CPU hog, {} M spins", spins.unwrap_or(0) / 1_000_000)
            } else {
                "no hog".to_string()
            },
            s["loop"]["deadline_miss_ratio"],
            num(&s, "loop.late"),
            num(&s, "loop.missing"),
            num(&s, "loop.overruns"),
            s["loop"]["wake_jitter"],
            s["loop"]["rtt"],
            num(&s, "loop.stopped_periods"),
            num(&s, "loop.max_hold_s"),
            peak[0],
            peak[1],
            es["diverged"],
        );
        assert_plant_decoded_all(&s);
        assert_eq!(s["diverged"], false);
        assert_eq!(es["diverged"], false, "{es}");
        assert!(
            num(&s, "loop.max_applied_age") <= MAX_ANSWER_AGE - 1.0,
            "{s}"
        );
        results.push((s, pos, th));
    }
    let counters = config_reply(&rig.rec)["counters"].clone();
    eprintln!("case 6: counters after both runs {counters}");
    // A real-time sample that reached the controller more than `max_sample_age_s` (20 ms)
    // late is dropped as a backlog (`stale_sequence`): on a loaded machine that happens
    // without a fault injected. Every decoding and validation counter stays zero.
    assert_rejections_only(&counters, &["stale_sequence"]);
    let (_, pos, th) = &results[1];
    // Measured with the hog: 1.9e-5 m / 3.5e-5 rad alone, 2.3e-3–6.8e-3 m / 5.3e-3–1.5e-2
    // rad with other work on the machine too (the run without the hog: 9.7e-6 m / 3.3e-5 rad).
    assert!(*pos < 2e-2, "position error {pos} m with the hog");
    assert!(*th < 5e-2, "heading error {th} rad with the hog");
    rig.stop();
}
