//! Evaluation campaigns: `wmr-eval --sweep FILE` runs a grid or Monte-Carlo sweep of one
//! scenario ([`spec`]) for several controllers, in parallel ([`run`]), and writes one CSV row
//! per run and a summary per controller ([`table`]). `--shard i/N` runs every N-th run, so a
//! batch system can spread a sweep over machines; `--merge` combines the shards' CSV files
//! into the same rows and summary as one unsharded run.

pub mod run;
pub mod spec;
pub mod table;

pub use run::{run_sweep, Shard};
pub use spec::SweepSpec;
pub use table::{read_csv, render, summarise, write_csv, RunRow};
