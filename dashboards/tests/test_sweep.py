"""`wmr-dashboard figures` on a Monte-Carlo sweep: the real `wmr-eval --sweep` on a short copy of
`sim-plant/sweeps/paper-circle-mc.toml` (4 draws x 2 rates x 3 controllers = 24 runs, ~1 s),
its CSV drawn as error distributions per controller.

Checks, from the figure's own data (the PNG's `wmr:lines` chunk, not by eye): each metric's
axes has one ECDF line per controller with every run of it, and its p50 / p95 / max read off the
line are the numbers `wmr-eval --sweep` printed; `sweep.md`'s table rows are `wmr-eval`'s, to
the character; the error axes that span decades are logarithmic; the divergence counts are in
the legend. Also: the header decides (a plain `wmr-eval --csv` file is not a sweep), and
`wmr-dashboard --help` lists every subcommand.
"""

from __future__ import annotations

import math
import re
import subprocess
from pathlib import Path

import pytest

from wmr_dashboard import cli, figures, sweep

REPO = Path(__file__).resolve().parents[2]
EVAL = REPO / "target" / "release" / "wmr-eval"
SWEEP = REPO / "sim-plant" / "sweeps" / "paper-circle-mc.toml"


@pytest.fixture(scope="module")
def sweep_run(tmp_path_factory):
    if not EVAL.exists():
        pytest.fail(f"{EVAL} missing: cargo build --release --bin wmr-eval")
    tmp = tmp_path_factory.mktemp("sweep")
    spec = SWEEP.read_text().replace('"../scenarios/', f'"{SWEEP.parent.parent / "scenarios"}/')
    spec, n = re.subn(r"(?m)^draws = \d+", "draws = 4", spec)
    assert n == 1
    (tmp / "short.toml").write_text(spec)
    csv = tmp / "runs.csv"
    p = subprocess.run([str(EVAL), "--sweep", str(tmp / "short.toml"), "--out", str(csv)],
                       capture_output=True, text=True, timeout=300, cwd=REPO)
    assert p.returncode == 0, p.stderr
    rows = [ln for ln in p.stdout.splitlines() if ln.startswith("| ") and not ln.startswith("| controller")]
    assert len(rows) == 3, p.stdout
    return {"csv": csv, "rows": rows, "tmp": tmp}


def _spread(cell: str) -> list[float]:
    return [float(x) for x in cell.split(" / ")]


def test_sweep_table_is_wmr_evals(sweep_run):
    out = sweep_run["tmp"] / "fig"
    assert sweep.is_sweep_csv(sweep_run["csv"])
    assert cli.main(["figures", str(sweep_run["csv"]), "--out", str(out)]) == 0
    md = [ln for ln in (out / "sweep.md").read_text().splitlines()
          if ln.startswith("| ") and not ln.startswith("| controller")]
    assert md == sweep_run["rows"]


def test_sweep_figure_data_is_the_distribution(sweep_run):
    out = sweep_run["tmp"] / "fig2"
    assert cli.main(["figures", "--sweep", str(sweep_run["csv"]), "--out", str(out)]) == 0
    drawn = figures.lines_of(out / "sweep.png")
    printed = {}
    for row in sweep_run["rows"]:
        cells = [c.strip() for c in row.strip().strip("|").split("|")]
        printed[cells[0]] = {"runs": int(cells[1]), "diverged": int(cells[2]),
                             **{m: _spread(c) for m, c in zip(sweep.METRICS, cells[3:])}}
    axes = {a["xlabel"]: a for a in drawn["axes"] if a["lines"]}
    for metric in sweep.METRICS:
        ax = axes[sweep.AXIS_LABELS[metric]]
        by = {ln["label"].split(" (")[0]: ln for ln in ax["lines"]}
        want = [c for c in printed if metric != "max_slip_err" or printed[c][metric][2] > 0]
        assert sorted(by) == sorted(want), (metric, list(by))
        for c in want:
            ln = by[c]
            assert f"({printed[c]['diverged']}/{printed[c]['runs']} diverged)" in ln["label"]
            x, y = ln["x"], ln["y"]
            assert len(x) == printed[c]["runs"] and x == sorted(x) and math.isclose(y[-1], 1.0)
            p50 = x[next(i for i, f in enumerate(y) if f >= 0.5 - 1e-12)]
            p95 = x[next(i for i, f in enumerate(y) if f >= 0.95 - 1e-12)]
            got = [float(f"{v:.3e}") for v in (p50, p95, x[-1])]
            assert got == printed[c][metric], (metric, c, got, printed[c][metric])
    # fwnn-smo's errors are ~1e-5 m, the others' ~1e-2 m: three decades, a log axis.
    assert axes["max |y_e| [m]"]["xscale"] == "log"
    assert axes["peak |τ| [N·m]"]["xscale"] == "linear"


def test_a_run_csv_is_not_a_sweep(tmp_path):
    f = tmp_path / "eval.csv"
    f.write_text("step,t,x,y,theta,x_r,y_r,theta_r\n0,0,1,0,0,1,0,0\n")
    assert not sweep.is_sweep_csv(f)
    with pytest.raises(ValueError, match="not a wmr-eval --sweep CSV"):
        sweep.read_rows([f])


def test_help_lists_every_subcommand():
    p = subprocess.run([str(REPO / ".venv" / "bin" / "wmr-dashboard"), "--help"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0
    for cmd in ("live", "figures", "screenshot"):
        assert re.search(rf"(?m)^\s+{cmd}\s", p.stdout), (cmd, p.stdout)
