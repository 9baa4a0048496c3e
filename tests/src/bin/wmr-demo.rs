//! `wmr-demo`: the README's first command.
//!
//! Starts `wmr-controller` and `wmr-plant` as two processes over Zenoh on loopback (peer mode,
//! no router), runs `paper-circle-slip` in lockstep once per controller the paper compares
//! (fwnn-smo, fwnn, asmc), prints the result table, and stops every process cleanly. With
//! `--dashboard` it also starts the Rerun dashboard (`.venv/bin/wmr-dashboard`, installed by
//! `dashboards/install.sh`): a viewer window when there is a display, else a recording.
//!
//! Exit code 0 when every run completed without diverging and every process stopped cleanly.

use std::path::PathBuf;
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::Duration;

use clap::Parser;
use wmr_tests::{
    free_endpoint, num, run_plant, scenario, scratch_dir, service_config, ControllerProc,
};

#[derive(Debug, Parser)]
#[command(
    name = "wmr-demo",
    about = "wmr-slip demo: controller service + plant over Zenoh"
)]
struct Args {
    /// Scenario name in sim-plant/scenarios/.
    #[arg(long, default_value = "paper-circle-slip")]
    scenario: String,
    /// Controllers to compare.
    #[arg(long, value_delimiter = ',', default_value = "fwnn-smo,fwnn,asmc")]
    controllers: Vec<String>,
    /// Also start the Rerun dashboard.
    #[arg(long)]
    dashboard: bool,
    /// With --dashboard: record to this .rrd instead of opening a viewer.
    #[arg(long, value_name = "FILE")]
    save: Option<PathBuf>,
}

fn start_dashboard(endpoint: &str, save: Option<&PathBuf>) -> Result<Child, String> {
    let exe = wmr_tests::workspace_root().join(".venv/bin/wmr-dashboard");
    if !exe.exists() {
        return Err(format!(
            "{} not found: run dashboards/install.sh first",
            exe.display()
        ));
    }
    let mut cmd = Command::new(exe);
    cmd.args(["--robot", "r1", "--zenoh-connect", endpoint]);
    match save {
        Some(file) => cmd.arg("--save").arg(file),
        None if std::env::var_os("DISPLAY").is_some() => cmd.arg("--spawn"),
        None => cmd.arg("--save").arg("wmr-demo.rrd"),
    };
    cmd.stdout(Stdio::null())
        .spawn()
        .map_err(|e| format!("start wmr-dashboard: {e}"))
}

fn main() -> ExitCode {
    let args = Args::parse();
    let file = scenario(&args.scenario);
    if !file.exists() {
        eprintln!("wmr-demo: no scenario {}", file.display());
        return ExitCode::from(2);
    }
    let dir = scratch_dir("demo");
    let endpoint = free_endpoint();
    println!(
        "wmr-demo: {} over Zenoh on {endpoint} (controller service and plant as two processes, lockstep)\n",
        args.scenario
    );
    let mut rows = Vec::new();
    let mut ok = true;
    let mut dashboard = None;
    for (i, controller) in args.controllers.iter().enumerate() {
        let config = service_config(&dir, &file, controller, "robots = [\"r1\"]");
        // The end of each run trips the sensor watchdog by design; show only errors here.
        let ctrl = ControllerProc::start_with_log(
            &endpoint,
            &["--config", config.to_str().unwrap()],
            "error",
        );
        if i == 0 && args.dashboard {
            match start_dashboard(&endpoint, args.save.as_ref()) {
                Ok(child) => dashboard = Some(child),
                Err(e) => {
                    eprintln!("wmr-demo: {e}");
                    ok = false;
                }
            }
            std::thread::sleep(Duration::from_secs(2));
        }
        let run = run_plant(
            &endpoint,
            &["--scenario", file.to_str().unwrap()],
            Duration::from_secs(300),
        );
        let stopped = ctrl.stop();
        match (&run.summary, run.status.success()) {
            (Some(s), true) => rows.push(s.clone()),
            _ => {
                eprintln!(
                    "wmr-demo: plant run with {controller} failed ({:?})",
                    run.status
                );
                ok = false;
            }
        }
        if !stopped.success() {
            eprintln!("wmr-demo: wmr-controller exited with {stopped:?}");
            ok = false;
        }
    }
    if let Some(mut child) = dashboard {
        wmr_tests::signal(&child, "INT");
        let _ = wmr_tests::wait_timeout(&mut child, Duration::from_secs(20));
    }
    println!(
        "| controller | diverged | max|x_e| [m] | max|y_e| [m] | max|θ_e| [rad] | slip err l/r | peak τ [N·m] | chatter [N·m] | steps/s | rtt p50 [µs] | rtt p99 [µs] |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for s in &rows {
        let slip = if s["slip"].is_null() {
            "-".to_string()
        } else {
            format!(
                "{:.1e} / {:.1e}",
                num(s, "slip.max_err_l"),
                num(s, "slip.max_err_r")
            )
        };
        println!(
            "| {} | {} | {:.2e} | {:.2e} | {:.2e} | {} | {:.3} | {:.2e} | {:.0} | {:.0} | {:.0} |",
            s["controller"].as_str().unwrap_or("?"),
            s["diverged"],
            num(s, "max_abs.x_e"),
            num(s, "max_abs.y_e"),
            num(s, "max_abs.theta_e"),
            slip,
            num(s, "torque.peak"),
            num(s, "torque.chatter_rms"),
            num(s, "loop.steps_per_s"),
            num(s, "loop.rtt.p50_us"),
            num(s, "loop.rtt.p99_us"),
        );
        ok &= s["diverged"] == false;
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
