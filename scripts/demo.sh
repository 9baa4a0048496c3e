#!/usr/bin/env bash
# The main job: build the workspace once (release) and run the demo — wmr-controller,
# wmr-planner and wmr-plant as three processes over Zenoh on loopback, paper-circle-slip for
# every controller the paper compares, result table at the end. Extra arguments go to wmr-demo, e.g.
# `--dashboard` or `--scenario unicycle-slip`. `--dashboard` (installs the dashboard first) opens
# the Rerun viewer, or without a display records wmr-demo.rrd: one column per controller, each run
# its own entity subtree /r1/<controller>/; then
# `.venv/bin/wmr-dashboard figures wmr-demo.rrd --eval-from 2 --out figures/` draws the paper's
# comparison figures and summary.md (the max errors are the table's).
set -euo pipefail
cd "$(dirname "$0")/.."
if [[ " $* " == *" --dashboard "* ]]; then
  dashboards/install.sh
fi
cargo build --release --workspace --bins
exec target/release/wmr-demo "$@"
