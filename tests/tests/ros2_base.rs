//! A ROS 2 base drives the controller: `wmr-ros2-base`, a Python process written
//! from the ROS 2 message definitions and the paper's robot model alone
//! (`sim-plant/ros2-base/`), publishes `JointState`, `Imu`, `Odometry` and the reference twist
//! on `cmd_vel` as CDR encoded by rosbags, and runs its own simulated robot from the
//! `std_msgs/Float64MultiArray` effort commands it receives (decoded by rosbags), in lockstep;
//! the controller runs its `[ros2]` profile and no planner (the reference is `cmd_vel`,
//! integrated). Once on rmw_zenoh's keys (`0/joint_states/sensor_msgs::msg::dds_::JointState_/
//! RIHS01_…`, with rmw_zenoh's attachment), once on zenoh-bridge-ros2dds' keys (the topic as
//! the key), and once on Humble's rmw_zenoh keys (`TypeHashNotSupported` in place of the
//! hash). All on the paper's circle with its slip schedule:
//!
//! - the run tracks: max position error ≤ 1e-2 m (the required bound; measured ~4e-5 m);
//! - the status arrives as `diagnostic_msgs/DiagnosticArray`, level OK while tracking;
//! - every payload decodes on both sides (the base counts its decode failures; the
//!   controller's counters show every JointState as an accepted sample, none rejected);
//! - the odometry the controller publishes, corrected with its slip estimates, ends nearer the
//!   true pose than the base's own encoder-only odometry;
//! - on rmw_zenoh, the controller's node and its publishers and subscriptions are in the ROS
//!   graph (liveliness tokens `@ros2_lv/0/<zid>/…`, with the types' RIHS01 hashes).
//!
//! And once as a base that takes wheel *velocities* (`--interface velocity`: a ros2_control
//! `JointGroupVelocityController` over a motor driver with its own wheel-speed PI loop,
//! written in the Python base from the description of ours): the controller in output mode
//! `velocity` with `[ros2] command_interface = "velocity"` publishes slip-compensated wheel
//! speeds on `wheel_velocity_controller/commands`; the run tracks as tightly.
//!
//! ```text
//! cargo test --release -p wmr-tests --test ros2_base -- --nocapture
//! ```

use std::process::{Command, Stdio};
use std::time::Duration;

use serde_json::Value;
use wmr_loop::procs::workspace_root;
use wmr_loop::Output;
use wmr_tests::*;

const SCENARIO: &str = "paper-circle-slip";
const KIND: &str = "fwnn-smo";
/// Simulated seconds: both wheels' slip (right from 4 s, left from 6 s) is on from 6 s.
const RUN_S: f64 = 10.0;

/// What the base takes: wheel efforts or wheel velocities.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Interface {
    Effort,
    Velocity,
}

impl Interface {
    fn name(self) -> &'static str {
        match self {
            Interface::Effort => "effort",
            Interface::Velocity => "velocity",
        }
    }

    fn command_topic(self) -> &'static str {
        match self {
            Interface::Effort => "wheel_effort_controller/commands",
            Interface::Velocity => "wheel_velocity_controller/commands",
        }
    }
}

fn run(key_format: &str, interface: Interface) -> Value {
    let dir = scratch_dir(&format!("ros2-{key_format}-{}", interface.name()));
    let sc = Scenario::load(&scenario(SCENARIO)).expect("scenario");
    let sc = match interface {
        Interface::Effort => sc,
        Interface::Velocity => sc.with_output(Output::Velocity).expect("velocity output"),
    };
    // A lockstep base is not a real-time one: its samples' arrival times say nothing of a
    // backlog (max_sample_age_s off), and it may pause longer than 5 ms (a 100-period
    // watchdog). A `Float64MultiArray` carries no stamp, so a watchdog stop that comes while
    // the base waits would be taken for the answer; the real-time defaults are for a base
    // that steps on its own clock.
    let config = service_config(
        &dir,
        &sc,
        KIND,
        "robots = [\"r1\"]\nmax_sample_age_s = 0.0\nwatchdog_periods = 100",
    );
    let mut text = std::fs::read_to_string(&config).expect("config");
    text.push_str(&format!(
        "\n[ros2]\nenabled = true\nrobot = \"r1\"\nkey_format = \"{key_format}\"\n\
         command_interface = \"{}\"\ncommand_topic = \"{}\"\n",
        interface.name(),
        interface.command_topic()
    ));
    std::fs::write(&config, text).expect("write config");
    let endpoint = free_endpoint();
    let controller = start_controller(&endpoint, &["--config", config.to_str().unwrap()], "warn");
    let rec = WireRecorder::connect(&endpoint, "r1");
    assert!(
        rec.wait_alive(&wmr_protocol::keys::controllers_alive("r1"), UP),
        "controller up"
    );
    // rmw_zenoh's graph: the controller's node, publishers and subscriptions are there for
    // `ros2 node list` / `ros2 topic info` (none for the bridge: it makes its own entities).
    let graph = rec.alive_keys("@ros2_lv/0/**");
    if key_format.starts_with("rmw_zenoh") {
        let hash = if key_format == "rmw_zenoh_humble" {
            "TypeHashNotSupported"
        } else {
            "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
        };
        assert_eq!(
            graph.len(),
            8,
            "node + 3 publishers + 4 subscriptions: {graph:?}"
        );
        let has = |needle: &str| graph.iter().any(|k| k.contains(needle));
        assert!(has("/NN/%/%/wmr_controller"), "{graph:?}");
        let joint_states = format!(
            "/MS/%/%/wmr_controller/%joint_states/sensor_msgs::msg::dds_::JointState_/{hash}/"
        );
        assert!(has(&joint_states), "{joint_states} in {graph:?}");
        let command = format!(
            "/MP/%/%/wmr_controller/%{}/std_msgs::msg::dds_::Float64MultiArray_/",
            interface.command_topic().replace('/', "%")
        );
        assert!(has(&command), "{command} in {graph:?}");
    } else {
        assert!(graph.is_empty(), "{graph:?}");
    }
    let python = workspace_root().join(".venv/bin/python");
    assert!(
        python.exists(),
        "{} missing: run dashboards/install.sh (it installs sim-plant/ros2-base)",
        python.display()
    );
    let dur = RUN_S.to_string();
    let base = Proc::spawn(
        "wmr-ros2-base",
        Command::new(python)
            .args(["-m", "wmr_ros2_base", "--scenario"])
            .arg(scenario(SCENARIO))
            .args([
                "--zenoh-connect",
                &endpoint,
                "--key-format",
                key_format,
                "--duration-s",
                &dur,
                "--interface",
                interface.name(),
                "--json",
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit()),
    );
    let (status, stdout) = base.output(Duration::from_secs(300));
    print!("{stdout}");
    assert!(
        status.is_some_and(|s| s.success()),
        "wmr-ros2-base failed ({status:?}): {stdout}"
    );
    let summary: Value =
        serde_json::from_str(stdout.lines().last().expect("a line")).expect("base JSON");
    let reply = rec.query_config("r1").expect("config reply");
    let st = controller.stop(UP);
    assert!(st.is_some_and(|s| s.success()), "controller exit {st:?}");
    let _ = std::fs::remove_dir_all(&dir);
    let mut summary = summary;
    summary["controller_counters"] = reply["counters"].clone();
    summary
}

fn check(key_format: &str, interface: Interface) -> Value {
    let s = run(key_format, interface);
    let steps = num(&s, "steps");
    assert_eq!(steps, RUN_S * 1000.0);
    assert_eq!(
        num(&s, "decode_errors"),
        0.0,
        "{key_format}: undecodable payloads"
    );
    assert!(
        num(&s, "commands") >= steps,
        "{key_format}: a command per step"
    );
    assert!(num(&s, "slip") > 0.0 && num(&s, "corrected_odom") > 0.0);
    // The status as diagnostics, at the status rate (every 20 samples): OK (tracking) once
    // the loop runs.
    let ok = s["diagnostic_levels"]["0"].as_f64().unwrap_or(0.0);
    assert!(
        ok >= steps / 20.0 * 0.9,
        "{key_format}: diagnostics levels {}",
        s["diagnostic_levels"]
    );
    let err = num(&s, "max_position_error_m");
    assert!(
        err <= 1e-2,
        "{key_format}: max position error {err} m > 1e-2 m"
    );
    let c = &s["controller_counters"];
    assert_eq!(
        num(c, "sensor_accepted"),
        steps,
        "{key_format}: every JointState a sample: {c}"
    );
    assert_eq!(
        num(c, "reference_accepted"),
        steps,
        "{key_format}: a reference per step from cmd_vel: {c}"
    );
    for k in [
        "truncated",
        "oversize",
        "bad_magic",
        "bad_version",
        "wrong_kind",
        "malformed",
        "non_finite",
        "out_of_range",
        "reserved_bits",
        "stale_sequence",
    ] {
        assert_eq!(num(c, k), 0.0, "{key_format}: {k}: {c}");
    }
    let (corrected, raw) = (
        num(&s, "corrected_odometry_error_m"),
        num(&s, "encoder_odometry_error_m"),
    );
    assert!(
        corrected < raw,
        "{key_format}: slip-corrected odometry {corrected} m vs encoder-only {raw} m"
    );
    println!(
        "ros2 {} base over {key_format}: max position error {err:.2e} m, {:.0} steps/s, {} retransmits; odometry drift corrected {corrected:.3} m vs encoder-only {raw:.3} m; max |command| {:.2}",
        interface.name(),
        num(&s, "steps_per_s"),
        num(&s, "retransmits"),
        num(&s, "max_abs_wheel_speed_command"),
    );
    s
}

#[test]
fn a_ros2_base_on_rmw_zenoh_keys_tracks_the_circle_with_slip() {
    check("rmw_zenoh", Interface::Effort);
}

/// Humble's rmw_zenoh: `TypeHashNotSupported` in place of the hash, in keys and tokens.
#[test]
fn a_ros2_base_on_humble_rmw_zenoh_keys_tracks_the_circle_with_slip() {
    check("rmw_zenoh_humble", Interface::Effort);
}

#[test]
fn a_ros2_base_on_zenoh_bridge_ros2dds_keys_tracks_the_circle_with_slip() {
    check("bridge", Interface::Effort);
}

#[test]
fn a_ros2_velocity_base_tracks_the_circle_with_slip_from_compensated_wheel_speeds() {
    let s = check("rmw_zenoh", Interface::Velocity);
    // Wheel speeds, not torques: the left wheel under 30 % slip is asked for about
    // 17/(1 − 0.3) = 24.3 rad/s, far from any torque; the base's loop stays within its limit.
    // Measured 1.59e-5 m, as the project's own velocity base (tests/tests/velocity_mode.rs).
    let err = num(&s, "max_position_error_m");
    assert!(err < 5e-5, "velocity base: max position error {err} m");
    let cmd = num(&s, "max_abs_wheel_speed_command");
    assert!((20.0..40.0).contains(&cmd), "max |ω_d| {cmd} rad/s");
    assert!(num(&s, "max_abs_torque") <= 3.0 + 1e-9);
}
