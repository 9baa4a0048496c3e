#!/usr/bin/env bash
# Every test of the project: Rust unit, property, golden and cross-process integration tests
# (real processes, real Zenoh sessions on loopback, the MuJoCo plant among them), the Python
# dashboard tests (decoder against the golden vectors, a live run recorded to .rrd, read back
# and screenshotted) and the MuJoCo plant's own tests.
#
# One release build serves all of it: one `cargo build --bins --tests` builds the test
# executables and every workspace binary the cross-process tests start, into one target/.
# Then scripts/run_tests.py runs every suite even when one fails (two at a time; the suites
# that time real-time loops alone) and prints one summary: passed / failed / skipped per
# suite, each failing test by name, and `total: N passed, N failed, N skipped`. The exit
# status is non-zero if anything failed. docs/ci.md has the times.
#
# Usage: scripts/test.sh [--under-load] [--jobs N] [--filter TEXT]
#   --under-load   two CPU hogs of its own (one per core, bounded by WMR_LOAD_MAX_S, default
#                  5400 s, stopped at the end) for the whole run: the suite must pass on a
#                  busy machine too.
#   --jobs N       suites run at once (default 2, the cores of the reference machine).
#   --filter TEXT  only the suites whose name contains TEXT, or one of several comma-separated
#                  texts (e.g. `wmr-tests::watchdog`, `wmr-protocol,mujoco-plant`).
set -uo pipefail
cd "$(dirname "$0")/.."
repo=$PWD

under_load=0
jobs=2
filter=""
while (($#)); do
    case $1 in
    --under-load) under_load=1 ;;
    --jobs) jobs=$2; shift ;;
    --filter) filter=$2; shift ;;
    -h | --help) sed -n '2,/^set /p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    *) echo "scripts/test.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
    esac
    shift
done

t0=$SECONDS
log_dir=$repo/target/test-logs
# The previous run's logs are kept one run back (target/test-logs.previous), so that running
# the command again does not erase why the last run failed.
if [[ -d $log_dir ]]; then
    rm -rf "$log_dir.previous"
    mv "$log_dir" "$log_dir.previous"
fi
mkdir -p "$log_dir"
children=()
cleanup() {
    for pid in "${children[@]}"; do kill "$pid" 2>/dev/null || true; done
}
trap cleanup EXIT

if ((under_load)); then
    for _ in 1 2; do
        timeout "${WMR_LOAD_MAX_S:-5400}" bash -c 'while :; do :; done' &
        children+=($!)
    done
    echo "== under load: two CPU hogs (pids ${children[*]}) until the end of the run"
fi

# The venv (dashboard, MuJoCo plant, ROS 2 golden payloads) that the cross-plant Rust tests
# use too, and zenohd for the TLS/ACL tests: both beside the build (pip waits mostly on the
# network; zenohd is a no-op when installed, and CI installs it earlier).
dashboards/install.sh >"$log_dir/install-venv.log" 2>&1 &
venv_pid=$!
scripts/install-zenohd.sh >"$log_dir/install-zenohd.log" 2>&1 &
zenohd_pid=$!

# One invocation for the binaries and the test executables: one feature resolution, so
# nothing is built twice (a `cargo build --bins` then `cargo test` rebuilds the crates whose
# features the dev-dependencies change).
echo "== build (cargo build --release --workspace --bins --tests)"
build_json=$repo/target/test-build.json
cargo build --release --workspace --bins --tests --message-format=json-render-diagnostics >"$build_json"
build_rc=$?
echo "== build: exit $build_rc ($((SECONDS - t0)) s)"

setup_rc=0
wait "$venv_pid" || { setup_rc=$?; echo "dashboards/install.sh FAILED:"; tail -n 20 "$log_dir/install-venv.log"; }
wait "$zenohd_pid" || { setup_rc=$?; echo "scripts/install-zenohd.sh FAILED:"; tail -n 20 "$log_dir/install-zenohd.log"; }
tail -n 1 "$log_dir/install-zenohd.log"
echo "== set-up done ($((SECONDS - t0)) s)"

if ((build_rc != 0)); then
    echo "the build failed (exit $build_rc): no test ran"
    echo "total: 0 passed, 1 failed, 0 skipped"
    exit 1
fi

rc=0
WMR_DASHBOARD_NO_BUILD=1 python3 scripts/run_tests.py \
    --build-json "$build_json" --log-dir "$log_dir" --jobs "$jobs" --filter "$filter" \
    --python "${WMR_VENV:-$repo/.venv}/bin/python" \
    --pytest dashboards=dashboards --pytest mujoco-plant=sim-plant/mujoco || rc=$?
load_note=""
if ((under_load)); then load_note=", under load"; fi
echo "== scripts/test.sh: $((SECONDS - t0)) s in all${load_note}"
if ((setup_rc != 0)); then
    echo "the set-up failed (exit $setup_rc): see above"
    rc=1
fi
exit "$rc"
