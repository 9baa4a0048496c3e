//! Running a sweep: every run of the shard, in parallel on all cores (rayon), with a progress
//! bar on stderr (indicatif; hidden when stderr is not a terminal). Each run builds its
//! scenario from the base document with the run's values set, then runs the one-process
//! closed loop (`run_closed_loop`): the same run as `wmr-eval --scenario` of that document.

use std::path::Path;

use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

use super::spec::{set_path, SweepSpec};
use super::table::RunRow;
use crate::{run_closed_loop, Scenario};

/// Which part of a sweep this process runs: the runs whose index is `index` modulo `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 0-based.
    pub index: u64,
    /// Number of shards.
    pub count: u64,
}

impl Shard {
    /// The whole sweep.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `i/N` (0 ≤ i < N).
    pub fn parse(s: &str) -> Result<Shard, String> {
        let bad = || format!("--shard {s:?}: expected i/N with 0 ≤ i < N");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    /// Whether run `run` belongs to this shard.
    pub fn has(&self, run: u64) -> bool {
        run % self.count == self.index
    }
}

/// The scenario of parameter set `set`: the base document with the set's values.
pub fn scenario_of(
    spec: &SweepSpec,
    base: &toml::Table,
    dir: Option<&Path>,
    set: u64,
) -> Result<Scenario, String> {
    let mut doc = base.clone();
    for (path, value) in &spec.set {
        set_path(&mut doc, path, value.clone())?;
    }
    for (axis, value) in spec.axes().iter().zip(spec.values(set)) {
        set_path(&mut doc, axis, value)?;
    }
    let text = toml::to_string(&doc).map_err(|e| e.to_string())?;
    let mut s = Scenario::from_toml_str(&text, dir).map_err(|e| format!("set {set}: {e}"))?;
    s.name = format!("{}#{set}", spec.name);
    Ok(s)
}

/// Runs the shard's runs on `jobs` threads (0: all cores); rows in run order.
pub fn run_sweep(spec: &SweepSpec, shard: Shard, jobs: usize) -> Result<Vec<RunRow>, String> {
    let text = std::fs::read_to_string(&spec.scenario)
        .map_err(|e| format!("{}: {e}", spec.scenario.display()))?;
    let base: toml::Table =
        toml::from_str(&text).map_err(|e| format!("{}: {e}", spec.scenario.display()))?;
    let dir = spec.scenario.parent();
    // Fail before the campaign on a path or value the scenario does not take.
    scenario_of(spec, &base, dir, 0)?;
    let nc = spec.controllers.len() as u64;
    let runs: Vec<u64> = (0..spec.runs()).filter(|&r| shard.has(r)).collect();
    let bar = ProgressBar::new(runs.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {elapsed} elapsed, eta {eta}")
            .map_err(|e| e.to_string())?,
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| format!("thread pool: {e}"))?;
    let rows: Result<Vec<RunRow>, String> = pool.install(|| {
        runs.par_iter()
            .map(|&run| {
                let (set, kind) = (run / nc, spec.controllers[(run % nc) as usize]);
                let s = scenario_of(spec, &base, dir, set)?;
                let (summary, _) = run_closed_loop(&s, kind);
                bar.inc(1);
                let params = spec.values(set).iter().map(|v| v.to_string()).collect();
                Ok(RunRow::new(run, params, &summary))
            })
            .collect()
    });
    bar.finish_and_clear();
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_runs() {
        assert_eq!(Shard::parse("1/3"), Ok(Shard { index: 1, count: 3 }));
        for bad in ["3/3", "1", "a/2", "0/0"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
        let shards: Vec<Shard> = (0..3).map(|i| Shard { index: i, count: 3 }).collect();
        for run in 0..100 {
            assert_eq!(shards.iter().filter(|s| s.has(run)).count(), 1);
        }
    }
}
