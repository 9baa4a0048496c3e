//! `wmr-eval`: run scenarios closed loop in one process and print the metrics.
//!
//! `wmr-eval --scenario FILE --controller NAME --json` prints one JSON object as the last line;
//! `--compare` runs every controller and prints a table; `--csv FILE` writes the time series;
//! `--set 'fwnn.rules = 3'` merges a TOML fragment into the controller overrides;
//! `--output torque|velocity|open-loop` drives the base as given (controller mode and plant
//! base kind together; `--output all` runs the three, the comparison of `docs/control.md`).
//!
//! Campaigns (`wmr_loop::sweep`): `wmr-eval --sweep FILE [--shard i/N] [--out rows.csv]
//! [--jobs N]` runs a grid / Monte-Carlo sweep on all cores and prints the summary per
//! controller; `wmr-eval --merge a.csv b.csv ... [--out all.csv]` combines the shards' rows
//! and prints the summary of the whole sweep.

use clap::Parser;
use std::path::PathBuf;
use wmr_control::ControllerKind;
use wmr_loop::report::table;
use wmr_loop::sweep::{
    read_csv, render, run_sweep, summarise, write_csv, RunRow, Shard, SweepSpec,
};
use wmr_loop::{run_closed_loop, Output, Scenario};

#[derive(Parser, Debug)]
#[command(
    name = "wmr-eval",
    about = "Closed-loop evaluation of the wmr-slip controllers"
)]
struct Args {
    /// Scenario TOML file(s).
    #[arg(long, num_args = 1.., required_unless_present_any = ["sweep", "merge"])]
    scenario: Vec<PathBuf>,
    /// Run the sweep of this file (grid and Monte-Carlo draws of one scenario).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["scenario", "merge"])]
    sweep: Option<PathBuf>,
    /// With --sweep: run only shard i of N (the runs whose index is i modulo N).
    #[arg(long, value_name = "i/N", requires = "sweep")]
    shard: Option<String>,
    /// With --sweep: threads (default: all cores).
    #[arg(long, default_value_t = 0, requires = "sweep")]
    jobs: usize,
    /// Combine the CSV rows of these sweep shards and print the summary of the whole.
    #[arg(long, value_name = "CSV", num_args = 1.., conflicts_with = "scenario")]
    merge: Vec<PathBuf>,
    /// With --sweep or --merge: write the rows (one per run) to this CSV file.
    #[arg(long, value_name = "CSV")]
    out: Option<PathBuf>,
    /// Controller: fwnn-smo, fwnn, asmc or asmc-smo.
    #[arg(long, default_value = "fwnn-smo")]
    controller: String,
    /// Print the summary as one JSON object (last line of stdout).
    #[arg(long)]
    json: bool,
    /// Run every controller and print a table.
    #[arg(long)]
    compare: bool,
    /// Write the time series of the (single) run to this CSV file.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Controller override as a TOML fragment, e.g. 'fwnn.rules = 3' (repeatable).
    #[arg(long = "set")]
    set: Vec<String>,
    /// How the base is driven: torque, velocity (slip-compensated wheel speeds to a base with
    /// its own wheel-speed loop) or open-loop (diff_drive_controller); repeatable. Default:
    /// as the scenario says.
    #[arg(long, value_enum)]
    output: Vec<Output>,
}

/// `--sweep`: runs it, writes the rows, prints the summary.
fn sweep(args: &Args, file: &std::path::Path) -> Result<(), String> {
    let spec = SweepSpec::load(file)?;
    let shard = match &args.shard {
        Some(s) => Shard::parse(s)?,
        None => Shard::ALL,
    };
    eprintln!(
        "sweep {}: {} parameter sets x {} controllers = {} runs (shard {}/{})",
        spec.name,
        spec.parameter_sets(),
        spec.controllers.len(),
        spec.runs(),
        shard.index,
        shard.count
    );
    let t0 = std::time::Instant::now();
    let rows = run_sweep(&spec, shard, args.jobs)?;
    eprintln!(
        "{} runs in {:.1} s ({:.1} runs/s)",
        rows.len(),
        t0.elapsed().as_secs_f64(),
        rows.len() as f64 / t0.elapsed().as_secs_f64()
    );
    finish(args, &spec.name, &spec.axes(), rows)
}

/// `--merge`: reads the shards' rows (same axes), drops none, refuses duplicates.
fn merge(args: &Args) -> Result<(), String> {
    let mut axes: Option<Vec<String>> = None;
    let mut rows = Vec::new();
    for f in &args.merge {
        let (a, r) = read_csv(f)?;
        match &axes {
            Some(x) if *x != a => {
                return Err(format!(
                    "{}: other parameters than the first file",
                    f.display()
                ))
            }
            _ => axes = Some(a),
        }
        rows.extend(r);
    }
    rows.sort_by_key(|r| r.run);
    if let Some(w) = rows.windows(2).find(|w| w[0].run == w[1].run) {
        return Err(format!("run {} is in more than one file", w[0].run));
    }
    finish(args, "merged", &axes.unwrap_or_default(), rows)
}

fn finish(args: &Args, name: &str, axes: &[String], rows: Vec<RunRow>) -> Result<(), String> {
    if let Some(out) = &args.out {
        write_csv(out, axes, &rows).map_err(|e| format!("{}: {e}", out.display()))?;
    }
    print!("{}", render(name, &summarise(&rows)));
    Ok(())
}

fn main() {
    let args = Args::parse();
    let campaign = match (&args.sweep, args.merge.is_empty()) {
        (Some(f), _) => Some(sweep(&args, f)),
        (None, false) => Some(merge(&args)),
        (None, true) => None,
    };
    if let Some(result) = campaign {
        if let Err(e) = result {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
        return;
    }
    let mut scenarios = Vec::new();
    for p in &args.scenario {
        let mut s = match Scenario::load(p) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("error: {e}");
                std::process::exit(2);
            }
        };
        for f in &args.set {
            s = match s.with_controller_overrides(f) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("error: --set {f:?}: {e}");
                    std::process::exit(2);
                }
            };
        }
        for &o in &args.output {
            match s.clone().with_output(o) {
                Ok(s) => scenarios.push(s),
                Err(e) => {
                    eprintln!("error: --output {}: {e}", o.name());
                    std::process::exit(2);
                }
            }
        }
        if args.output.is_empty() {
            scenarios.push(s);
        }
    }
    let kinds: Vec<ControllerKind> = if args.compare {
        ControllerKind::ALL.to_vec()
    } else {
        match args.controller.parse() {
            Ok(k) => vec![k],
            Err(e) => {
                eprintln!("error: {e}");
                std::process::exit(2);
            }
        }
    };
    let mut all = Vec::new();
    for s in &scenarios {
        for &k in &kinds {
            let (sum, eval) = run_closed_loop(s, k);
            if let Some(path) = &args.csv {
                if let Err(e) = eval.write_csv(path) {
                    eprintln!("error: writing {}: {e}", path.display());
                    std::process::exit(1);
                }
            }
            all.push(sum);
        }
    }
    if args.compare || !args.json {
        print!("{}", table(&all));
    }
    if args.json {
        if all.len() == 1 {
            println!(
                "{}",
                serde_json::to_string(&all[0]).expect("summary serialises")
            );
        } else {
            println!(
                "{}",
                serde_json::to_string(&all).expect("summary serialises")
            );
        }
    }
}
