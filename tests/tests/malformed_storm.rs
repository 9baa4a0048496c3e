//! A storm of malformed payloads on one robot's keys does not disturb a healthy robot served
//! by the same controller process (its torques stay bit-identical to `wmr-eval`), and every
//! rejection is counted, by reason, in the storm robot's counters.

use std::time::Duration;

use wmr_protocol::codec::{MAX_PAYLOAD_LEN, SCHEMA_VERSION};
use wmr_protocol::{
    encode, keys, sensor_valid, CommandKind, ReferenceSample, SensorSample, TorqueCommand,
};
use wmr_tests::*;
use zenoh::qos::CongestionControl;
use zenoh::Wait;

const N: u64 = 400;

fn good_sample(seq: u64) -> SensorSample {
    SensorSample {
        seq,
        t_ns: seq * 1_000_000,
        omega_l: 20.0,
        omega_r: 20.0,
        v: 1.0,
        valid: sensor_valid::ALL,
        ..Default::default()
    }
}

#[test]
fn garbage_on_one_robot_leaves_the_other_untouched_and_is_counted() {
    let rig = Rig::start_with_log(
        "storm",
        "paper-circle-slip",
        "fwnn-smo",
        "robots = [\"healthy\", \"storm\"]",
        &[("healthy", "paper-circle-slip")],
        "storm",
        "warn",
    );
    let eval_csv = rig.dir.join("eval.csv");
    run_eval(&scenario("paper-circle-slip"), "fwnn-smo", &eval_csv);
    let plant = rig.plant("healthy", "paper-circle-slip", &[]);

    let session = rig.rec.session().clone();
    let (sensors, reference) = rig.rec.block_on(async {
        let p = |k: String| {
            session
                .declare_publisher(k)
                .congestion_control(CongestionControl::Block)
        };
        (
            p(keys::sensors("storm")).await.unwrap(),
            p(keys::reference("storm")).await.unwrap(),
        )
    });
    // Wait until the controller's subscribers match the storm publishers (no fixed sleep).
    for p in [&sensors, &reference] {
        let deadline = std::time::Instant::now() + UP;
        while !p.matching_status().wait().is_ok_and(|m| m.matching()) {
            assert!(
                std::time::Instant::now() < deadline,
                "storm publisher matched"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    let valid_ref = encode(&ReferenceSample {
        seq: 10,
        t_ns: 10,
        v_r: 1.0,
        ..Default::default()
    });
    reference.put(valid_ref).wait().unwrap();
    let mut expected = serde_json::Map::new();
    let mut send =
        |name: &str, publisher: &zenoh::pubsub::Publisher<'_>, make: &dyn Fn(u64) -> Vec<u8>| {
            for i in 0..N {
                publisher.put(make(i)).wait().unwrap();
            }
            expected.insert(name.to_string(), serde_json::json!(N));
        };
    send("stale_sequence", &reference, &|i| {
        encode(&ReferenceSample {
            seq: i % 10,
            v_r: 1.0,
            ..Default::default()
        })
    });
    send("bad_magic", &sensors, &|i| {
        format!("garbage payload number {i:08}: not a wmr message!!").into_bytes()
    });
    send("truncated", &sensors, &|i| {
        encode(&good_sample(i))[..(i as usize % 80)].to_vec()
    });
    send("bad_version", &sensors, &|i| {
        let mut b = encode(&good_sample(i));
        b[4..6].copy_from_slice(&(SCHEMA_VERSION + 1 + (i % 7) as u16).to_le_bytes());
        b
    });
    send("oversize", &sensors, &|i| {
        let mut b = encode(&good_sample(i));
        b.resize(
            if i % 2 == 0 {
                b.len() + 1
            } else {
                MAX_PAYLOAD_LEN + 10
            },
            0xAA,
        );
        b
    });
    send("wrong_kind", &sensors, &|i| {
        encode(&TorqueCommand {
            seq: i,
            ..Default::default()
        })
    });
    send("non_finite", &sensors, &|i| {
        let mut s = good_sample(100 + i);
        match i % 3 {
            0 => s.omega_l = f64::NAN,
            1 => s.v = f64::INFINITY,
            _ => s.theta = f64::NEG_INFINITY,
        }
        encode(&s)
    });
    send("out_of_range", &sensors, &|i| {
        let mut s = good_sample(1000 + i);
        s.omega_r = 1e6;
        encode(&s)
    });

    let run = finish_plant(plant, Duration::from_secs(240));
    assert!(run.success(), "healthy plant failed: {}", run.stdout);
    let first_diff = torque_bits(&eval_csv)
        .iter()
        .zip(&torque_bits(&rig.trace("healthy")))
        .position(|(a, b)| a != b);
    assert_eq!(
        first_diff, None,
        "the healthy robot's torques were disturbed"
    );

    // Every storm payload has been handled once the counters add up (waited for, not slept).
    let total: u64 = expected.len() as u64 * N;
    let deadline = std::time::Instant::now() + UP;
    let storm = loop {
        let storm = rig.rec.query_config("storm").expect("storm config reply");
        let c = &storm["counters"];
        let seen: u64 = expected.keys().map(|k| c[k].as_u64().unwrap_or(0)).sum();
        if seen >= total || std::time::Instant::now() > deadline {
            break storm;
        }
        // Within the config queryable's rate limit (20/s).
        std::thread::sleep(Duration::from_millis(100));
    };
    let counters = &storm["counters"];
    for (name, n) in &expected {
        assert_eq!(&counters[name], n, "{name}: {counters}");
    }
    assert_eq!(counters["sensor_accepted"], 0, "{counters}");
    assert_eq!(counters["reference_accepted"], 1, "{counters}");
    assert_eq!(counters["malformed"], 0, "{counters}");
    let t = rig.rec.torques();
    assert!(
        t.iter()
            .all(|(_, c)| c.kind == CommandKind::Refused && c.tau_l == 0.0 && c.tau_r == 0.0),
        "no storm payload produced anything but a zero-torque refusal"
    );
    // The decodable but invalid samples (non-finite, out of range) are answered as refused
    // (under drop QoS a few answers may be lost; none is invented).
    assert!(
        !t.is_empty() && t.len() as u64 <= 2 * N,
        "{} refusals for {} refused samples",
        t.len(),
        2 * N
    );
    let healthy = rig
        .rec
        .query_config("healthy")
        .expect("healthy config reply");
    assert_eq!(healthy["counters"]["sensor_accepted"], 20_000);
    assert_eq!(healthy["counters"]["bad_magic"], 0);
    rig.stop();
}
