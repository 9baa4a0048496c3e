//! Fuzz targets of the decoder and the validation (bolero, stable Rust).
//!
//! Under a plain `cargo test` each target is an ordinary `#[test]`: bolero replays the corpus
//! in `tests/__fuzz__/<target>/corpus/` (the golden vectors: every valid kind and every
//! invalid payload), then runs random inputs, bounded by [`ITERATIONS`] and [`TEST_TIME`]
//! (`BOLERO_RANDOM_ITERATIONS` / `BOLERO_RANDOM_TEST_TIME_MS` override both, for a longer run).
//! Coverage-guided, where a nightly toolchain and libFuzzer are at hand:
//! `cargo bolero test -p wmr-protocol --test fuzz_decode decode_bytes` (docs/ci.md, "Fuzzing").
//!
//! - [`decode_bytes`]: arbitrary bytes into `decode::<T>` for every message type, as they are
//!   and again behind a valid header of a kind chosen by the first byte and cut or padded to
//!   that kind's length (so random bytes reach the body decoder and the validation). Never a
//!   panic; at most one type decodes; whatever decodes re-encodes to the same bytes (the codec
//!   is a bijection on what it accepts: exact header, exact length, fixed-width integers, raw
//!   IEEE-754 bits, enum indices in range); every validation function returns, and what it
//!   accepts is finite and within its limits.
//! - [`structured_roundtrip`]: arbitrary field values (every f64 from arbitrary bits, so NaN
//!   with any payload, infinities, subnormals and −0) encoded and decoded: every field comes
//!   back bit for bit.

use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};
use std::time::Duration;

use wmr_protocol::codec::{MAGIC, SCHEMA_VERSION};
use wmr_protocol::validate::check_slip_estimate;
use wmr_protocol::*;

/// Random inputs per target in a default `cargo test` run.
const ITERATIONS: usize = 1_000_000;
/// Time cap per target in a default `cargo test` run.
const TEST_TIME: Duration = Duration::from_secs(5);

/// Payloads that decoded, and decoded messages that passed their validation, in this run
/// (so a target that stopped reaching the decoder or the validation fails).
static DECODED: AtomicUsize = AtomicUsize::new(0);
static VALID: AtomicUsize = AtomicUsize::new(0);
/// Inputs run by `decode_bytes` (each is checked as it is and behind a valid header).
static INPUTS: AtomicUsize = AtomicUsize::new(0);

/// `decode::<M>`; on success the re-encoding must be the input.
fn decodes<M: WireMessage>(bytes: &[u8]) -> Option<M> {
    let m = decode::<M>(bytes).ok()?;
    DECODED.fetch_add(1, Relaxed);
    assert_eq!(
        encode(&m),
        bytes,
        "{} re-encodes differently",
        M::KIND.name()
    );
    assert_eq!(peek_header(bytes).map(|h| h.kind), Ok(M::KIND));
    Some(m)
}

/// Every decoder and every validation on `bytes`: the invariants of the module doc.
fn check_payload(bytes: &[u8]) {
    let limits = Limits::default();
    let mut decoded = 0;
    if let Some(s) = decodes::<SensorSample>(bytes) {
        decoded += 1;
        if limits.check_sensor(&s).is_ok() {
            VALID.fetch_add(1, Relaxed);
            assert_eq!(s.valid & sensor_valid::RESERVED, 0);
            let has = |bit| s.valid & bit != 0;
            let mut measured = vec![];
            if has(sensor_valid::ENCODERS) {
                measured.extend([s.omega_l, s.omega_r]);
            }
            if has(sensor_valid::POSITION) {
                measured.extend([s.x, s.y]);
            }
            if has(sensor_valid::MEASURED_TORQUE) {
                measured.extend([s.tau_meas_l, s.tau_meas_r]);
            }
            assert!(measured.iter().all(|v| v.is_finite()), "{s:?}");
        }
    }
    if let Some(r) = decodes::<ReferenceSample>(bytes) {
        decoded += 1;
        if limits.check_reference(&r).is_ok() {
            VALID.fetch_add(1, Relaxed);
            let f = [r.x_r, r.y_r, r.theta_r, r.v_r, r.w_r, r.v_r_dot, r.w_r_dot];
            assert!(f.iter().all(|v| v.is_finite()), "{r:?}");
            assert!(r.v_r.abs() <= limits.max_speed);
        }
    }
    if let Some(c) = decodes::<TorqueCommand>(bytes) {
        decoded += 1;
        if limits.check_command(&c).is_ok() {
            VALID.fetch_add(1, Relaxed);
            for t in [c.tau_l, c.tau_r] {
                assert!(t.is_finite() && t.abs() <= limits.max_torque, "{c:?}");
            }
            if !c.kind.is_answer() {
                assert_eq!((c.tau_l, c.tau_r, c.saturated), (0.0, 0.0, 0), "{c:?}");
            }
        }
    }
    if let Some(c) = decodes::<WheelSpeedCommand>(bytes) {
        decoded += 1;
        if limits.check_wheel_speed_command(&c).is_ok() {
            VALID.fetch_add(1, Relaxed);
            for w in [c.omega_d_l, c.omega_d_r] {
                assert!(w.is_finite() && w.abs() <= limits.max_wheel_speed, "{c:?}");
            }
            if !c.kind.is_answer() {
                assert_eq!(
                    (c.omega_d_l, c.omega_d_r, c.limited),
                    (0.0, 0.0, 0),
                    "{c:?}"
                );
            }
        }
    }
    if let Some(e) = decodes::<SlipEstimate>(bytes) {
        decoded += 1;
        if check_slip_estimate(&e).is_ok() {
            VALID.fetch_add(1, Relaxed);
            for i in [e.i_hat_l, e.i_hat_r] {
                assert!(i > -1.0 && i < 1.0, "{e:?}");
            }
        }
    }
    decoded += decodes::<ControllerStatus>(bytes).is_some() as usize;
    decoded += decodes::<PlantTruth>(bytes).is_some() as usize;
    assert!(
        decoded <= 1,
        "{decoded} message types decode the same bytes"
    );
}

/// `body` behind a valid header of the kind picked by `pick`, cut or zero-padded to that
/// kind's exact length.
fn near_valid(pick: u8, body: &[u8]) -> Vec<u8> {
    let kind = MessageKind::ALL[pick as usize % MessageKind::ALL.len()];
    let mut b = MAGIC.to_vec();
    b.extend_from_slice(&SCHEMA_VERSION.to_le_bytes());
    b.extend_from_slice(&[kind as u8, 0]);
    let len = kind.body_len();
    b.extend(body.iter().copied().chain(std::iter::repeat(0)).take(len));
    b
}

#[test]
fn decode_bytes() {
    bolero::check!()
        .with_iterations(ITERATIONS)
        .with_test_time(TEST_TIME)
        .for_each(|bytes: &[u8]| {
            INPUTS.fetch_add(1, Relaxed);
            check_payload(bytes);
            if let Some((&pick, body)) = bytes.split_first() {
                check_payload(&near_valid(pick, body));
            }
        });
    // Measured: 796 709 decoded and 381 261 valid in 1 000 022 inputs (80 %, 38 %).
    let (decoded, valid) = (DECODED.load(Relaxed), VALID.load(Relaxed));
    let inputs = INPUTS.load(Relaxed) as f64;
    println!("decode_bytes: {decoded} decoded, {valid} passed validation, of {inputs} inputs");
    assert!(
        decoded as f64 > 0.7 * inputs && valid as f64 > 0.3 * inputs,
        "{decoded} decoded, {valid} valid of {inputs} inputs"
    );
}

/// The header must be refused as a whole: a valid body behind a broken header never decodes.
#[test]
fn near_valid_payloads_decode_and_broken_headers_do_not() {
    for (i, kind) in MessageKind::ALL.iter().enumerate() {
        let good = near_valid(i as u8, &[]);
        assert_eq!(peek_header(&good).unwrap().kind, *kind);
        for at in 0..HEADER_LEN {
            let mut bad = good.clone();
            bad[at] ^= 0x40;
            assert!(peek_header(&bad).is_err(), "{kind:?} byte {at}");
        }
    }
    // All-zero bodies are valid messages of every kind (enum index 0 everywhere).
    assert!(decode::<ControllerStatus>(&near_valid(4, &[])).is_ok());
}

const MODES: [ControllerMode; 3] = [
    ControllerMode::Waiting,
    ControllerMode::Tracking,
    ControllerMode::SafeStop,
];
const REASONS: [ModeReason; 8] = [
    ModeReason::None,
    ModeReason::NoSensorData,
    ModeReason::NoReference,
    ModeReason::SensorTimeout,
    ModeReason::ReferenceStale,
    ModeReason::NumericalFault,
    ModeReason::Shutdown,
    ModeReason::TractionLimited,
];

/// Arbitrary field values: integers, f64 bit patterns, bitmasks, enum selectors.
type Fields = ([u64; 16], [u64; 14], [u32; 2], [u8; 3]);

/// Encodes `m`, decodes it, and checks that every field came back bit for bit: `bits` lists
/// each field as raw bits (integers as they are, f64 by `to_bits`, enums by index).
fn roundtrip<M: WireMessage + std::fmt::Debug>(m: &M, bits: fn(&M) -> Vec<u64>) {
    let bytes = encode(m);
    assert_eq!(bytes.len(), HEADER_LEN + M::BODY_LEN);
    let back: M = decode(&bytes).unwrap_or_else(|e| panic!("{m:?}: {e}"));
    assert_eq!(bits(&back), bits(m), "{} fields", M::KIND.name());
    assert_eq!(encode(&back), bytes);
}

fn check_fields((u, fb, masks, sel): &Fields) {
    let f = |i: usize| f64::from_bits(fb[i]);
    let counters = MessageCounters {
        sensor_accepted: u[0],
        reference_accepted: u[1],
        sensor_duplicate: u[2],
        truncated: u[3],
        oversize: u[4],
        bad_magic: u[5],
        bad_version: u[6],
        wrong_kind: u[7],
        malformed: u[8],
        non_finite: u[9],
        out_of_range: u[10],
        reserved_bits: u[11],
        stale_sequence: u[12],
    };
    let mode = MODES[sel[0] as usize % MODES.len()];
    let reason = REASONS[sel[1] as usize % REASONS.len()];
    let kind = CommandKind::ALL[sel[2] as usize % CommandKind::ALL.len()];
    roundtrip(
        &SensorSample {
            seq: u[0],
            t_ns: u[1],
            omega_l: f(0),
            omega_r: f(1),
            yaw_rate: f(2),
            x: f(3),
            y: f(4),
            theta: f(5),
            v: f(6),
            tau_meas_l: f(7),
            tau_meas_r: f(8),
            valid: masks[0],
        },
        |s| {
            let f = [s.omega_l, s.omega_r, s.yaw_rate, s.x, s.y, s.theta, s.v];
            let mut b = vec![
                s.seq,
                s.t_ns,
                s.tau_meas_l.to_bits(),
                s.tau_meas_r.to_bits(),
            ];
            b.extend(f.iter().map(|v| v.to_bits()));
            b.push(s.valid.into());
            b
        },
    );
    roundtrip(
        &ReferenceSample {
            seq: u[2],
            t_ns: u[3],
            x_r: f(0),
            y_r: f(1),
            theta_r: f(2),
            v_r: f(3),
            w_r: f(4),
            v_r_dot: f(5),
            w_r_dot: f(6),
        },
        |r| {
            let f = [r.x_r, r.y_r, r.theta_r, r.v_r, r.w_r, r.v_r_dot, r.w_r_dot];
            let mut b = vec![r.seq, r.t_ns];
            b.extend(f.iter().map(|v| v.to_bits()));
            b
        },
    );
    roundtrip(
        &TorqueCommand {
            seq: u[4],
            t_ns: u[5],
            tau_l: f(7),
            tau_r: f(8),
            saturated: masks[1],
            mode,
            kind,
        },
        |c| {
            vec![
                c.seq,
                c.t_ns,
                c.tau_l.to_bits(),
                c.tau_r.to_bits(),
                c.saturated.into(),
                c.mode as u64,
                c.kind as u64,
            ]
        },
    );
    roundtrip(
        &SlipEstimate {
            seq: u[6],
            t_ns: u[7],
            i_hat_l: f(9),
            i_hat_r: f(10),
            s1: f(11),
            s2: f(12),
            v_lat_hat: f(13),
            flags: masks[0] ^ masks[1],
        },
        |e| {
            let f = [e.i_hat_l, e.i_hat_r, e.s1, e.s2, e.v_lat_hat];
            let mut b = vec![e.seq, e.t_ns, e.flags.into()];
            b.extend(f.iter().map(|v| v.to_bits()));
            b
        },
    );
    roundtrip(
        &ControllerStatus {
            seq: u[13],
            t_ns: u[14],
            mode,
            reason,
            x_e: f(0),
            y_e: f(1),
            theta_e: f(2),
            s_l: f(3),
            s_r: f(4),
            u_hat_l: f(5),
            u_hat_r: f(6),
            ref_delay_s: f(7),
            compute_ns: u[15],
            watchdog_trips: u[0] ^ u[15],
            counters,
        },
        |s| {
            let f = [
                s.x_e,
                s.y_e,
                s.theta_e,
                s.s_l,
                s.s_r,
                s.u_hat_l,
                s.u_hat_r,
                s.ref_delay_s,
            ];
            let c = &s.counters;
            let mut b = vec![s.seq, s.t_ns, s.mode as u64, s.reason as u64];
            b.extend(f.iter().map(|v| v.to_bits()));
            b.extend([s.compute_ns, s.watchdog_trips]);
            b.extend([
                c.sensor_accepted,
                c.reference_accepted,
                c.sensor_duplicate,
                c.truncated,
                c.oversize,
                c.bad_magic,
                c.bad_version,
                c.wrong_kind,
                c.malformed,
                c.non_finite,
                c.out_of_range,
                c.reserved_bits,
                c.stale_sequence,
            ]);
            b
        },
    );
    roundtrip(
        &PlantTruth {
            seq: u[8],
            t_ns: u[9],
            x: f(0),
            y: f(1),
            theta: f(2),
            v: f(3),
            w: f(4),
            i_l: f(5),
            i_r: f(6),
            tau_d_l: f(7),
            tau_d_r: f(8),
            tau_l: f(9),
            tau_r: f(10),
            v_lat: f(11),
            mu_l: f(12),
            mu_r: f(13),
        },
        |t| {
            let f = [
                t.x, t.y, t.theta, t.v, t.w, t.i_l, t.i_r, t.tau_d_l, t.tau_d_r, t.tau_l, t.tau_r,
                t.v_lat, t.mu_l, t.mu_r,
            ];
            let mut b = vec![t.seq, t.t_ns];
            b.extend(f.iter().map(|v| v.to_bits()));
            b
        },
    );
}

#[test]
fn structured_roundtrip() {
    bolero::check!()
        .with_type::<Fields>()
        .with_iterations(ITERATIONS)
        .with_test_time(TEST_TIME)
        .for_each(check_fields);
}

/// The structured target's invariant holds for the values that matter most, whatever the
/// random inputs happen to cover: NaN with payloads and sign, infinities, −0, subnormals.
#[test]
fn special_floats_roundtrip_bit_for_bit() {
    let special = [
        f64::NAN.to_bits(),
        f64::NAN.to_bits() | 0x8000_0000_0000_0001,
        0x7ff0_0000_0000_0001, // signalling NaN
        f64::INFINITY.to_bits(),
        f64::NEG_INFINITY.to_bits(),
        (-0.0f64).to_bits(),
        1,
        f64::MAX.to_bits(),
        f64::MIN_POSITIVE.to_bits() - 1,
    ];
    for (i, &s) in special.iter().enumerate() {
        let mut fb = [s; 14];
        fb[i % 14] = special[(i + 1) % special.len()];
        check_fields(&([u64::MAX; 16], fb, [u32::MAX, 0], [255, 254, 253]));
    }
}
