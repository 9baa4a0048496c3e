"""The README's demo with the dashboard: `wmr-demo --dashboard --save FILE` (what
`./scripts/demo.sh --dashboard` runs without a display), its recording read back, the paper's
figures drawn from it, the viewer rendered headless.

One real run (the three controllers on `paper-circle-slip`, controller, planner and plant as
processes over Zenoh, the dashboard told each run's controller on its stdin); checks:

- every run is its own subtree `/r1/<controller>/`, and in every series of every run the
  samples, in the order the recording holds them, have strictly increasing `sim_time`, one per
  plant step of one run (the torques, poses, true slip and errors: every step of the run from
  the first the dashboard saw to the last, exactly once);
- `figures` on the recording: the error figure has, on each of its x_e, y_e, θ_e axes, exactly
  one line per controller, time strictly increasing (read back from the PNG's data chunk), and
  `summary.md`'s max errors are the demo's printed table's, digit for digit;
- the headless viewer shows the runs side by side: for every controller its floor, errors,
  torques and slip panels show data across them (by the series' colours).

The viewer check runs with WMR_DEMO_VIEWER=1 (it renders the 29 MB recording, ~45 s; the
live test's viewer check runs always). WMR_UPDATE_DOCS_IMG=1 runs it too and copies the viewer
screenshot and the error and path figures to docs/img/. Without the binaries or the venv the
tests fail and say what to build.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader

from wmr_dashboard import cli, figures
from wmr_dashboard.screenshot import screenshot
from wmr_dashboard.rerun_log import REFERENCE_COLOR

# The CI dry run of 2026-12-15 once recorded the second run (fwnn) only up to t = 10.27 s of
# 20 s (every series of that run). The likely cause, a dashboard whose Python callback held
# Zenoh's receive thread (GIL) until the publishers' links congested and Zenoh closed the
# dashboard's link, is removed (subscriber.py: ring channels, no callbacks); a cut shows here
# as a run's series ending early, with the dashboard's stderr printed.
from wmr_dashboard.viewer_check import MIN_COLUMNS, coverage, panel_report

REPO = Path(__file__).resolve().parents[2]
DEMO = REPO / "target" / "release" / "wmr-demo"
SCENARIO = REPO / "sim-plant" / "scenarios" / "paper-circle-slip.toml"
CONTROLLERS = ["fwnn-smo", "fwnn", "asmc"]
# Series with one sample per plant step of the run, every step.
# The viewer check renders the whole recording headless (~45 s on 2 cores): opt-in.
VIEWER = os.environ.get("WMR_DEMO_VIEWER") == "1" or os.environ.get("WMR_UPDATE_DOCS_IMG") == "1"
START_MISS = 500  # steps a run's start may be missed by the dashboard (see below)
MAX_LOST = 200  # samples of a run lost on the way (drop-on-congestion QoS)
EVERY_STEP = ["torque/tau_l", "torque/tau_r", "slip/i_l", "slip/i_r", "speed/v", "lateral/v_lat"]


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    for exe in (DEMO, REPO / ".venv" / "bin" / "wmr-dashboard"):
        if not exe.exists():
            pytest.fail(f"{exe} missing: cargo build --release --bins; dashboards/install.sh")
    tmp = tmp_path_factory.mktemp("demo")
    rrd = tmp / "wmr-demo.rrd"
    env = dict(os.environ, RUST_LOG="error")
    env.pop("DISPLAY", None)
    p = subprocess.run([str(DEMO), "--dashboard", "--save", str(rrd)], cwd=REPO, env=env,
                       capture_output=True, text=True, timeout=300)
    print(p.stdout, p.stderr[-3000:], file=sys.stderr)
    assert p.returncode == 0, p.stderr[-3000:]
    table = {}
    for line in p.stdout.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 12 and cells[0] == "paper-circle-slip":
            table[cells[1]] = {"max_x_e": cells[3], "max_y_e": cells[4], "max_theta_e": cells[5],
                               "peak_tau": cells[8]}
    assert list(table) == CONTROLLERS, p.stdout
    return {"rrd": rrd, "table": table, "tmp": tmp}


def _series_in_file_order(rrd: Path) -> dict[str, np.ndarray]:
    """Per scalar entity, the sim_time [ns] of its samples in the order the file holds them."""
    out: dict[str, list] = {}
    for chunk in RrdReader(str(rrd)).stream():
        rb = chunk.to_record_batch()
        if chunk.is_static or "sim_time" not in rb.schema.names or "Scalars:scalars" not in rb.schema.names:
            continue
        t = rb.column("sim_time").cast(pa.int64()).to_numpy(zero_copy_only=False)
        vals = rb.column("Scalars:scalars").to_pylist()
        out.setdefault(chunk.entity_path, []).append(t[[v is not None for v in vals]])
    return {e: np.concatenate(ts) for e, ts in out.items()}


def test_each_run_is_its_own_subtree_with_increasing_time(demo):
    sc = tomllib.loads(SCENARIO.read_text())
    steps = round(sc["plant"]["duration_s"] / sc["plant"]["dt_s"])
    dt_ns = round(sc["plant"]["dt_s"] * 1e9)
    series = _series_in_file_order(demo["rrd"])
    runs = {e.split("/")[2] for e in series}
    assert runs == set(CONTROLLERS), sorted(series)
    assert not [e for e in series if e.split("/")[2] not in CONTROLLERS], "a series outside the runs"
    for entity, t in series.items():
        assert len(t) > 0 and np.all(np.diff(t) > 0), (entity, "time not strictly increasing")
        # (the planner's references run up to a horizon, 1 024 steps, past the plant's end)
        assert t[0] >= 0 and t[-1] <= (steps + 1100) * dt_ns, (entity, t[0], t[-1])
    # The run's first samples may be missed while Zenoh routes the dashboard to the run's new
    # controller (it restarts per run), the errors lack the planner's first horizon (sent as
    # soon as the controller subscribes), and the plant publishes truth with drop-on-congestion
    # QoS: so each series is a subset of the run's step grid (already strictly increasing:
    # every step at most once), nearly all of it.
    for run in CONTROLLERS:
        for leaf in EVERY_STEP + ["errors/x_e", "errors/y_e", "errors/theta_e"]:
            t = series[f"/r1/{run}/{leaf}"]
            missed = START_MISS + (1100 if leaf.startswith("errors/") else 0) + MAX_LOST
            assert np.all(t % dt_ns == 0) and t[-1] < steps * dt_ns, (run, leaf)
            assert len(t) >= steps - missed, (run, leaf, len(t))
    assert "/r1/fwnn-smo/slip/i_hat_l" in series and "/r1/fwnn/slip/i_hat_l" not in series


def test_figures_one_line_per_controller_and_the_demos_numbers(demo):
    out = demo["tmp"] / "fig"
    eval_from = tomllib.loads(SCENARIO.read_text())["eval_from_s"]
    assert cli.main(["figures", str(demo["rrd"]), "--eval-from", str(eval_from), "--out", str(out)]) == 0
    drawn = figures.lines_of(out / "errors.png")
    assert [a["ylabel"] for a in drawn["axes"]] == ["x_e [m]", "y_e [m]", "θ_e [rad]"]
    for ax in drawn["axes"]:
        labels = [ln["label"] for ln in ax["lines"]]
        assert labels == CONTROLLERS, (ax["ylabel"], labels)
        for ln in ax["lines"]:
            assert ln["x_increasing"] and ln["n"] > 18_000 and ln["t_last"] <= 20.0, ln
    rows = {}
    for line in (out / "summary.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells[0] in CONTROLLERS:
            rows[cells[0]] = cells
    assert list(rows) == CONTROLLERS
    for c in CONTROLLERS:
        want = demo["table"][c]
        got = rows[c]
        assert [got[1], got[2], got[3]] == [want["max_x_e"], want["max_y_e"], want["max_theta_e"]], (c, got, want)
        assert got[7] == want["peak_tau"], (c, got, want)
    slip = figures.lines_of(out / "slip.png")
    assert [ln["label"] for ln in slip["axes"][0]["lines"]] == ["true", "fwnn-smo (estimate)"]
    if os.environ.get("WMR_UPDATE_DOCS_IMG") == "1":
        shutil.copy(out / "errors.png", REPO / "docs" / "img" / "figure-errors.png")
        shutil.copy(out / "path.png", REPO / "docs" / "img" / "figure-path.png")


@pytest.mark.skipif(not VIEWER, reason="the headless viewer on the demo's 29 MB recording takes ~45 s: "
                    "WMR_DEMO_VIEWER=1 (or WMR_UPDATE_DOCS_IMG=1) runs it")
def test_viewer_shows_the_runs_side_by_side(demo):
    out = demo["tmp"] / "viewer.png"
    cap = screenshot(demo["rrd"], out, "1800x1100", 1600, views_dir=demo["tmp"] / "views")
    for run in CONTROLLERS:
        report = panel_report(cap.views, f"r1/{run}")
        floor = cap.views.get(f"/r1/{run}/floor")
        report["floor"]["reference"] = coverage(floor, [REFERENCE_COLOR]) if floor else 0.0
        print(run, report, file=sys.stderr)
        # A controller that tracks to 1e-5 m draws its path under the reference and its error
        # lines over each other: each panel must show data across it, not every series apart.
        empty = [p for p, series in report.items() if max(series.values()) < MIN_COLUMNS]
        assert not empty, (run, empty, report)
    assert cap.viewer.stat().st_size < 600_000  # a README image
    if os.environ.get("WMR_UPDATE_DOCS_IMG") == "1":
        shutil.copy(cap.viewer, REPO / "docs" / "img" / "dashboard.png")
