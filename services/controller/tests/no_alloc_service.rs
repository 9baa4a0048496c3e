//! The service's path from a base's payload to every base's encoded answer allocates
//! nothing: a counting global allocator sees zero allocations over 9 000 steps (after 1 000 of
//! warm-up) through the wmr wire protocol alone, and through the ROS 2 profile beside it
//! (JointState, Imu, Odometry and TwistStamped in as CDR; the command array, slip, corrected
//! odometry and diagnostics out), with the status, the slip estimate and the command encoded
//! on every step they are due. The Zenoh put itself is the transport's and not counted here.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::time::{Duration, Instant};

use wmr_controller::base::wire::WireBase;
use wmr_controller::base::{Base, Served};
use wmr_controller::config::ServiceConfig;
use wmr_controller::robot::{InputKind, RobotLoop};
use wmr_controller::ros2::Ros2Base;
use wmr_protocol::{encode_into, sensor_valid, ControllerMode, ReferenceSample, SensorSample};
use wmr_ros2::msgs::{Header, Imu, JointState, Odometry, RosMessage, Time, TwistStamped};

struct Counting;
thread_local! {
    static COUNT: Cell<u64> = const { Cell::new(0) };
}
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(p, l, n) }
    }
}
#[global_allocator]
static A: Counting = Counting;

fn allocs() -> u64 {
    COUNT.with(|c| c.get())
}

const STEPS: u64 = 10_000;
const WARM_UP: u64 = 1_000;
/// 1 m/s straight ahead on the paper's robot (r = 0.05 m): 20 rad/s a wheel.
const V: f64 = 1.0;

fn config(ros2: bool) -> ServiceConfig {
    let mut c = ServiceConfig::default();
    c.ros2.enabled = ros2;
    c.validate().unwrap();
    c
}

/// What each base put, by base and output: (messages, bytes).
type Puts = Vec<Vec<(u64, u64)>>;

fn served(ros2: bool) -> (Served, Puts) {
    let c = config(ros2);
    let mut bases: Vec<Box<dyn Base>> = vec![Box::new(WireBase::new("r1", "me", false))];
    if ros2 {
        let r = &c.controller.robot;
        bases.push(Box::new(
            Ros2Base::new(&c.ros2, r.r, r.b, "0123456789abcdef".into(), [7; 16]).unwrap(),
        ));
    }
    let puts = bases
        .iter()
        .map(|b| vec![(0, 0); b.outputs().len()])
        .collect();
    let lp = RobotLoop::new("r1", &c).unwrap();
    (Served { lp, bases }, puts)
}

#[test]
fn ten_thousand_steps_through_the_wire_protocol_allocate_nothing() {
    let (mut s, mut puts) = served(false);
    let (mut sample, mut reference) = (Vec::with_capacity(256), Vec::with_capacity(256));
    let start = Instant::now();
    let mut warm = 0;
    for k in 0..STEPS {
        if k == WARM_UP {
            warm = allocs();
        }
        let t_ns = k * 1_000_000;
        let x = V * k as f64 * 1e-3;
        encode_into(
            &ReferenceSample {
                seq: k,
                t_ns,
                x_r: x,
                v_r: V,
                ..Default::default()
            },
            &mut reference,
        );
        encode_into(
            &SensorSample {
                seq: k,
                t_ns,
                omega_l: V / 0.05,
                omega_r: V / 0.05,
                x,
                v: V,
                valid: sensor_valid::ALL,
                ..Default::default()
            },
            &mut sample,
        );
        let now = start + Duration::from_millis(k);
        let mut put = |b: usize, o: usize, bytes: &[u8], _: Option<&[u8]>| {
            puts[b][o].0 += 1;
            puts[b][o].1 += bytes.len() as u64;
        };
        s.on_payload(0, 1, InputKind::Reference, &reference, now, &mut put);
        s.on_payload(0, 0, InputKind::Sensors, &sample, now, &mut put);
    }
    let during = allocs() - warm;
    assert_eq!(s.lp.mode().0, ControllerMode::Tracking);
    assert_eq!(s.lp.counters().sensor_accepted, STEPS);
    assert_eq!(puts[0][0].0, STEPS, "a command per step: {puts:?}");
    assert_eq!(puts[0][1].0, STEPS, "a slip estimate per step: {puts:?}");
    assert!(puts[0][2].0 >= STEPS / 20, "the status: {puts:?}");
    assert_eq!(
        during,
        0,
        "{during} allocations in {} steps",
        STEPS - WARM_UP
    );
}

fn header(t_ns: u64, frame: &str) -> Header {
    Header {
        stamp: Time::from_nanos(t_ns as i64).unwrap(),
        frame_id: frame.into(),
    }
}

#[test]
fn ten_thousand_steps_through_the_ros2_profile_allocate_nothing() {
    let (mut s, mut puts) = served(true);
    let mut js = JointState {
        header: header(0, "base_link"),
        name: vec!["left_wheel_joint".into(), "right_wheel_joint".into()],
        position: vec![0.0, 0.0],
        velocity: vec![V / 0.05, V / 0.05],
        effort: vec![0.0, 0.0],
    };
    let mut imu = Imu {
        header: header(0, "imu_link"),
        ..Default::default()
    };
    let mut odom = Odometry {
        header: header(0, "odom"),
        child_frame_id: "base_link".into(),
        ..Default::default()
    };
    let mut twist = TwistStamped {
        header: header(0, "base_link"),
        ..Default::default()
    };
    twist.twist.linear.x = V;
    let mut bufs: [Vec<u8>; 4] = std::array::from_fn(|_| Vec::with_capacity(1024));
    let start = Instant::now();
    let mut warm = 0;
    for k in 0..STEPS {
        if k == WARM_UP {
            warm = allocs();
        }
        let t_ns = k * 1_000_000;
        let stamp = Time::from_nanos(t_ns as i64).unwrap();
        imu.header.stamp = stamp;
        odom.header.stamp = stamp;
        odom.pose.pose.position.x = V * k as f64 * 1e-3;
        odom.twist.twist.linear.x = V;
        twist.header.stamp = stamp;
        js.header.stamp = stamp;
        imu.to_cdr_into(&mut bufs[0]);
        odom.to_cdr_into(&mut bufs[1]);
        twist.to_cdr_into(&mut bufs[2]);
        js.to_cdr_into(&mut bufs[3]);
        let now = start + Duration::from_millis(k);
        let mut put = |b: usize, o: usize, bytes: &[u8], _: Option<&[u8]>| {
            puts[b][o].0 += 1;
            puts[b][o].1 += bytes.len() as u64;
        };
        // The ROS 2 profile's inputs in the order a base publishes them; the JointState is
        // the step.
        for (input, kind) in [
            (0, InputKind::Sensors),
            (1, InputKind::Sensors),
            (2, InputKind::Reference),
            (3, InputKind::Sensors),
        ] {
            s.on_payload(1, input, kind, &bufs[input], now, &mut put);
        }
    }
    let during = allocs() - warm;
    let c = s.lp.counters();
    assert_eq!(c.rejected_total(), 0, "{c:?}");
    assert_eq!(c.sensor_accepted, STEPS);
    assert_eq!(s.lp.mode().0, ControllerMode::Tracking);
    for (o, what) in ["command", "slip", "odometry"].into_iter().enumerate() {
        assert_eq!(puts[1][o].0, STEPS, "a ROS 2 {what} per step: {puts:?}");
    }
    assert!(puts[1][3].0 >= STEPS / 20, "diagnostics: {puts:?}");
    assert_eq!(puts[0][0].0, STEPS, "and the wire command beside: {puts:?}");
    assert_eq!(
        during,
        0,
        "{during} allocations in {} steps",
        STEPS - WARM_UP
    );
}
