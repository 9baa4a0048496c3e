//! The plant's end-of-run report: its own loop statistics (the plant knows nothing about the
//! reference; `wmr-loop` judges tracking from its trace), and one JSON object as the last
//! stdout line; for a lockstep fleet, one line per robot and the aggregate throughput.

use serde::Serialize;

use crate::stats::{LoopStats, Percentiles};

/// What `wmr-plant --json` prints.
#[derive(Debug, Serialize)]
pub struct PlantSummary {
    /// Robot id.
    pub robot: String,
    /// Scenario name.
    pub scenario: String,
    /// The plant ran away (non-finite state or |η| > 1e4 rad/s).
    pub diverged: bool,
    /// Periods in which the applied torque was at the actuator limit.
    pub saturated_steps: u64,
    /// Wall time of the run [s] (of the whole fleet's run, for a fleet).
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

/// What `wmr-plant --json` prints for several robots in one process.
#[derive(Debug, Serialize)]
pub struct FleetSummary {
    /// Steps of all robots together.
    pub steps: u64,
    /// Wall time from the first robot's first step to the last robot's last [s].
    pub wall_s: f64,
    /// Aggregate throughput: `steps / wall_s` [steps/s].
    pub steps_per_s: f64,
    /// One summary per robot, in `--robot` order.
    pub robots: Vec<PlantSummary>,
}

impl FleetSummary {
    /// The fleet's summary from its robots' and the run's wall time [s].
    pub fn new(robots: Vec<PlantSummary>, wall_s: f64) -> Self {
        let steps = robots.iter().map(|r| r.loop_stats.steps).sum();
        FleetSummary {
            steps,
            wall_s,
            steps_per_s: steps as f64 / wall_s,
            robots,
        }
    }
}

/// The human-readable report of a fleet: the aggregate, then one line per robot.
pub fn render_fleet(f: &FleetSummary) -> String {
    let mut out = format!(
        "fleet of {} robots: {} steps in {:.2} s ({:.0} steps/s aggregate)\n",
        f.robots.len(),
        f.steps,
        f.wall_s,
        f.steps_per_s
    );
    for s in &f.robots {
        let l = &s.loop_stats;
        out.push_str(&format!(
            "  {}: {} ({} steps, {:.0} steps/s, diverged: {}, {} retransmits, {} rejected, {} foreign), round trip p50 {:.1} µs, p99 {:.1} µs\n",
            s.robot, s.scenario, l.steps, l.steps_per_s, s.diverged, l.retransmits, l.rejected, l.foreign, l.rtt.p50_us, l.rtt.p99_us
        ));
    }
    out
}
