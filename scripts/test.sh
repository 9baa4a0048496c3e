#!/usr/bin/env bash
# Every test of the project: Rust unit, property, golden and cross-process integration tests
# (real processes, real Zenoh sessions on loopback, the MuJoCo plant among them), then the Python
# dashboard tests (decoder against the golden vectors, and a live run recorded to .rrd, read back
# and screenshotted) and the MuJoCo plant's own tests.
# One release build serves all of it.
set -euo pipefail
cd "$(dirname "$0")/.."
dashboards/install.sh  # the venv (dashboard, MuJoCo plant) that the cross-plant Rust tests use too
cargo build --release --workspace --bins
scripts/install-zenohd.sh  # zenohd 1.10.2 for the TLS/ACL tests (tls_acl, netns_zenohd); no-op when installed
cargo test --release --workspace
WMR_DASHBOARD_NO_BUILD=1 dashboards/test.sh
(cd sim-plant/mujoco && "${WMR_VENV:-$OLDPWD/.venv}/bin/python" -m pytest -ra tests)  # MuJoCo plant (installed by dashboards/install.sh)
