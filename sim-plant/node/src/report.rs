//! The plant's end-of-run report: its own loop statistics (the plant knows nothing about the
//! reference; `wmr-loop` judges tracking from its trace), and one JSON object as the last
//! stdout line.

use serde::Serialize;

use crate::stats::{LoopStats, Percentiles};

/// What `wmr-plant --json` prints.
#[derive(Debug, Serialize)]
pub struct PlantSummary {
    /// Scenario name.
    pub scenario: String,
    /// The plant ran away (non-finite state or |η| > 1e4 rad/s).
    pub diverged: bool,
    /// Periods in which the applied torque was at the actuator limit.
    pub saturated_steps: u64,
    /// Wall time of the run [s].
    pub wall_s: f64,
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

/// The human-readable report.
pub fn render(s: &PlantSummary) -> String {
    let l = &s.loop_stats;
    let mut out = format!(
        "plant {}: {} steps in {:.2} s ({:.0} steps/s), {} clock, diverged: {}\n",
        s.scenario, l.steps, s.wall_s, l.steps_per_s, l.clock, s.diverged
    );
    out.push_str(&format!(
        "commands: {} retransmits, {} ignored, {} late, {} missing, {} rejected, {} foreign, {} periods stopped\n",
        l.retransmits, l.ignored, l.late, l.missing, l.rejected, l.foreign, l.stopped_periods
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
