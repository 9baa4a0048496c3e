#!/usr/bin/env bash
# Installs the dashboard (install.sh) and runs its whole pytest suite; non-zero on any failure.
#
# The live tests need target/release/wmr-controller and wmr-plant: they are built here first
# (a no-op when up to date) unless WMR_DASHBOARD_NO_BUILD=1. Extra arguments go to pytest,
# e.g. `dashboards/test.sh -k golden`.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/.." && pwd)"
venv="${WMR_VENV:-$repo/.venv}"

"$here/install.sh"

if [[ "${WMR_DASHBOARD_NO_BUILD:-0}" != 1 ]] && command -v cargo >/dev/null 2>&1; then
    echo "[dashboards/test] cargo build --release --bin wmr-controller --bin wmr-plant" >&2
    (cd "$repo" && cargo build --release --quiet --bin wmr-controller --bin wmr-plant) ||
        echo "[dashboards/test] build failed; the live tests will fail and say why" >&2
fi

cd "$here"
exec "$venv/bin/python" -m pytest -ra "$@"
