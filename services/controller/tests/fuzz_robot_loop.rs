//! Fuzz target of the controller's input handling: a [`RobotLoop`] fed an arbitrary sequence of
//! events (bolero, stable Rust).
//!
//! The input bytes are a little event program (format at [`Events`]): sensor and reference
//! payloads that are either raw bytes or *near-valid* messages built from arbitrary fields
//! (sequence numbers forward, repeated, backwards or arbitrary; clocks stepping, standing,
//! jumping; plausible or arbitrary-bit floats; any validity mask; one corrupted byte), so the
//! fuzzer gets past the decoder into validation, sequencing, the reference track and the
//! control law; watchdog ticks at wall-time offsets; a shutdown. After every event:
//!
//! - no panic;
//! - every torque payload decodes as a `TorqueCommand`, passes `Limits::default().check_command`,
//!   has |τ| ≤ `controller.torque_limit` and finite floats; an `Answer` to a sensor payload
//!   carries that sample's `seq` and `t_ns`; slip and status payloads decode (and the slip
//!   estimate passes `check_slip_estimate`);
//! - accounting: `sensor_accepted + reference_accepted + sensor_duplicate + rejected_total()`
//!   equals the sensor payloads delivered before the shutdown plus every reference payload
//!   (after shutdown `on_sensor` counts nothing by design; `on_reference` still counts).
//!
//! Under `cargo test` bolero replays `tests/__fuzz__/robot_events/corpus/` (seed programs that
//! [`seeds`] builds: steady tracking, the golden vectors as raw payloads, a watchdog trip and
//! restart, duplicates and stale sequences) and then random programs, bounded by
//! [`ITERATIONS`] and [`TEST_TIME`] (`BOLERO_RANDOM_ITERATIONS` / `BOLERO_RANDOM_TEST_TIME_MS`
//! override them). Coverage-guided: `cargo bolero test -p wmr-controller --test
//! fuzz_robot_loop robot_events` (docs/ci.md, "Fuzzing"). `WMR_WRITE_FUZZ_CORPUS=1` rewrites
//! the seed files.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};
use std::time::{Duration, Instant};

use wmr_controller::base::wire::{Encoded, WireLoop};
use wmr_controller::config::ServiceConfig;
use wmr_protocol::validate::check_slip_estimate;
use wmr_protocol::*;

/// Random programs per default `cargo test` run.
const ITERATIONS: usize = 400_000;
/// Time cap of the random part in a default `cargo test` run.
const TEST_TIME: Duration = Duration::from_secs(8);
/// Events run per program at most.
const MAX_EVENTS: usize = 256;

fn config() -> ServiceConfig {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/default.toml");
    ServiceConfig::from_toml_str(&std::fs::read_to_string(file).unwrap()).unwrap()
}

/// Reads the program's bytes in order; past the end every read is 0 and [`Events::done`].
struct Events<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Events<'_> {
    fn done(&self) -> bool {
        self.at >= self.bytes.len()
    }
    fn u8(&mut self) -> u8 {
        let b = self.bytes.get(self.at).copied().unwrap_or(0);
        self.at += 1;
        b
    }
    fn take<const N: usize>(&mut self) -> [u8; N] {
        std::array::from_fn(|_| self.u8())
    }
    fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.take())
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    /// A float: arbitrary bits, or a plausible value in ±`range` from an i16.
    fn f64(&mut self, raw: bool, range: f64) -> f64 {
        if raw {
            f64::from_bits(self.u64())
        } else {
            f64::from(self.u16() as i16) / 32768.0 * range
        }
    }
}

// Program format, one event after another:
//   op % 8 = 0, 1, 2  near-valid sensor sample: a byte; if it is ≥ 0xc0 (a quarter of random
//                     bytes), an anomaly byte c follows, else c = 0 (a clean sample). Then
//                     seq   c & 3: 0 last+1, 1 last (a repeat), 2 last − u8, 3 u64
//                     t_ns  (c >> 2) & 3: 0 +1 ms, 1 +u16 µs, 2 unchanged, 3 u64
//                     floats 9 × (c & 16 ? u64 bits : i16 plausible)
//                     valid (c & 32 ? u32 : ALL); c & 64: then u16 position, u8 xor into the bytes
//   op % 8 = 3, 4     near-valid reference: as above without `valid` (7 floats)
//   op % 8 = 5        watchdog tick, wall clock + u8 × 0.5 ms
//   op % 8 = 6        raw payload: u8 length L, L bytes; to sensors if op & 8, else reference
//   op % 8 = 7        shutdown if op = 0xff, else a tick 1 ms later
// Every sensor payload also advances the wall clock by 1 ms.
const OP_SENSOR: u8 = 0;
const OP_REFERENCE: u8 = 3;
const OP_TICK: u8 = 5;
const OP_RAW: u8 = 6;
const OP_SHUTDOWN: u8 = 0xff;
const ANOMALY: u8 = 0xc0;

/// Answers in mode `Tracking` with a non-zero torque seen in this run (so a target that
/// stopped reaching the control law fails).
static TRACKING_ANSWERS: AtomicUsize = AtomicUsize::new(0);
/// Programs run by the random target.
static PROGRAMS: AtomicUsize = AtomicUsize::new(0);

/// Checks every outgoing payload against the invariants of the module doc.
fn check_out(out: &Encoded, torque_limit: f64, answered: Option<(u64, u64)>) {
    if let Some(t) = &out.torque {
        let c: TorqueCommand = decode(t).expect("torque payload decodes");
        Limits::default()
            .check_command(&c)
            .unwrap_or_else(|e| panic!("{c:?}: {e}"));
        for tau in [c.tau_l, c.tau_r] {
            assert!(tau.is_finite() && tau.abs() <= torque_limit, "{c:?}");
        }
        if c.kind.is_answer() && c.mode == ControllerMode::Tracking && c.tau_l != 0.0 {
            TRACKING_ANSWERS.fetch_add(1, Relaxed);
        }
        if let (CommandKind::Answer, Some(sample)) = (c.kind, answered) {
            assert_eq!((c.seq, c.t_ns), sample, "an answer is to the sample sent");
        }
    }
    if let Some(s) = &out.slip {
        let e: SlipEstimate = decode(s).expect("slip payload decodes");
        check_slip_estimate(&e).unwrap_or_else(|err| panic!("{e:?}: {err}"));
        assert!(e.v_lat_hat.is_finite(), "{e:?}");
    }
    if let Some(s) = &out.status {
        decode::<ControllerStatus>(s).expect("status payload decodes");
    }
}

/// What a program did: sensor and reference payloads delivered, torque payloads returned, and
/// the mode the loop ended in.
type Ran = (u64, u64, u64, ControllerMode);

/// Runs one program.
fn run(program: &[u8], cfg: &ServiceConfig) -> Ran {
    let torque_limit = cfg.controller.torque_limit;
    let mut lp = WireLoop::new("r1", cfg).unwrap();
    let start = Instant::now();
    let mut wall = Duration::ZERO;
    let (mut seq, mut t_ns) = (0u64, 0u64);
    let (mut ref_seq, mut ref_t_ns) = (0u64, 0u64);
    let (mut sensors, mut references, mut torques) = (0u64, 0u64, 0u64);
    let mut stopped = false;
    let mut ev = Events {
        bytes: program,
        at: 0,
    };
    for _ in 0..MAX_EVENTS {
        if ev.done() {
            break;
        }
        let op = ev.u8();
        let (payload, to_sensors) = match op % 8 {
            0..=4 => {
                let sensor = op % 8 < OP_REFERENCE;
                let c = if ev.u8() >= ANOMALY { ev.u8() } else { 0 };
                let (s, t) = if sensor {
                    (&mut seq, &mut t_ns)
                } else {
                    (&mut ref_seq, &mut ref_t_ns)
                };
                *s = match c & 3 {
                    0 => s.wrapping_add(1),
                    1 => *s,
                    2 => s.wrapping_sub(u64::from(ev.u8())),
                    _ => ev.u64(),
                };
                *t = match (c >> 2) & 3 {
                    0 => t.wrapping_add(1_000_000),
                    1 => t.wrapping_add(u64::from(ev.u16()) * 1000),
                    2 => *t,
                    _ => ev.u64(),
                };
                let raw = c & 16 != 0;
                let mut bytes = if sensor {
                    encode(&SensorSample {
                        seq: *s,
                        t_ns: *t,
                        omega_l: ev.f64(raw, 60.0),
                        omega_r: ev.f64(raw, 60.0),
                        yaw_rate: ev.f64(raw, 4.0),
                        x: ev.f64(raw, 5.0),
                        y: ev.f64(raw, 5.0),
                        theta: ev.f64(raw, 7.0),
                        v: ev.f64(raw, 2.0),
                        tau_meas_l: ev.f64(raw, 4.0),
                        tau_meas_r: ev.f64(raw, 4.0),
                        valid: if c & 32 != 0 {
                            ev.u32()
                        } else {
                            sensor_valid::ALL
                        },
                    })
                } else {
                    encode(&ReferenceSample {
                        seq: *s,
                        t_ns: *t,
                        x_r: ev.f64(raw, 5.0),
                        y_r: ev.f64(raw, 5.0),
                        theta_r: ev.f64(raw, 7.0),
                        v_r: ev.f64(raw, 2.0),
                        w_r: ev.f64(raw, 4.0),
                        v_r_dot: ev.f64(raw, 5.0),
                        w_r_dot: ev.f64(raw, 10.0),
                    })
                };
                if c & 64 != 0 {
                    let at = usize::from(ev.u16()) % bytes.len();
                    bytes[at] ^= ev.u8();
                }
                (bytes, sensor)
            }
            OP_RAW => {
                let len = usize::from(ev.u8());
                let bytes = (0..len).map(|_| ev.u8()).collect();
                (bytes, op & 8 != 0)
            }
            _ => {
                if op == OP_SHUTDOWN {
                    check_out(&lp.on_shutdown(), torque_limit, None);
                    stopped = true;
                } else {
                    let half_ms = if op % 8 == OP_TICK { ev.u8() } else { 2 };
                    wall += Duration::from_micros(500 * u64::from(half_ms));
                    check_out(&lp.on_tick(start + wall), torque_limit, None);
                }
                continue;
            }
        };
        if to_sensors {
            wall += Duration::from_millis(1);
            let sample = decode::<SensorSample>(&payload)
                .ok()
                .map(|s| (s.seq, s.t_ns));
            let out = lp.on_sensor(&payload, start + wall);
            torques += out.torque.is_some() as u64;
            check_out(&out, torque_limit, sample);
            sensors += !stopped as u64;
        } else {
            lp.on_reference(&payload);
            references += 1;
        }
        let c = lp.counters();
        let counted = c.sensor_accepted + c.reference_accepted + c.sensor_duplicate;
        assert_eq!(
            counted + c.rejected_total(),
            sensors + references,
            "every payload counted once: {c:?}"
        );
    }
    (sensors, references, torques, lp.mode().0)
}

#[test]
fn robot_events() {
    let cfg = config();
    bolero::check!()
        .with_iterations(ITERATIONS)
        .with_test_time(TEST_TIME)
        .for_each(|program: &[u8]| {
            PROGRAMS.fetch_add(1, Relaxed);
            run(program, &cfg);
        });
    // Measured: 9537 tracking answers with torque in 400 000 programs (2.4 %); random, and the
    // run may end on its time cap first, so the bound is on the rate.
    let (tracking, programs) = (TRACKING_ANSWERS.load(Relaxed), PROGRAMS.load(Relaxed));
    println!("robot_events: {tracking} tracking answers with torque in {programs} programs");
    assert!(
        tracking as f64 > 0.015 * programs as f64,
        "{tracking} tracking answers in {programs} programs"
    );
}

/// Appends a near-valid sensor event to `p`: `pre` are the bytes its `ctrl` reads before
/// the floats (seq, t_ns), `post` those after them (valid mask, corruption); `ctrl` 0 is a
/// clean sample, any other value the anomaly byte.
fn sensor_event(p: &mut Vec<u8>, ctrl: u8, pre: &[u8], floats: [i16; 9], post: &[u8]) {
    p.push(OP_SENSOR);
    p.extend(if ctrl == 0 {
        vec![0]
    } else {
        vec![ANOMALY, ctrl]
    });
    p.extend(pre);
    for f in floats {
        p.extend(f.to_le_bytes());
    }
    p.extend(post);
}

/// Appends a near-valid reference event to `p` (as [`sensor_event`]).
fn reference_event(p: &mut Vec<u8>, ctrl: u8, pre: &[u8], floats: [i16; 7]) {
    p.push(OP_REFERENCE);
    p.extend(if ctrl == 0 {
        vec![0]
    } else {
        vec![ANOMALY, ctrl]
    });
    p.extend(pre);
    for f in floats {
        p.extend(f.to_le_bytes());
    }
}

/// A robot on a straight line at 0.5 m/s: sensor floats as i16 of their plausible ranges.
const STEADY: [i16; 9] = [4369, 4369, 0, 0, 0, 0, 8192, 0, 0];
const STEADY_REF: [i16; 7] = [0, 0, 0, 8192, 0, 0, 0];

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/__fuzz__/robot_events/corpus")
}

/// The seed programs of the corpus.
fn seeds() -> Vec<(&'static str, Vec<u8>)> {
    let golden = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../protocol/tests/golden");
    let raw = |p: &mut Vec<u8>, to_sensors: bool, file: &str| {
        let b = std::fs::read(golden.join(file)).unwrap();
        p.extend([OP_RAW | if to_sensors { 8 } else { 0 }, b.len() as u8]);
        p.extend(b);
    };
    let mut steady = vec![];
    for _ in 0..40 {
        reference_event(&mut steady, 0, &[], STEADY_REF);
    }
    for _ in 0..40 {
        sensor_event(&mut steady, 0, &[], STEADY, &[]);
    }
    let mut golden_raw = vec![];
    for f in ["reference_sample.bin", "reference_sample.bin"] {
        raw(&mut golden_raw, false, f);
    }
    for f in [
        "sensor_sample.bin",
        "sensor_sample.bin",
        "sensor_sample_partial.bin",
        "sensor_sample_measured_torque.bin",
        "invalid_truncated.bin",
        "invalid_bad_magic.bin",
        "invalid_reserved_flags.bin",
        "torque_command.bin",
    ] {
        raw(&mut golden_raw, true, f);
    }
    // Steady, then silence past the watchdog (20 ms), a restarted base and planner (seq back
    // by 39, t_ns 0), a sample, a tick, the shutdown, and input after it.
    let mut watchdog = steady.clone();
    watchdog.extend([OP_TICK, 40]);
    reference_event(
        &mut watchdog,
        2 | 3 << 2,
        &[39, 0, 0, 0, 0, 0, 0, 0, 0],
        STEADY_REF,
    );
    sensor_event(
        &mut watchdog,
        2 | 3 << 2,
        &[39, 0, 0, 0, 0, 0, 0, 0, 0],
        STEADY,
        &[],
    );
    sensor_event(&mut watchdog, 0, &[], STEADY, &[]);
    watchdog.extend([OP_TICK, 1, OP_SHUTDOWN]);
    sensor_event(&mut watchdog, 0, &[], STEADY, &[]);
    reference_event(&mut watchdog, 0, &[], STEADY_REF);
    // 40 references and 24 samples, then: a repeat (same seq and t_ns), the same seq at
    // another time (refused), a seq 3 back (refused), arbitrary-bit floats (zeros), a clock
    // jump (+65.535 ms), reserved mask bits with a corrupted byte.
    let mut duplicates = steady[..40 * 16 + 24 * 20].to_vec();
    sensor_event(&mut duplicates, 1 | 2 << 2, &[], STEADY, &[]);
    sensor_event(&mut duplicates, 1, &[], STEADY, &[]);
    sensor_event(&mut duplicates, 2, &[3], STEADY, &[]);
    duplicates.extend([OP_SENSOR, ANOMALY, 16]);
    duplicates.extend([0; 9 * 8]);
    sensor_event(&mut duplicates, 1 << 2, &[0xff, 0xff], STEADY, &[]);
    sensor_event(
        &mut duplicates,
        32 | 64,
        &[],
        STEADY,
        &[0xff, 0xff, 0xff, 0xff, 9, 0, 0x40],
    );
    vec![
        ("steady", steady),
        ("golden_raw", golden_raw),
        ("watchdog_restart_shutdown", watchdog),
        ("duplicates_and_stale", duplicates),
    ]
}

#[test]
fn corpus_seeds_are_current_and_exercise_the_loop() {
    let dir = corpus_dir();
    let cfg = config();
    if std::env::var_os("WMR_WRITE_FUZZ_CORPUS").is_some() {
        std::fs::create_dir_all(&dir).unwrap();
        for (name, p) in seeds() {
            std::fs::write(dir.join(format!("{name}.bin")), p).unwrap();
        }
    }
    for (name, p) in seeds() {
        let file = std::fs::read(dir.join(format!("{name}.bin"))).unwrap();
        assert_eq!(file, p, "{name}: rewrite with WMR_WRITE_FUZZ_CORPUS=1");
        let (sensors, references, torques, mode) = run(&p, &cfg);
        println!("{name}: {sensors} sensor, {references} reference payloads, {torques} torques, ends {mode:?}");
        assert!(sensors > 0 && torques > 0, "{name}");
        if name == "steady" {
            assert_eq!(
                mode,
                ControllerMode::Tracking,
                "the seed reaches the control law"
            );
        }
    }
}
