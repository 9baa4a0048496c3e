//! Access control and mutual TLS with a real router: a real `zenohd` 1.10.2 runs
//! `deploy/zenoh/router.json5` (QUIC only, mutual TLS 1.3, ACL deny by default) on a free
//! loopback port; a real `wmr-controller`, `wmr-planner` and lockstep `wmr-plant` (robot r1) connect
//! to it as clients with their `deploy/zenoh/*.json5` and certificates from
//! `scripts/gen-certs.sh`. The run completes and its torques are bit-identical to
//! `wmr-eval`'s, while
//! - a session with a certificate of another CA (`rogue`), or with no client certificate,
//!   cannot connect, or receives no torque;
//! - an `intruder` (a certificate of the right CA, no permission) that puts valid-looking
//!   sensor samples and torque commands on r1's keys all through the run reaches nobody: the
//!   controller's counters (asked by the dashboard identity) count exactly the plant's 20 000
//!   samples and no rejection, the base never sees the intruder's torque, and the intruder's
//!   own subscriber and config query get nothing;
//! - a wildcard put `wmr/*/reference` by the authenticated planner identity is not delivered
//!   (the ACL names every robot's key exactly).
//!
//! A control case proves those puts would be counted: the same router configuration with the
//! ACL turned off, the same identities and the same puts, and the controller counts the
//! intruder's sample (accepted, then duplicates) and rejects the planner's wildcard
//! reference, the base sees the intruder's torque, and the intruder receives torques and a
//! config reply.

use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use wmr_loop::procs::start_planner_with;
use wmr_protocol::{
    encode, sensor_valid, CommandKind, ReferenceSample, SensorSample, TorqueCommand,
};
use wmr_tests::secure::*;
use wmr_tests::*;
use zenoh::Wait;

/// Sequence number of the intruder's sensor samples (the plant's run from 0 to 19 999).
const INTRUDER_SENSOR_SEQ: u64 = 7_777_777;
/// Sequence number of the intruder's torque commands.
const INTRUDER_TORQUE_SEQ: u64 = 9_999_999;
const SCENARIO: &str = "paper-circle-slip";
const KIND: &str = "fwnn-smo";

fn start_controller_secure(config: &Path, zenoh_config: &Path, endpoint: &str) -> Proc {
    Proc::spawn(
        "wmr-controller",
        Command::new(bin("wmr-controller"))
            .arg("--config")
            .arg(config)
            .arg("--zenoh-config")
            .arg(zenoh_config)
            .args(["--zenoh-connect", endpoint])
            .env("RUST_LOG", "warn")
            .stdout(Stdio::null())
            .stderr(Stdio::inherit()),
    )
}

/// The intruder's and the planner identity's puts, repeated every 5 ms from a thread.
struct Attack {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<(u64, u64)>>,
}

impl Attack {
    /// `intruder` puts a valid-looking sensor sample and torque command on r1's keys and asks
    /// r1's config; `planner` puts a reference with a NaN on `wmr/*/reference`.
    fn start(intruder: zenoh::Session, planner: zenoh::Session) -> Attack {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            let sample = encode(&SensorSample {
                seq: INTRUDER_SENSOR_SEQ,
                t_ns: 1_000_000,
                valid: sensor_valid::ALL,
                ..Default::default()
            });
            let torque = encode(&TorqueCommand {
                seq: INTRUDER_TORQUE_SEQ,
                t_ns: 1_000_000,
                tau_l: 1.25,
                tau_r: -1.25,
                kind: CommandKind::Answer,
                ..Default::default()
            });
            let reference = encode(&ReferenceSample {
                seq: INTRUDER_SENSOR_SEQ,
                t_ns: 1_000_000,
                x_r: f64::NAN,
                ..Default::default()
            });
            let (mut rounds, mut replies) = (0, 0);
            while !flag.load(Ordering::Relaxed) {
                // Errors are not expected (a denied put is dropped by the router silently).
                let _ = intruder.put("wmr/r1/sensors", sample.clone()).wait();
                let _ = intruder.put("wmr/r1/torque", torque.clone()).wait();
                let _ = planner.put("wmr/*/reference", reference.clone()).wait();
                if rounds % 20 == 0
                    && query_config(&intruder, "r1", Duration::from_millis(50)).is_some()
                {
                    replies += 1;
                }
                rounds += 1;
                std::thread::sleep(Duration::from_millis(5));
            }
            (rounds, replies)
        });
        Attack {
            stop,
            thread: Some(thread),
        }
    }

    /// Stops it: (rounds of puts, config replies the intruder got).
    fn stop(mut self) -> (u64, u64) {
        self.stop.store(true, Ordering::Relaxed);
        self.thread
            .take()
            .expect("running")
            .join()
            .expect("attack thread")
    }
}

impl Drop for Attack {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn session(certs: &Path, role: &str, endpoint: &str) -> zenoh::Session {
    open(client_config(certs, Some(role), "ca.pem", endpoint, 5_000))
        .unwrap_or_else(|e| panic!("{role} session: {e}"))
}

/// Without the ACL, the intruder's and the wildcard puts are counted: what the main run's
/// zeros are compared with.
fn control_case(dir: &Path, certs: &Path, service: &Path) {
    let router = deploy_config("router", certs, dir, "router-no-acl", &[ACL_OFF]);
    let ep = free_quic_endpoint();
    let _zenohd = start_zenohd(&[], &router, &[&ep]);
    assert!(
        wait_serving(certs, &ep, UP),
        "zenohd (no ACL) serving on {ep}"
    );
    let ctl = deploy_config("controller", certs, dir, "controller", &[]);
    let _controller = start_controller_secure(service, &ctl, &ep);
    let dash = session(certs, "dashboard", &ep);
    assert!(
        wait_alive(&dash, "wmr/r1/alive/controller/**", UP),
        "controller up (no ACL)"
    );
    let base = session(certs, "base-r1", &ep);
    let base_torque = Counter::new(&base, "wmr/r1/torque");
    let intruder = session(certs, "intruder", &ep);
    let intruder_torque = Counter::new(&intruder, "wmr/r1/torque");
    let planner = session(certs, "planner", &ep);

    let attack = Attack::start(intruder.clone(), planner.clone());
    let deadline = Instant::now() + Duration::from_secs(15);
    let mut counters = serde_json::Value::Null;
    let seen = loop {
        if let Some(reply) = query_config(&dash, "r1", Duration::from_secs(2)) {
            counters = reply["counters"].clone();
        }
        let counted = counters.is_object()
            && num(&counters, "sensor_accepted") + num(&counters, "sensor_duplicate") >= 1.0
            && rejections(&counters) >= 1;
        if counted
            && base_torque.torques_for(INTRUDER_TORQUE_SEQ) > 0
            && intruder_torque.torques_for(INTRUDER_SENSOR_SEQ) > 0
        {
            break true;
        }
        if Instant::now() > deadline {
            break false;
        }
        // (The controller rate-limits config queries: ask at 4 Hz.)
        std::thread::sleep(Duration::from_millis(250));
    };
    let (rounds, replies) = attack.stop();
    eprintln!(
        "control (no ACL): {rounds} rounds of puts; controller counters {counters}; base saw \
         {} intruder torques; intruder saw {} torques, {replies} config replies",
        base_torque.torques_for(INTRUDER_TORQUE_SEQ),
        intruder_torque.count()
    );
    assert!(
        seen,
        "without the ACL the intruder's sample and torque and the wildcard reference are \
         delivered: counters {counters}, base saw {} intruder torques, intruder saw {} answers",
        base_torque.torques_for(INTRUDER_TORQUE_SEQ),
        intruder_torque.torques_for(INTRUDER_SENSOR_SEQ)
    );
    assert!(
        replies >= 1,
        "without the ACL the intruder's config query is answered"
    );
}

#[test]
fn mtls_and_acl_keep_out_rogues_intruders_and_wildcards() {
    let t0 = Instant::now();
    zenohd(); // fails at once, naming scripts/install-zenohd.sh, if there is none
    let dir = scratch_dir("tls-acl");
    let certs = gen_certs(&dir);
    let sc = Scenario::load(&scenario(SCENARIO)).expect("scenario");
    let service = service_config(&dir, &sc, KIND, "robots = [\"r1\"]");

    control_case(&dir, &certs, &service);
    let t_control = t0.elapsed();

    // The deployment: router with ACL, every process a client with its role's certificate.
    let router = deploy_config("router", &certs, &dir, "router", &[]);
    let ep = free_quic_endpoint();
    let _zenohd = start_zenohd(&[], &router, &[&ep]);
    assert!(wait_serving(&certs, &ep, UP), "zenohd serving on {ep}");
    let ctl = deploy_config("controller", &certs, &dir, "controller", &[]);
    let controller = start_controller_secure(&service, &ctl, &ep);
    let dash = session(&certs, "dashboard", &ep);
    assert!(
        wait_alive(&dash, "wmr/r1/alive/controller/**", UP),
        "controller up behind the ACL"
    );
    let planner_cfg = deploy_config("planner", &certs, &dir, "planner", &[]);
    let planner = start_planner_with(
        &ep,
        &scenario(SCENARIO),
        "r1",
        &["--zenoh-config", planner_cfg.to_str().unwrap()],
    );
    assert!(
        wait_alive(&dash, "wmr/r1/alive/planner", UP),
        "planner up behind the ACL"
    );
    let dash_torque = Counter::new(&dash, "wmr/r1/torque");

    // (a) Another CA's certificate, or none: the router's mTLS refuses the link.
    let mut outsiders = vec![];
    for (name, cert) in [("rogue", Some("rogue")), ("no certificate", None)] {
        match open(client_config(&certs, cert, "ca.pem", &ep, 2_000)) {
            Err(e) => eprintln!("{name}: zenoh::open failed as it must: {e}"),
            Ok(s) => {
                eprintln!("{name}: zenoh::open returned a session; it must receive nothing");
                let c = Counter::new(&s, "wmr/r1/torque");
                outsiders.push((name, s, c));
            }
        }
    }

    let base = session(&certs, "base-r1", &ep);
    let base_torque = Counter::new(&base, "wmr/r1/torque");
    let intruder = session(&certs, "intruder", &ep);
    let intruder_torque = Counter::new(&intruder, "wmr/r1/torque");
    let planner_identity = session(&certs, "planner", &ep);

    let eval_csv = dir.join("eval.csv");
    let eval = run_eval(&scenario(SCENARIO), KIND, &eval_csv);
    let base_cfg = deploy_config("base-r1", &certs, &dir, "base-r1", &[]);
    let trace = dir.join("plant-r1.csv");
    let t_run = Instant::now();
    let plant = start_plant(
        &ep,
        &[
            "--zenoh-config",
            base_cfg.to_str().unwrap(),
            "--robot",
            "r1",
            "--clock",
            "lockstep",
            "--scenario",
            scenario(SCENARIO).to_str().unwrap(),
            "--trace",
            trace.to_str().unwrap(),
        ],
    );
    // (b), (c): all through the run.
    let attack = Attack::start(intruder.clone(), planner_identity.clone());
    let run = finish_plant(plant, Duration::from_secs(120));
    let run_wall = t_run.elapsed();
    let (rounds, intruder_replies) = attack.stop();
    assert!(run.success(), "plant failed behind the ACL: {}", run.stdout);
    let plant_summary = run.summary.clone().expect("plant JSON");

    // The run tracks: the same torques as the one-process evaluation, bit for bit.
    let a = torque_bits(&eval_csv);
    let b = torque_bits(&trace);
    assert_eq!(a.len(), 20_000);
    assert_eq!(a.len(), b.len());
    assert_eq!(
        a.iter().zip(&b).position(|(x, y)| x != y),
        None,
        "torques differ from wmr-eval behind TLS + ACL"
    );
    let counters = query_config(&dash, "r1", Duration::from_secs(5))
        .expect("the dashboard identity may query the config")["counters"]
        .clone();
    eprintln!(
        "ACL run: {:.2} s for 20 000 lockstep steps ({:.0} steps/s) over QUIC via zenohd; \
         {rounds} rounds of intruder + wildcard puts; counters {counters}; plant loop {}; \
         dashboard saw {} torques; base saw {} intruder torques; intruder saw {} of the controller's \
         torques and {intruder_replies} config replies; max |y_e| eval {}",
        run_wall.as_secs_f64(),
        20_000.0 / run_wall.as_secs_f64(),
        plant_summary["loop"],
        dash_torque.count(),
        base_torque.torques_for(INTRUDER_TORQUE_SEQ),
        intruder_torque.torques_not_for(INTRUDER_TORQUE_SEQ),
        num(&eval, "max_abs.y_e"),
    );
    assert!(
        rounds >= 20,
        "the attack ran during the run ({rounds} rounds)"
    );
    // (b) The controller counted the plant's samples and nothing else: an intruder sample
    // would be one more accepted (or a stale sequence or a duplicate), and the planner's
    // wildcard reference a rejection (wrong key, or non-finite), as the control case shows.
    assert_eq!(num(&counters, "sensor_accepted"), 20_000.0, "{counters}");
    assert_eq!(rejections(&counters), 0, "{counters}");
    assert_eq!(
        base_torque.torques_for(INTRUDER_TORQUE_SEQ),
        0,
        "the base received the intruder's torque"
    );
    let ignored = num(&plant_summary, "loop.ignored");
    assert!(
        ignored < rounds as f64 / 2.0,
        "the plant ignored {ignored} commands: the intruder's {rounds} reached it?"
    );
    // (Its own puts come back to its own subscriber, inside its session: those are not
    // counted.)
    assert_eq!(
        intruder_torque.torques_not_for(INTRUDER_TORQUE_SEQ),
        0,
        "the intruder received the controller's torques"
    );
    // (`foreign`: commands without the bound controller's id, where the plant counts them.)
    let foreign = plant_summary["loop"]["foreign"].as_f64().unwrap_or(0.0);
    assert_eq!(
        foreign, 0.0,
        "the plant saw foreign commands: {plant_summary}"
    );
    assert_eq!(
        intruder_replies, 0,
        "the intruder's config query was answered"
    );
    assert!(
        dash_torque.count() >= 20_000,
        "the dashboard identity reads the torques ({})",
        dash_torque.count()
    );
    // (a) The outsiders that got a session at all received nothing.
    for (name, _s, c) in &outsiders {
        assert_eq!(c.count(), 0, "{name} received torques");
    }

    let st = controller.stop(UP);
    assert!(st.is_some_and(|s| s.success()), "controller exit {st:?}");
    let st = planner.stop(UP);
    assert!(st.is_some_and(|s| s.success()), "planner exit {st:?}");
    eprintln!(
        "tls_acl wall time: {:.1} s (control case {:.1} s)",
        t0.elapsed().as_secs_f64(),
        t_control.as_secs_f64()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
