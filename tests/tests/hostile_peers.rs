//! A hostile peer on the same Zenoh network (no access control: loopback) against a live
//! lockstep run of controller, planner and plant: one far-future reference, one sensor sample
//! with its sequence number shifted by 2^63, forged answers to every sensor sample, puts on
//! wildcard keys, and a second controller for the same robot. Each attack failed on the `main`
//! before the hostile-peer hardening (measured there: the robot lost its references, the base
//! was locked out, forged torques were applied, the second controller served unnoticed); now
//! the run's torques are bit-identical to the one-process `wmr-eval` run, and the attack is
//! counted where it was stopped.

use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use wmr_protocol::{
    decode, encode, keys, CommandKind, ControllerMode, ReferenceSample, SensorSample, TorqueCommand,
};
use wmr_tests::*;
use zenoh::Wait;

const SCENARIO: &str = "paper-circle-slip";
/// Simulated seconds per run (the first 5000 of `wmr-eval`'s 20 000 torques are compared).
const DURATION_S: &str = "5";
const STEPS: usize = 5000;

/// One at a time: these runs are judged bit for bit, and five rigs at once on two cores only
/// make each slower.
static SERIAL: Mutex<()> = Mutex::new(());

/// A Zenoh session of the attacker's own, connected to the rig.
struct Attacker {
    rt: tokio::runtime::Runtime,
    session: zenoh::Session,
    subs: Vec<zenoh::pubsub::Subscriber<()>>,
}

impl Attacker {
    fn connect(endpoint: &str) -> Attacker {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .enable_all()
            .build()
            .expect("tokio runtime");
        let args = wmr_link::ZenohArgs {
            zenoh_connect: vec![endpoint.to_string()],
            ..Default::default()
        };
        let session = rt
            .block_on(wmr_link::open_session(&args, wmr_link::Role::Client))
            .expect("attacker session");
        Attacker {
            rt,
            session,
            subs: Vec::new(),
        }
    }

    /// Puts `payload` on `key` once a subscriber matches it (waited on, not slept on).
    fn put(&self, key: &str, payload: Vec<u8>) {
        self.rt.block_on(async {
            let p = self
                .session
                .declare_publisher(key.to_string())
                .await
                .expect("publisher");
            let deadline = std::time::Instant::now() + UP;
            while !p.matching_status().await.expect("matching").matching() {
                assert!(
                    std::time::Instant::now() < deadline,
                    "nobody subscribes {key}"
                );
                tokio::time::sleep(Duration::from_millis(5)).await;
            }
            p.put(payload).await.expect("put");
        });
    }

    /// Calls `f` with every sensor sample of `robot` and puts what it returns on `key`.
    fn on_sensors(
        &mut self,
        robot: &str,
        key: String,
        f: impl Fn(SensorSample) -> Option<Vec<u8>> + Send + Sync + 'static,
    ) {
        let session = self.session.clone();
        let sub = self.rt.block_on(async {
            self.session
                .declare_subscriber(keys::sensors(robot))
                .callback(move |s| {
                    if let Ok(sample) = decode::<SensorSample>(&s.payload().to_bytes()) {
                        if let Some(bytes) = f(sample) {
                            let _ = session.put(key.clone(), bytes).wait();
                        }
                    }
                })
                .await
                .expect("subscriber")
        });
        self.subs.push(sub);
    }
}

/// Runs the scenario across processes while `attack` runs against the rig (called once the
/// plant is stepping; an attacker it returns stays connected until the run is over); returns
/// the rig's counters and the plant summary after checking that the torques are
/// `wmr-eval`'s, bit for bit, and the torques the recorder saw.
fn run_attacked(
    tag: &str,
    attack: impl FnOnce(&Rig) -> Option<Attacker>,
) -> (serde_json::Value, serde_json::Value, Vec<TorqueCommand>) {
    run_attacked_when(tag, false, attack)
}

/// [`run_attacked`], the attacker connected before the plant starts when `before_plant`
/// (an attack that reacts to the stream: the 5 000-step lockstep run can be over before a
/// subscriber declared mid-run is matched on a loaded machine, as in one CI dry run).
fn run_attacked_when(
    tag: &str,
    before_plant: bool,
    attack: impl FnOnce(&Rig) -> Option<Attacker>,
) -> (serde_json::Value, serde_json::Value, Vec<TorqueCommand>) {
    let _serial = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    let rig = Rig::start(
        tag,
        SCENARIO,
        "fwnn-smo",
        "robots = [\"r1\"]",
        &[("r1", SCENARIO)],
        "r1",
    );
    let eval_csv = rig.dir.join("eval.csv");
    run_eval(&scenario(SCENARIO), "fwnn-smo", &eval_csv);
    let mut attack = Some(attack);
    let early = if before_plant {
        attack.take().and_then(|a| a(&rig))
    } else {
        None
    };
    let plant = rig.plant("r1", SCENARIO, &["--duration-s", DURATION_S]);
    assert!(
        rig.rec
            .wait_torques(Duration::from_secs(60), |t| t.len() > 200),
        "the plant runs"
    );
    let attacker = attack.and_then(|a| a(&rig)).or(early);
    let run = finish_plant(plant, Duration::from_secs(240));
    drop(attacker);
    assert!(run.success(), "{tag}: plant failed: {}", run.stdout);
    let a = torque_bits(&eval_csv);
    let b = torque_bits(&rig.trace("r1"));
    assert_eq!(b.len(), STEPS);
    let first_diff = a[..STEPS].iter().zip(&b).position(|(x, y)| x != y);
    assert_eq!(first_diff, None, "{tag}: torques differ from wmr-eval's");
    let counters = rig.rec.query_config("r1").expect("config reply")["counters"].clone();
    let summary = run.summary.clone().expect("plant JSON");
    let torques = rig.rec.torques().into_iter().map(|(_, c)| c).collect();
    rig.stop();
    (counters, summary, torques)
}

fn valid_reference(seq: u64, t_ns: u64) -> Vec<u8> {
    encode(&ReferenceSample {
        seq,
        t_ns,
        x_r: 5.0,
        y_r: -5.0,
        theta_r: 3.0,
        v_r: 2.0,
        w_r: -1.0,
        ..Default::default()
    })
}

#[test]
fn one_far_future_reference_is_refused_and_the_planner_keeps_driving() {
    let (c, _, _) = run_attacked("hostile-future-ref", |rig| {
        let a = Attacker::connect(&rig.endpoint);
        a.put(&keys::reference("r1"), valid_reference(u64::MAX, u64::MAX));
        None
    });
    // Before: accepted, then every planner reference refused (2 633 in a row measured).
    assert_eq!(num(&c, "out_of_range"), 1.0, "the forged reference: {c}");
    assert_eq!(
        num(&c, "stale_sequence"),
        0.0,
        "no planner reference refused: {c}"
    );
}

#[test]
fn one_sensor_sample_with_a_sequence_jump_does_not_lock_out_the_base() {
    let (c, _, torques) = run_attacked_when("hostile-seq-jump", true, |rig| {
        let mut a = Attacker::connect(&rig.endpoint);
        let sent = Arc::new(Mutex::new(false));
        a.on_sensors("r1", keys::sensors("r1"), move |s| {
            let mut done = sent.lock().unwrap();
            // Forge one, mid-run: the genuine sample, 2^63 ahead (not its own echo).
            if *done || s.seq < 1000 || s.seq >= 1 << 62 {
                return None;
            }
            *done = true;
            Some(encode(&SensorSample {
                seq: s.seq + (1 << 63),
                ..s
            }))
        });
        Some(a)
    });
    assert!(
        torques.iter().any(|c| c.kind == CommandKind::Refused),
        "the forged sample is refused"
    );
    // Before: accepted, then 4 588 genuine samples refused and the plant gave up.
    assert_eq!(num(&c, "stale_sequence"), 1.0, "{c}");
}

#[test]
fn forged_answers_are_never_applied() {
    let (c, plant, torques) = run_attacked("hostile-rogue-torque", |rig| {
        let mut a = Attacker::connect(&rig.endpoint);
        // Answer every sample first, at full torque, exactly as the controller would stamp
        // it; the real controller's answer comes tens of microseconds later.
        a.on_sensors("r1", keys::torque("r1"), |s| {
            Some(encode(&TorqueCommand {
                seq: s.seq,
                t_ns: s.t_ns,
                tau_l: 3.0,
                tau_r: -3.0,
                saturated: 0,
                mode: ControllerMode::Tracking,
                kind: CommandKind::Answer,
            }))
        });
        Some(a)
    });
    let forged = torques
        .iter()
        .filter(|c| c.tau_l == 3.0 && c.tau_r == -3.0)
        .count();
    assert!(forged > 100, "forged answers on the wire: {forged}");
    // Before: applied on 99.5 % of steps. Now each is counted as foreign by the plant.
    let foreign = num(&plant, "loop.foreign");
    eprintln!("forged answers ignored by the plant: {foreign}; controller counters {c}");
    assert!(foreign > 100.0, "{plant}");
}

#[test]
fn wildcard_puts_reach_no_robot() {
    let (c, plant, _) = run_attacked("hostile-wildcard", |rig| {
        let a = Attacker::connect(&rig.endpoint);
        a.put("wmr/*/reference", valid_reference(u64::MAX - 1, 1_000_000));
        a.put(
            "wmr/*/torque",
            encode(&TorqueCommand {
                seq: 0,
                t_ns: 0,
                tau_l: 3.0,
                tau_r: 3.0,
                saturated: 0,
                mode: ControllerMode::Tracking,
                kind: CommandKind::Answer,
            }),
        );
        a.put(
            "wmr/**",
            encode(&SensorSample {
                seq: u64::MAX,
                t_ns: u64::MAX,
                ..Default::default()
            }),
        );
        None
    });
    // The reference and sensor subscribers each saw one misrouted put (the `wmr/**` one
    // reaches both the sensor and the reference subscriber: 3 in all).
    assert_eq!(num(&c, "wrong_kind"), 3.0, "{c}");
    assert!(num(&plant, "loop.foreign") >= 2.0, "{plant}");
}

#[test]
fn a_second_controller_for_a_served_robot_refuses_to_start() {
    let (c, _, _) = run_attacked("hostile-second-controller", |rig| {
        let log = rig.dir.join("second-controller.log");
        let mut second = Proc::spawn(
            "second wmr-controller",
            Command::new(bin("wmr-controller"))
                .args(["--zenoh-listen", &free_endpoint()])
                .args(["--zenoh-connect", &rig.endpoint])
                .arg("--config")
                .arg(&rig.config)
                .env("RUST_LOG", "warn")
                .stdout(Stdio::null())
                .stderr(std::fs::File::create(&log).expect("log file")),
        );
        let status = second.wait(UP).expect("the second controller exits");
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        assert!(!status.success(), "second controller: {status:?}\n{text}");
        assert!(
            text.contains("already served by controller"),
            "names the reason: {text}"
        );
        None
    });
    assert_eq!(num(&c, "stale_sequence"), 0.0, "{c}");
}
