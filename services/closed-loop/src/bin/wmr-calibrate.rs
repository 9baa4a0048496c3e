//! `wmr-calibrate`: effective wheel radii (encoder scales) and the ground-speed bias from a
//! short drive, written as a TOML fragment for the controller service's config.
//!
//! ```text
//! wmr-calibrate --scenario FILE [--out FILE] [--set 'k = v' ...]      (simulated plant)
//! wmr-calibrate --robot ID [--zenoh-connect EP ...] [--out FILE]     (a robot, live)
//!     [--v 0.3] [--w 0.5] [--window-s 0.2] [--nominal-half-track]
//! ```
//! Runs the calibration drive (`wmr_loop::calibrate`: 2 s straight at 0.3 m/s, arcs left and
//! right at ±0.5 rad/s, 9 s) and fits s_l, s_r and the bias (`wmr_control::calibration`):
//! with `--scenario`, closed loop in one process on the scenario's `[plant]` with its
//! fwnn-smo controller; with `--robot`, on a robot whose controller service is running: the
//! tool publishes the drive as `wmr-planner` would (stop any planner for that robot first)
//! and listens to `wmr/<robot>/sensors`. It prints the estimate with its standard errors and
//! writes
//! ```text
//! # written by wmr-calibrate <date> (<args>), <N> samples, ...
//! [controller]
//! encoder_scale = [s_l, s_r]
//! [controller.estimator]
//! ground_speed_bias = <m/s>
//! ```
//! to `--out` (or stdout); with `--merge-into CONFIG`, CONFIG with those keys set instead (a
//! fragment cannot be appended to a file that has a `[controller]` table). The drive must not
//! slip (dry floor, gentle speeds): see `docs/calibration.md`. Exit code 0 on success, 1 if
//! the drive was refused or failed, 2 on bad arguments.

// Units are written in brackets in doc comments ([m], [rad/s]); they are not intra-doc links.
#![allow(rustdoc::broken_intra_doc_links)]

use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;
use wmr_loop::calibrate::{
    calibration_config, merge_into, run_drive, run_live, CalibrationDrive, DriveRun, LiveOptions,
};
use wmr_loop::Scenario;

#[derive(Parser, Debug)]
#[command(
    name = "wmr-calibrate",
    version,
    about = "Estimate the encoder scales (effective wheel radii) and the ground-speed bias from a short drive"
)]
struct Args {
    /// Scenario TOML file: the drive runs on its simulated `[plant]`.
    #[arg(long, value_name = "FILE", required_unless_present = "robot")]
    scenario: Option<PathBuf>,
    /// Robot id: drive this robot live over Zenoh (its controller service must be running).
    #[arg(long, value_name = "ID", conflicts_with_all = ["scenario", "set"])]
    robot: Option<String>,
    /// Write the TOML fragment here (default: stdout, after the summary).
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Write this config (the controller service's, or a scenario) with the two keys set,
    /// instead of the fragment alone (the fragment cannot be appended to a file that has a
    /// `[controller]` table; the config's comments are not kept).
    #[arg(long, value_name = "CONFIG")]
    merge_into: Option<PathBuf>,
    /// With --scenario: controller override as a TOML fragment (repeatable).
    #[arg(long = "set", value_name = "TOML")]
    set: Vec<String>,
    /// Cruise speed of the drive [m/s].
    #[arg(long, default_value_t = CalibrationDrive::default().v)]
    v: f64,
    /// Yaw rate of the drive's arcs [rad/s].
    #[arg(long, default_value_t = CalibrationDrive::default().w)]
    w: f64,
    /// Fit window [s].
    #[arg(long, default_value_t = 0.2)]
    window_s: f64,
    /// Keep the controller's half track b in the fit (do not fit b_eff).
    #[arg(long)]
    nominal_half_track: bool,
    /// With --robot: the base's sample period, the grid of the published references [s].
    #[arg(long, default_value_t = 1e-3)]
    period_s: f64,
    /// With --robot: give up when no sensor sample arrives for this long [s].
    #[arg(long, default_value_t = 5.0)]
    timeout_s: f64,
    #[command(flatten)]
    zenoh: wmr_link::ZenohArgs,
}

/// Today's date and time (UTC) as `YYYY-MM-DDTHH:MM:SSZ`.
fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let (days, sod) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Days since 1970-01-01 to a civil date (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        sod / 3600,
        sod / 60 % 60,
        sod % 60
    )
}

/// Run the drive of either mode; prints what it ran. Err: (message, exit code).
fn drive_run(
    args: &Args,
    drive: &CalibrationDrive,
) -> Result<(DriveRun, wmr_control::CalibrationConfig), (String, u8)> {
    let bad = |e: String| (e, 2u8);
    if let Some(robot) = &args.robot {
        let opts = LiveOptions {
            robot: robot.clone(),
            zenoh: args.zenoh.clone(),
            period_s: args.period_s,
            timeout_s: args.timeout_s,
            ..LiveOptions::default()
        };
        let mut cfg = wmr_control::CalibrationConfig {
            window_s: args.window_s,
            fit_half_track: !args.nominal_half_track,
            ..Default::default()
        };
        let refs = drive.references([0.0; 3], 10_000_000, 1000);
        let (lo, hi) = refs.iter().fold(([0.0f64; 2], [0.0f64; 2]), |(lo, hi), r| {
            (
                [lo[0].min(r.x_r), lo[1].min(r.y_r)],
                [hi[0].max(r.x_r), hi[1].max(r.y_r)],
            )
        });
        eprintln!(
            "wmr-calibrate: robot {robot} will drive {:.1} s at up to {} m/s, within x ∈ [{:.2}, {:.2}] m ahead, y ∈ [{:.2}, {:.2}] m left of where it stands: clear the area",
            drive.duration_s(),
            drive.v,
            lo[0],
            hi[0],
            lo[1],
            hi[1]
        );
        let live = run_live(&opts, drive, cfg).map_err(|e| (e, 1))?;
        cfg.r = live.nominal.r;
        cfg.b = live.nominal.b;
        println!(
            "wmr-calibrate: robot {robot} (controller r = {} m, b = {} m, encoder_scale applied now {:?}: replaced, not multiplied), drive {:.1} s at {} m/s, ±{} rad/s from robot time {:.3} s: {} samples, largest tracking error {:.3} m (at {:.2} s)",
            cfg.r,
            cfg.b,
            live.applied_scale.unwrap_or([1.0, 1.0]),
            drive.duration_s(),
            drive.v,
            drive.w,
            live.origin_ns as f64 * 1e-9,
            live.run.calibrator.samples(),
            live.run.max_position_error_m,
            live.run.max_position_error_at_s
        );
        return Ok((live.run, cfg));
    }
    let path = args
        .scenario
        .as_ref()
        .expect("clap requires --scenario or --robot");
    let mut s = Scenario::load(path).map_err(|e| bad(e.to_string()))?;
    for f in &args.set {
        s = s
            .with_controller_overrides(f)
            .map_err(|e| bad(format!("--set {f:?}: {e}")))?;
    }
    let mut cfg = calibration_config(&s);
    cfg.window_s = args.window_s;
    cfg.fit_half_track = !args.nominal_half_track;
    let run = run_drive(&s, drive, cfg).map_err(bad)?;
    println!(
        "wmr-calibrate: scenario {} (plant r = {} m, b = {} m; controller r = {} m, b = {} m), drive {:.1} s at {} m/s, ±{} rad/s: {} samples, largest tracking error {:.3} m (at {:.2} s)",
        s.name,
        s.plant.robot.r,
        s.plant.robot.b,
        cfg.r,
        cfg.b,
        drive.duration_s(),
        drive.v,
        drive.w,
        run.calibrator.samples(),
        run.max_position_error_m,
        run.max_position_error_at_s
    );
    Ok((run, cfg))
}

fn main() -> ExitCode {
    let args = Args::parse();
    if args.robot.is_some() {
        wmr_link::init_logging("warn");
    }
    let drive = CalibrationDrive {
        v: args.v,
        w: args.w,
        ..CalibrationDrive::default()
    };
    if let Err(e) = drive.validate() {
        eprintln!("wmr-calibrate: {e}");
        return ExitCode::from(2);
    }
    let (run, _) = match drive_run(&args, &drive) {
        Ok(r) => r,
        Err((e, code)) => {
            eprintln!("wmr-calibrate: {e}");
            return ExitCode::from(code);
        }
    };
    if run.failed {
        eprintln!(
            "wmr-calibrate: refused: the plant diverged or the controller faulted during the drive"
        );
        return ExitCode::FAILURE;
    }
    let cal = match run.calibrator.estimate() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("wmr-calibrate: refused: {e}");
            return ExitCode::FAILURE;
        }
    };
    println!("{cal}");
    let cmd: Vec<String> = std::env::args().skip(1).collect();
    let header = format!("written by wmr-calibrate {} ({})", utc_now(), cmd.join(" "));
    let mut fragment = cal.fragment(&header);
    if let Some(config) = &args.merge_into {
        let merged = std::fs::read_to_string(config)
            .map_err(|e| e.to_string())
            .and_then(|text| merge_into(&text, &cal));
        match merged {
            Ok(m) => {
                let comments: String = fragment
                    .lines()
                    .take_while(|l| l.starts_with('#'))
                    .fold(String::new(), |acc, l| acc + l + "\n");
                fragment = format!(
                    "{comments}# {} with encoder_scale and ground_speed_bias set (its comments not kept)\n{m}",
                    config.display()
                );
            }
            Err(e) => {
                eprintln!("wmr-calibrate: --merge-into {}: {e}", config.display());
                return ExitCode::from(2);
            }
        }
    }
    match &args.out {
        Some(out) => {
            if let Err(e) = std::fs::write(out, &fragment) {
                eprintln!("wmr-calibrate: writing {}: {e}", out.display());
                return ExitCode::FAILURE;
            }
            println!("wrote {}", out.display());
        }
        None => print!("\n{fragment}"),
    }
    ExitCode::SUCCESS
}
