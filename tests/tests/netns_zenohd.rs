//! A deployment across machines, played by Linux network namespaces: the robot computer
//! (`wmr-ctl-<pid>`: a real `zenohd` with `deploy/zenoh/router.json5`, i.e. QUIC only, mutual
//! TLS 1.3 and the ACL, plus `wmr-controller` and `wmr-planner` as its clients over loopback
//! QUIC) and the base (`wmr-base-<pid>`: a lockstep `wmr-plant` for r1 connecting as a client
//! over a veth pair, 10.231.0.2 → 10.231.0.1, QUIC with the `base-r1` certificate). The test
//! process plays the dashboard laptop, on a second veth pair into the robot computer
//! (10.231.1.2 → 10.231.1.1), with the `dashboard` certificate: it waits on the liveliness
//! tokens and asks the controller's counters.
//!
//! The paper's circle with the paper's slip (20 000 steps) gives the torques of the
//! one-process `wmr-eval` bit for bit. Every process is guarded, and a guard deletes the
//! namespaces and the veth pairs even when an assertion fails. Needs root (`ip netns`).

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use wmr_tests::secure::*;
use wmr_tests::*;

const SCENARIO: &str = "paper-circle-slip";
const KIND: &str = "fwnn-smo";
/// The robot computer's address towards the base, the base's, and the robot computer's
/// towards the dashboard (all in the router certificate of `scripts/gen-certs.sh`).
const CTL_ADDR: &str = "10.231.0.1";
const BASE_ADDR: &str = "10.231.0.2";
const CTL_DASH_ADDR: &str = "10.231.1.1";
const DASH_ADDR: &str = "10.231.1.2";

fn ip(args: &[&str]) {
    let out = Command::new("ip")
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("run ip {args:?}: {e}"));
    assert!(
        out.status.success(),
        "ip {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Two namespaces, the veth pairs and the processes in them; dropping it kills the processes
/// and deletes the namespaces (which deletes the veth pairs).
struct Net {
    ctl: String,
    base: String,
    dash_veth: String,
    procs: Vec<Proc>,
}

impl Net {
    fn create() -> Net {
        let pid = std::process::id();
        let taken = Command::new("ip")
            .args(["-4", "-o", "addr", "show"])
            .output()
            .expect("ip addr");
        assert!(
            !String::from_utf8_lossy(&taken.stdout).contains("10.231.1."),
            "10.231.1.0/30 is already in use in this namespace (another run of this test?)"
        );
        let net = Net {
            ctl: format!("wmr-ctl-{pid}"),
            base: format!("wmr-base-{pid}"),
            dash_veth: format!("wmrd{pid}"),
            procs: vec![],
        };
        // The guard exists before anything is created: a failure below still cleans up.
        let (ctl, base) = (net.ctl.as_str(), net.base.as_str());
        let (vc, vb, ve) = (
            format!("wmrc{pid}"),
            format!("wmrb{pid}"),
            format!("wmre{pid}"),
        );
        ip(&["netns", "add", ctl]);
        ip(&["netns", "add", base]);
        for ns in [ctl, base] {
            ip(&["-n", ns, "link", "set", "lo", "up"]);
        }
        // Robot computer <-> base.
        ip(&["link", "add", &vc, "type", "veth", "peer", "name", &vb]);
        ip(&["link", "set", &vc, "netns", ctl]);
        ip(&["link", "set", &vb, "netns", base]);
        ip(&[
            "-n",
            ctl,
            "addr",
            "add",
            &format!("{CTL_ADDR}/30"),
            "dev",
            &vc,
        ]);
        ip(&[
            "-n",
            base,
            "addr",
            "add",
            &format!("{BASE_ADDR}/30"),
            "dev",
            &vb,
        ]);
        ip(&["-n", ctl, "link", "set", &vc, "up"]);
        ip(&["-n", base, "link", "set", &vb, "up"]);
        // Dashboard laptop (this process, the initial namespace) <-> robot computer.
        ip(&[
            "link",
            "add",
            &net.dash_veth,
            "type",
            "veth",
            "peer",
            "name",
            &ve,
        ]);
        ip(&["link", "set", &ve, "netns", ctl]);
        ip(&[
            "addr",
            "add",
            &format!("{DASH_ADDR}/30"),
            "dev",
            &net.dash_veth,
        ]);
        ip(&["link", "set", &net.dash_veth, "up"]);
        ip(&[
            "-n",
            ctl,
            "addr",
            "add",
            &format!("{CTL_DASH_ADDR}/30"),
            "dev",
            &ve,
        ]);
        ip(&["-n", ctl, "link", "set", &ve, "up"]);
        net
    }

    /// Starts `exe args` in namespace `ns` as a guarded child; stdout piped if `pipe`.
    fn spawn(&mut self, ns: &str, name: &str, exe: &Path, args: &[&str], pipe: bool) {
        let mut cmd = Command::new("ip");
        cmd.args(["netns", "exec", ns])
            .arg(exe)
            .args(args)
            .env("RUST_LOG", "warn")
            .stdout(if pipe { Stdio::piped() } else { Stdio::null() })
            .stderr(Stdio::inherit());
        self.procs.push(Proc::spawn(name, &mut cmd));
    }

    /// Takes the guarded child called `name` out of the guard.
    fn take(&mut self, name: &str) -> Proc {
        let i = self
            .procs
            .iter()
            .position(|p| p.name() == name)
            .unwrap_or_else(|| panic!("no process {name}"));
        self.procs.remove(i)
    }
}

impl Drop for Net {
    fn drop(&mut self) {
        self.procs.clear(); // kills and reaps what is still running
        for ns in [&self.ctl, &self.base] {
            let _ = Command::new("ip").args(["netns", "del", ns]).status();
        }
        // Normally gone with the namespace of its peer; make sure.
        let _ = Command::new("ip")
            .args(["link", "del", &self.dash_veth])
            .stderr(Stdio::null())
            .status();
    }
}

#[test]
fn controller_and_base_in_two_namespaces_over_tls_are_bit_identical_to_wmr_eval() {
    let t0 = Instant::now();
    let zenohd_bin = zenohd(); // fails at once, naming scripts/install-zenohd.sh, if none
    let dir = scratch_dir("netns-zenohd");
    let certs = gen_certs(&dir);
    let sc = Scenario::load(&scenario(SCENARIO)).expect("scenario");
    let service = service_config(&dir, &sc, KIND, "robots = [\"r1\"]");
    let router = deploy_config("router", &certs, &dir, "router", &[]);
    let ctl_cfg = deploy_config("controller", &certs, &dir, "controller", &[]);
    let planner_cfg = deploy_config("planner", &certs, &dir, "planner", &[]);
    let base_cfg = deploy_config("base-r1", &certs, &dir, "base-r1", &[]);
    let eval_csv = dir.join("eval.csv");
    let eval = run_eval(&scenario(SCENARIO), KIND, &eval_csv);

    let mut net = Net::create();
    let t_net = t0.elapsed();
    let (ctl, base) = (net.ctl.clone(), net.base.clone());
    let local = "quic/127.0.0.1:7447";
    let to_base = format!("quic/{CTL_ADDR}:7447");
    let to_dash = format!("quic/{CTL_DASH_ADDR}:7447");
    net.spawn(
        &ctl,
        "zenohd",
        &zenohd_bin,
        &[
            "-c",
            router.to_str().unwrap(),
            "-l",
            local,
            "-l",
            &to_base,
            "-l",
            &to_dash,
        ],
        false,
    );
    assert!(
        wait_serving(&certs, &to_dash, UP),
        "zenohd in {ctl} reachable from the dashboard side"
    );
    net.spawn(
        &ctl,
        "wmr-controller",
        &bin("wmr-controller"),
        &[
            "--config",
            service.to_str().unwrap(),
            "--zenoh-config",
            ctl_cfg.to_str().unwrap(),
            "--zenoh-connect",
            local,
        ],
        false,
    );
    let dash = open(client_config(
        &certs,
        Some("dashboard"),
        "ca.pem",
        &to_dash,
        5_000,
    ))
    .expect("dashboard session over the second veth");
    assert!(
        wait_alive(&dash, "wmr/r1/alive/controller/**", UP),
        "controller up in {ctl}"
    );
    let scenario_file = scenario(SCENARIO);
    net.spawn(
        &ctl,
        "wmr-planner",
        &bin("wmr-planner"),
        &[
            "--zenoh-config",
            planner_cfg.to_str().unwrap(),
            "--zenoh-connect",
            local,
            "--robot",
            "r1",
            "--scenario",
            scenario_file.to_str().unwrap(),
        ],
        false,
    );
    assert!(
        wait_alive(&dash, "wmr/r1/alive/planner", UP),
        "planner up in {ctl}"
    );
    let t_up = t0.elapsed();

    let trace = dir.join("plant-r1.csv");
    let t_run = Instant::now();
    net.spawn(
        &base,
        "wmr-plant",
        &bin("wmr-plant"),
        &[
            "--zenoh-config",
            base_cfg.to_str().unwrap(),
            "--zenoh-connect",
            &to_base,
            "--json",
            "--robot",
            "r1",
            "--clock",
            "lockstep",
            "--scenario",
            scenario_file.to_str().unwrap(),
            "--trace",
            trace.to_str().unwrap(),
        ],
        true,
    );
    let run = finish_plant(net.take("wmr-plant"), Duration::from_secs(240));
    let run_wall = t_run.elapsed();
    assert!(run.success(), "plant in {base} failed: {}", run.stdout);
    let summary = run.summary.clone().expect("plant JSON");

    let a = torque_bits(&eval_csv);
    let b = torque_bits(&trace);
    assert_eq!(a.len(), 20_000);
    assert_eq!(a.len(), b.len());
    assert_eq!(
        a.iter().zip(&b).position(|(x, y)| x != y),
        None,
        "torques across the namespaces differ from wmr-eval"
    );
    let counters = query_config(&dash, "r1", Duration::from_secs(5))
        .expect("config reply over the dashboard link")["counters"]
        .clone();
    assert_eq!(num(&counters, "sensor_accepted"), 20_000.0, "{counters}");
    assert_eq!(rejections(&counters), 0, "{counters}");
    eprintln!(
        "netns run: namespaces {:.2} s, all up {:.2} s, 20 000 lockstep steps in {:.2} s \
         ({:.0} steps/s, plant's own figure {}, round trip p50 {} µs), max |y_e| eval {}",
        t_net.as_secs_f64(),
        t_up.as_secs_f64(),
        run_wall.as_secs_f64(),
        20_000.0 / run_wall.as_secs_f64(),
        summary["loop"]["steps_per_s"],
        summary["loop"]["rtt"]["p50_us"],
        num(&eval, "max_abs.y_e"),
    );

    // SIGTERM to the controller, then the planner: both exit 0.
    let st = net.take("wmr-controller").stop(UP);
    assert!(st.is_some_and(|s| s.success()), "controller exit {st:?}");
    let st = net.take("wmr-planner").stop(UP);
    assert!(st.is_some_and(|s| s.success()), "planner exit {st:?}");
    drop(net);
    eprintln!(
        "netns_zenohd wall time: {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
