#!/usr/bin/env bash
# Installs the wmr-slip dashboard into <repo>/.venv (Python 3.11), idempotently.
#
# - System packages the headless Rerun viewer needs (software Vulkan/GL rendering) are
#   installed with apt-get only if missing.
# - The venv is created once; `pip install -e dashboards[test]` and `pip install -e
#   sim-plant/mujoco[test]` (the MuJoCo plant, which uses the dashboard's codec) and `pip
#   install -e protocol/ros2/python` (rosbags' golden ROS 2 payloads for the wmr-ros2 tests) and
#   `pip install -e sim-plant/ros2-base` (the simulated ROS 2 base of tests/tests/ros2_base.rs)
#   run again only when any of these pyproject.toml files changed (a stamp file records their
#   hash).
#
# Usage: dashboards/install.sh            (WMR_VENV=/other/path to put the venv elsewhere)
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/.." && pwd)"
venv="${WMR_VENV:-$repo/.venv}"

log() { echo "[dashboards/install] $*" >&2; }

# --- system packages (headless screenshots: Mesa's lavapipe Vulkan + llvmpipe GL) ----------
sys_pkgs=(mesa-vulkan-drivers libvulkan1 libegl1 libgl1-mesa-dri libxkbcommon0 libfontconfig1)
missing=()
if command -v dpkg-query >/dev/null 2>&1; then
    for p in "${sys_pkgs[@]}"; do
        dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
    done
fi
if ((${#missing[@]})); then
    sudo=""
    [[ $(id -u) -ne 0 ]] && command -v sudo >/dev/null 2>&1 && sudo="sudo"
    log "installing system packages: ${missing[*]}"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}" >/dev/null
fi

# --- Python 3.11 -------------------------------------------------------------------------
py=""
for cand in python3.11 python3; do
    if command -v "$cand" >/dev/null 2>&1 &&
        "$cand" -c 'import sys; sys.exit(0 if sys.version_info[:2] >= (3, 11) else 1)'; then
        py="$(command -v "$cand")"
        break
    fi
done
[[ -n "$py" ]] || { log "error: Python >= 3.11 not found on PATH"; exit 1; }

# --- venv --------------------------------------------------------------------------------
if [[ ! -x "$venv/bin/python" ]]; then
    log "creating venv $venv with $py"
    if ! "$py" -m venv "$venv" 2>/dev/null; then
        # Debian's system Python ships venv's ensurepip separately.
        rm -rf "$venv"
        if command -v apt-get >/dev/null 2>&1; then
            ver="$("$py" -c 'import sys; print(f"{sys.version_info[0]}.{sys.version_info[1]}")')"
            apt-get install -y -qq "python${ver}-venv" >/dev/null 2>&1 || true
        fi
        if ! "$py" -m venv "$venv"; then
            rm -rf "$venv"
            "$py" -m pip install -q --user virtualenv
            "$py" -m virtualenv -q "$venv"
        fi
    fi
fi

stamp="$venv/.wmr-dashboard-installed"
mujoco="$repo/sim-plant/mujoco"
ros2golden="$repo/protocol/ros2/python"
ros2base="$repo/sim-plant/ros2-base"
want="$(cat "$here/pyproject.toml" "$mujoco/pyproject.toml" "$ros2golden/pyproject.toml" "$ros2base/pyproject.toml" | sha256sum | cut -d' ' -f1)"
if [[ -f "$stamp" && "$(cat "$stamp")" == "$want" ]] &&
    "$venv/bin/python" -c 'import wmr_dashboard, wmr_mujoco, wmr_ros2_golden, wmr_ros2_base, rosbags, mujoco, zenoh, rerun, matplotlib, pytest' 2>/dev/null; then
    log "up to date ($venv)"
else
    log "pip install -e dashboards[test] sim-plant/mujoco[test] protocol/ros2/python sim-plant/ros2-base into $venv"
    "$venv/bin/python" -m pip install -q --upgrade pip >/dev/null 2>&1 || true
    "$venv/bin/python" -m pip install -q -e "$here[test]"
    "$venv/bin/python" -m pip install -q -e "$mujoco[test]"
    "$venv/bin/python" -m pip install -q -e "$ros2golden"
    "$venv/bin/python" -m pip install -q -e "$ros2base"
    echo "$want" >"$stamp"
fi
log "ok: $venv/bin/wmr-dashboard"
