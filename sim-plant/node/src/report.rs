//! The plant's end-of-run report: the evaluation table of `wmr-eval` plus loop statistics,
//! and one JSON object (the evaluation summary's keys, plus `loop`) as the last stdout line.

use serde::Serialize;
use wmr_sim::report::{table_header, table_row};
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
    out.push('\n');
    out.push_str(&table_row(e));
    out.push('\n');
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
