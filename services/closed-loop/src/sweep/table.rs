//! The rows of a sweep (one per run) as CSV, and the summary over them: per controller the
//! divergence count and p50 / p95 / max of each error. Numbers are written with Rust's
//! shortest round-trip formatting, so rows read back from the CSV files of several shards
//! are bit-identical to the rows of one unsharded run, and so are their summaries.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use crate::evaluate::EvalSummary;

/// The metrics of a run that the summary aggregates, in column order.
pub const METRICS: [&str; 7] = [
    "max_x_e_m",
    "max_y_e_m",
    "max_theta_e_rad",
    "rms_y_e_m",
    "max_cross_track_m",
    "max_slip_err",
    "torque_peak_nm",
];

/// One run of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRow {
    /// Run index in the whole sweep (`set * controllers + controller`).
    pub run: u64,
    /// Controller kind.
    pub controller: String,
    /// The varied parameters' values, in the sweep's axis order, as written in TOML.
    pub params: Vec<String>,
    /// Whether the run diverged.
    pub diverged: bool,
    /// [`METRICS`], in order.
    pub metrics: [f64; METRICS.len()],
    /// Wall time of the run [s] (not summarised: it depends on the machine).
    pub wall_s: f64,
}

impl RunRow {
    /// The row of one run.
    pub fn new(run: u64, params: Vec<String>, s: &EvalSummary) -> RunRow {
        let slip = s
            .slip
            .as_ref()
            .map_or(0.0, |sl| sl.max_err_l.max(sl.max_err_r));
        RunRow {
            run,
            controller: s.controller.clone(),
            params,
            diverged: s.diverged,
            metrics: [
                s.max_abs.x_e,
                s.max_abs.y_e,
                s.max_abs.theta_e,
                s.rms.y_e,
                s.traction.max_cross_track,
                slip,
                s.torque.peak,
            ],
            wall_s: s.wall_s,
        }
    }
}

/// The header line for `axes`.
pub fn header(axes: &[String]) -> String {
    let mut h = String::from("run,controller");
    for a in axes {
        h.push(',');
        h.push_str(a);
    }
    h.push_str(",diverged");
    for m in METRICS {
        h.push(',');
        h.push_str(m);
    }
    h.push_str(",wall_s");
    h
}

/// One CSV line (no newline).
pub fn line(r: &RunRow) -> String {
    let mut l = format!("{},{}", r.run, r.controller);
    for p in &r.params {
        let _ = write!(l, ",{p}");
    }
    let _ = write!(l, ",{}", r.diverged);
    for m in r.metrics {
        let _ = write!(l, ",{m}");
    }
    let _ = write!(l, ",{}", r.wall_s);
    l
}

/// Writes `rows` (with `axes`) to a CSV file.
pub fn write_csv(path: &Path, axes: &[String], rows: &[RunRow]) -> std::io::Result<()> {
    let mut text = header(axes);
    text.push('\n');
    for r in rows {
        text.push_str(&line(r));
        text.push('\n');
    }
    std::fs::write(path, text)
}

/// Reads a sweep CSV: its axes and rows. A malformed line is an error naming it.
pub fn read_csv(path: &Path) -> Result<(Vec<String>, Vec<RunRow>), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines();
    let head: Vec<&str> = lines
        .next()
        .ok_or_else(|| format!("{}: empty", path.display()))?
        .split(',')
        .collect();
    let fixed = 2 + 1 + METRICS.len() + 1;
    if head.len() < fixed || head[0] != "run" || head[1] != "controller" {
        return Err(format!("{}: not a sweep CSV (header)", path.display()));
    }
    let n_axes = head.len() - fixed;
    let axes: Vec<String> = head[2..2 + n_axes].iter().map(|s| s.to_string()).collect();
    let mut rows = Vec::new();
    for (i, l) in lines.enumerate() {
        let bad = |what: &str| format!("{} line {}: {what}", path.display(), i + 2);
        let f: Vec<&str> = l.split(',').collect();
        if f.len() != head.len() {
            return Err(bad("wrong number of fields"));
        }
        let num = |s: &str| s.parse::<f64>().map_err(|_| bad("not a number"));
        let mut metrics = [0.0; METRICS.len()];
        for (k, m) in metrics.iter_mut().enumerate() {
            *m = num(f[3 + n_axes + k])?;
        }
        rows.push(RunRow {
            run: f[0].parse().map_err(|_| bad("run index"))?,
            controller: f[1].to_string(),
            params: f[2..2 + n_axes].iter().map(|s| s.to_string()).collect(),
            diverged: f[2 + n_axes].parse().map_err(|_| bad("diverged"))?,
            metrics,
            wall_s: num(f[head.len() - 1])?,
        });
    }
    Ok((axes, rows))
}

/// p50 / p95 / max of one metric.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spread {
    /// Median (nearest rank).
    pub p50: f64,
    /// 95th percentile (nearest rank).
    pub p95: f64,
    /// Largest.
    pub max: f64,
}

/// One controller's line of the summary.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerSummary {
    /// Runs.
    pub runs: u64,
    /// Runs that diverged.
    pub diverged: u64,
    /// [`METRICS`], in order.
    pub metrics: Vec<Spread>,
}

/// Nearest-rank percentile `q` (0–1) of sorted values.
fn rank(sorted: &[f64], q: f64) -> f64 {
    let n = sorted.len();
    let k = ((q * n as f64).ceil() as usize).clamp(1, n);
    sorted[k - 1]
}

/// The summary by controller of `rows` (in any order: it sorts).
pub fn summarise(rows: &[RunRow]) -> BTreeMap<String, ControllerSummary> {
    let mut by: BTreeMap<String, Vec<&RunRow>> = BTreeMap::new();
    for r in rows {
        by.entry(r.controller.clone()).or_default().push(r);
    }
    by.into_iter()
        .map(|(c, rs)| {
            let metrics = (0..METRICS.len())
                .map(|k| {
                    let mut v: Vec<f64> = rs.iter().map(|r| r.metrics[k]).collect();
                    v.sort_by(f64::total_cmp);
                    Spread {
                        p50: rank(&v, 0.5),
                        p95: rank(&v, 0.95),
                        max: *v.last().expect("a controller has a row"),
                    }
                })
                .collect();
            let s = ControllerSummary {
                runs: rs.len() as u64,
                diverged: rs.iter().filter(|r| r.diverged).count() as u64,
                metrics,
            };
            (c, s)
        })
        .collect()
}

/// The summary as a Markdown table: one row per controller, p50 / p95 / max per metric.
pub fn render(name: &str, summary: &BTreeMap<String, ControllerSummary>) -> String {
    let mut out = format!("sweep {name}: p50 / p95 / max per controller\n\n");
    out.push_str("| controller | runs | diverged |");
    for m in METRICS {
        let _ = write!(out, " {m} |");
    }
    out.push_str("\n|---|---|---|");
    out.push_str(&"---|".repeat(METRICS.len()));
    out.push('\n');
    for (c, s) in summary {
        let _ = write!(out, "| {c} | {} | {} |", s.runs, s.diverged);
        for m in &s.metrics {
            let _ = write!(out, " {:.3e} / {:.3e} / {:.3e} |", m.p50, m.p95, m.max);
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(run: u64, c: &str, x: f64) -> RunRow {
        RunRow {
            run,
            controller: c.into(),
            params: vec!["0.001".into(), "0.1234567890123".into()],
            diverged: x > 9.0,
            metrics: [x, x / 3.0, 0.1 + x, 1e-7 * x, x, 0.0, 5.0],
            wall_s: 0.01,
        }
    }

    #[test]
    fn rows_survive_the_csv_bit_for_bit_and_the_summary_with_them() {
        let axes = vec![
            "plant.dt_s".to_string(),
            "plant.slip.left.0.value".to_string(),
        ];
        let rows: Vec<RunRow> = (0..40)
            .map(|i| {
                row(
                    i,
                    if i % 2 == 0 { "asmc" } else { "fwnn" },
                    (i as f64).sqrt() * 1.7,
                )
            })
            .collect();
        let f = std::env::temp_dir().join(format!("wmr-sweep-{}.csv", std::process::id()));
        write_csv(&f, &axes, &rows).unwrap();
        let (axes2, back) = read_csv(&f).unwrap();
        let _ = std::fs::remove_file(&f);
        assert_eq!(axes2, axes);
        assert_eq!(back, rows);
        let s = summarise(&rows);
        assert_eq!(summarise(&back), s);
        assert_eq!(s["asmc"].runs, 20);
        assert_eq!(
            s["fwnn"].diverged,
            rows.iter()
                .filter(|r| r.controller == "fwnn" && r.diverged)
                .count() as u64
        );
        assert!(render("t", &s).contains("| asmc | 20 |"));
    }

    #[test]
    fn nearest_rank_percentiles() {
        let v: Vec<f64> = (1..=20).map(f64::from).collect();
        assert_eq!(rank(&v, 0.5), 10.0);
        assert_eq!(rank(&v, 0.95), 19.0);
        assert_eq!(rank(&[3.0], 0.95), 3.0);
    }
}
