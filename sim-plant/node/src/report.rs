//! The plant's end-of-run report: the evaluation table of `wmr-eval` plus loop statistics,
//! and one JSON object (the evaluation summary's keys, plus `loop`) as the last stdout line.

use serde::Serialize;
use wmr_sim::EvalSummary;

use crate::stats::{LoopStats, Percentiles};

/// What `wmr-plant --json` prints: the evaluation summary flattened, plus `loop`.
#[derive(Debug, Serialize)]
pub struct PlantSummary {
    /// Same keys as `wmr-eval --json`.
    #[serde(flatten)]
    pub eval: EvalSummary,
    /// Loop statistics.
    #[serde(rename = "loop")]
    pub loop_stats: LoopStats,
}

fn pct(p: &Percentiles) -> String {
    format!(
        "p50 {:.1} µs, p90 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs (n = {})",
        p.p50_us, p.p90_us, p.p99_us, p.p999_us, p.max_us, p.n
    )
}

/// Human-readable report.
pub fn render(s: &PlantSummary) -> String {
    let e = &s.eval;
    let l = &s.loop_stats;
    let mut out = String::new();
    out.push_str(&table_header());
    out.push_str(&table_row(e));
    out.push_str(&format!(
        "loop: {} clock, {} steps, {:.0} steps/s, {} retransmits, {} late, {} missing, {} rejected\n",
        l.clock, l.steps, l.steps_per_s, l.retransmits, l.late, l.missing, l.rejected
    ));
    out.push_str(&format!("round trip sample → torque: {}\n", pct(&l.rtt)));
    if let Some(j) = &l.wake_jitter {
        out.push_str(&format!(
            "period wake-up lateness: {}; overruns {}; deadline misses {:.4} %\n",
            pct(j),
            l.overruns,
            l.deadline_miss_ratio.unwrap_or(0.0) * 100.0
        ));
    }
    out
}

/// Header of the result table.
pub fn table_header() -> String {
    format!(
        "| {:<26} | {:<8} | {:<8} | {:>9} | {:>9} | {:>9} | {:>9} | {:>9} | {:>7} | {:>9} |\n|{}|\n",
        "scenario", "control", "diverged", "max|x_e|", "max|y_e|", "max|θ_e|", "slip l", "slip r", "peak τ", "chatter",
        "-".repeat(130)
    )
}

/// One row of the result table.
pub fn table_row(s: &EvalSummary) -> String {
    let slip = match &s.slip {
        Some(sl) => format!("{:9.2e} | {:9.2e}", sl.max_err_l, sl.max_err_r),
        None => format!("{:>9} | {:>9}", "-", "-"),
    };
    format!(
        "| {:<26} | {:<8} | {:<8} | {:9.2e} | {:9.2e} | {:9.2e} | {} | {:7.3} | {:9.2e} |\n",
        s.scenario,
        s.controller,
        s.diverged,
        s.max_abs.x_e,
        s.max_abs.y_e,
        s.max_abs.theta_e,
        slip,
        s.torque.peak,
        s.torque.chatter_rms
    )
}
