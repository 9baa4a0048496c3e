//! `wmr-demo`: the README's first command.
//!
//! Starts `wmr-controller`, `wmr-planner` and `wmr-plant` as three processes over Zenoh on
//! loopback (peer mode, no router), runs `paper-circle-slip` in lockstep once per controller
//! the paper compares (fwnn-smo, fwnn, asmc), judges each run from the plant's trace and the
//! slip estimates on the wire, prints the result table, and stops every process cleanly.
//! With `--dashboard` it also starts the Rerun dashboard (`.venv/bin/wmr-dashboard`, installed
//! by `dashboards/install.sh`): a viewer window when there is a display, else a recording
//! (`wmr-demo.rrd`, or `--save FILE`). Each run is its own entity subtree there,
//! `/r1/<controller>/…`, shown side by side (one column per controller): before each run the
//! demo writes `run <controller>` on the dashboard's stdin and waits for the dashboard's
//! `run <controller>` on its stdout, which it prints once every sample of the previous run is
//! logged, so no series holds samples of two runs.
//!
//! Exit code 0 when every run completed without diverging and every process stopped cleanly.

use std::io::{BufRead, BufReader, Write};
use std::path::PathBuf;
use std::process::{Command, ExitCode, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::time::Duration;

use clap::Parser;
use wmr_control::ControllerKind;
use wmr_loop::across::{run_across, PlantExe};
use wmr_loop::procs::{free_endpoint, scenario, scratch_dir, workspace_root, Proc};
use wmr_loop::remote::WireRecorder;
use wmr_loop::report::table;
use wmr_loop::Scenario;

#[derive(Debug, Parser)]
#[command(
    name = "wmr-demo",
    about = "wmr-slip demo: controller service + planner + plant over Zenoh"
)]
struct Args {
    /// Scenario name in sim-plant/scenarios/, or a path to a scenario file.
    #[arg(long, default_value = "paper-circle-slip")]
    scenario: String,
    /// The plant process: the project's simulator or the MuJoCo plant (needs
    /// dashboards/install.sh; slip-schedule scenarios are refused there).
    #[arg(long, value_enum, default_value = "sim")]
    plant: PlantExe,
    /// Controllers to compare.
    #[arg(long, value_delimiter = ',', default_value = "fwnn-smo,fwnn,asmc")]
    controllers: Vec<ControllerKind>,
    /// Also start the Rerun dashboard.
    #[arg(long)]
    dashboard: bool,
    /// With --dashboard: record to this .rrd instead of opening a viewer.
    #[arg(long, value_name = "FILE")]
    save: Option<PathBuf>,
}

/// The running dashboard and the lines of its stdout.
struct Dashboard {
    proc: Proc,
    lines: Receiver<String>,
    /// Where it records, if it does.
    save: Option<PathBuf>,
}

impl Dashboard {
    /// Starts `wmr-dashboard` for robot r1 with one named run per controller.
    fn start(
        endpoint: &str,
        save: Option<&PathBuf>,
        runs: &[ControllerKind],
    ) -> Result<Self, String> {
        let exe = workspace_root().join(".venv/bin/wmr-dashboard");
        if !exe.exists() {
            return Err(format!(
                "{} not found: run dashboards/install.sh first",
                exe.display()
            ));
        }
        let names: Vec<&str> = runs.iter().map(|k| k.name()).collect();
        let mut cmd = Command::new(exe);
        cmd.args(["--robot", "r1", "--zenoh-connect", endpoint])
            .args(["--runs", &names.join(","), "--runs-stdin"]);
        let save = match save {
            Some(file) => Some(file.clone()),
            None if std::env::var_os("DISPLAY").is_some() => None,
            None => Some(PathBuf::from("wmr-demo.rrd")),
        };
        match &save {
            Some(file) => cmd.arg("--save").arg(file),
            None => cmd.arg("--spawn"),
        };
        let mut proc = Proc::spawn(
            "wmr-dashboard",
            cmd.stdin(Stdio::piped()).stdout(Stdio::piped()),
        );
        let out = proc.child_mut().stdout.take().expect("piped stdout");
        let (tx, lines) = channel();
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Ok(Dashboard { proc, lines, save })
    }

    /// Tells the dashboard that run `name` starts and waits until it has switched to it.
    fn start_run(&mut self, name: &str) -> Result<(), String> {
        let stdin = self.proc.child_mut().stdin.as_mut().expect("piped stdin");
        writeln!(stdin, "run {name}")
            .and_then(|_| stdin.flush())
            .map_err(|e| format!("wmr-dashboard stdin: {e}"))?;
        let want = format!("run {name}");
        loop {
            match self.lines.recv_timeout(Duration::from_secs(30)) {
                Ok(line) if line == want => return Ok(()),
                Ok(_) => continue,
                Err(e) => return Err(format!("wmr-dashboard did not start run {name}: {e}")),
            }
        }
    }

    /// SIGINT, then waits for it to write its recording and exit; whether it exited cleanly,
    /// and where the recording is.
    fn finish(mut self) -> (bool, Option<PathBuf>) {
        self.proc.signal("INT");
        let ok = self
            .proc
            .wait(Duration::from_secs(30))
            .is_some_and(|s| s.success());
        (ok, self.save)
    }
}

fn main() -> ExitCode {
    let args = Args::parse();
    let file = if args.scenario.ends_with(".toml") {
        PathBuf::from(&args.scenario)
    } else {
        scenario(&args.scenario)
    };
    let sc = match Scenario::load(&file) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("wmr-demo: {}: {e}", file.display());
            return ExitCode::from(2);
        }
    };
    let dir = scratch_dir("demo");
    let endpoint = free_endpoint();
    println!(
        "wmr-demo: {} on plant {} over Zenoh on {endpoint} (controller service, planner and plant as three processes, lockstep)\n",
        sc.name,
        args.plant.name()
    );
    let recorder = WireRecorder::connect(&endpoint, "r1");
    let mut rows = Vec::new();
    let mut loops = Vec::new();
    let mut ok = true;
    let mut dashboard = None;
    if args.dashboard {
        match Dashboard::start(&endpoint, args.save.as_ref(), &args.controllers) {
            Ok(d) => dashboard = Some(d),
            Err(e) => {
                eprintln!("wmr-demo: {e}");
                ok = false;
            }
        }
    }
    for &kind in &args.controllers {
        if let Some(d) = dashboard.as_mut() {
            if let Err(e) = d.start_run(kind.name()) {
                eprintln!("wmr-demo: {e}");
                ok = false;
            }
        }
        match run_across(args.plant, &endpoint, &file, &sc, kind, &dir, &recorder) {
            Ok(run) => {
                ok &= !run.summary.diverged;
                rows.push(run.summary);
                loops.push((kind, run.loop_stats, run.wire));
            }
            Err(e) => {
                eprintln!("wmr-demo: run with {kind}: {e}");
                ok = false;
            }
        }
    }
    let finished = dashboard.map(Dashboard::finish);
    if matches!(finished, Some((false, _))) {
        eprintln!("wmr-demo: the dashboard did not exit cleanly");
        ok = false;
    }
    print!("{}", table(&rows));
    println!(
        "\n| controller | steps/s | rtt p50 [µs] | rtt p99 [µs] | refused | watchdog trips | traction-limited | max ref delay [s] |\n|---|---|---|---|---|---|---|---|"
    );
    for (kind, l, w) in &loops {
        println!(
            "| {kind} | {:.0} | {:.0} | {:.0} | {} | {} | {:.1} % | {:.3} |",
            l[0],
            l[1],
            l[2],
            w.refused,
            w.watchdog_trips,
            w.traction_limited * 100.0,
            w.max_ref_delay_s
        );
    }
    if let Some((_, Some(file))) = &finished {
        let f = file.display();
        println!(
            "\nwmr-demo: dashboard recording {f}, one column per controller (`.venv/bin/rerun {f}`; figures: `.venv/bin/wmr-dashboard figures {f} --eval-from {} --out figures/`)",
            sc.eval_from_s
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
    if ok && rows.len() == args.controllers.len() {
        println!(
            "\nwmr-demo: {} runs completed, every process stopped cleanly",
            rows.len()
        );
        ExitCode::SUCCESS
    } else {
        eprintln!("wmr-demo: FAILED");
        ExitCode::FAILURE
    }
}
