"""PNG figures like the paper's Fig. 5-18, one line per run (controller) on the same axes, and
the summary table beside them.

`path.png` (x-y [m], reference underneath), `errors.png` (x_e [m], y_e [m], θ_e [rad] against
t [s]), `speeds.png` (v [m/s], w [rad/s] with their references), `slip.png` (true vs estimated
i_l, i_r [1] per wheel, and the lateral slip v_lat [m/s] when a plant has it), `torques.png`
(τ_l, τ_r [N·m]), `summary.md` (per controller: max and RMS of |x_e|, |y_e|, |θ_e|, peak |τ|).
A figure whose series no run has is skipped.

Paper-like styling, readable in black and white: each controller has its own line style and
marker as well as colour, the reference is a wide grey band under the runs, the time where the
plant's true slip is non-zero (the slip schedule) is shaded, or on a plant with a friction map
the time on its low-friction patches; axes carry units.

Every PNG carries what it draws as a JSON tEXt chunk `wmr:lines` (per axes: y label, and per
line its label, point count, first/last t, whether t strictly increases, max |y|, and the
points themselves for lines of at most FULL_DATA_MAX points), read back by
`lines_of(png)`; the tests check the figures from it, not by eye.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .numfmt import rust_e  # noqa: E402
from .series import Run  # noqa: E402

COLORS = ["tab:blue", "tab:red", "tab:green", "tab:purple", "tab:orange", "tab:brown"]
LINESTYLES = ["-", (0, (5, 2)), (0, (4, 1.5, 1, 1.5)), (0, (1, 1.2)), (0, (8, 2, 2, 2)), (0, (3, 3))]
MARKERS = ["o", "s", "^", "D", "v", "x"]
REF_STYLE = dict(color="0.55", lw=3.2, alpha=0.55, solid_capstyle="butt")
SLIP_SHADE = dict(color="0.88", lw=0, zorder=0)
# A slip ratio smaller than this is "no slip" when shading the schedule.
SLIP_ON = 1e-6
METADATA_KEY = "wmr:lines"
# Lines with at most this many points carry their whole data in the metadata chunk.
FULL_DATA_MAX = 5000

plt.rcParams.update({
    "font.size": 9, "axes.titlesize": 10, "axes.labelsize": 9, "legend.fontsize": 8,
    "axes.grid": True, "grid.alpha": 0.3, "grid.linewidth": 0.6, "lines.linewidth": 1.1,
    "axes.spines.top": False, "axes.spines.right": False, "savefig.dpi": 130,
})


def style(i: int, n_points: int) -> dict:
    """The line style of run `i` (colour, dash pattern, a sparse marker)."""
    return dict(color=COLORS[i % len(COLORS)], ls=LINESTYLES[i % len(LINESTYLES)],
                marker=MARKERS[i % len(MARKERS)], ms=3.5, markevery=max(1, n_points // 12),
                mfc="white", mew=0.9)


def _lines_json(fig) -> str:
    axes = []
    for ax in fig.axes:
        lines = []
        for ln in ax.get_lines():
            label = ln.get_label()
            if label.startswith("_"):
                continue
            x = np.asarray(ln.get_xdata(), dtype=float)
            y = np.asarray(ln.get_ydata(), dtype=float)
            lines.append({
                "label": label, "n": int(len(x)),
                "t_first": float(x[0]) if len(x) else None, "t_last": float(x[-1]) if len(x) else None,
                "x_increasing": bool(np.all(np.diff(x) > 0)),
                "abs_max": float(np.max(np.abs(y))) if len(y) else None,
                **({"x": x.tolist(), "y": y.tolist()} if len(x) <= FULL_DATA_MAX else {}),
            })
        axes.append({"ylabel": ax.get_ylabel(), "xlabel": ax.get_xlabel(), "xscale": ax.get_xscale(),
                     "title": ax.get_title(), "lines": lines})
    return json.dumps({"axes": axes})


def _save(fig, out: Path) -> Path:
    fig.tight_layout()
    fig.savefig(out, metadata={METADATA_KEY: _lines_json(fig)})
    plt.close(fig)
    return out


def lines_of(png: str | Path) -> dict:
    """What a figure of this module drew (its `wmr:lines` chunk): {"axes": [{ylabel, lines}]}."""
    from PIL import Image

    with Image.open(png) as im:
        return json.loads(im.text[METADATA_KEY])


def slip_intervals(runs: list[Run]) -> tuple[list[tuple[float, float]], str]:
    """The spans [s] to shade and their legend label. A plant with a friction map (μ logged):
    where μ under either wheel is below the floor's highest (the patches); else the slip
    schedule: where the first run with true slip has |i_l| or |i_r| above SLIP_ON."""
    r = next((r for r in runs if r.has("mu_l") and r.has("mu_r")), None)
    if r is not None:
        t = r.t_of("mu_l")
        mu = np.minimum(r.data["mu_l"], r.data["mu_r"][: len(r.data["mu_l"])])
        return _spans(t, mu < np.max(mu) - 1e-9), "low-friction floor"
    r = next((r for r in runs if r.has("i_l") and r.has("i_r")), None)
    if r is None:
        return [], ""
    t, il, ir = r.t_of("i_l"), r.data["i_l"], r.data["i_r"]
    n = min(len(t), len(ir))
    return _spans(t[:n], (np.abs(il[:n]) > SLIP_ON) | (np.abs(ir[:n]) > SLIP_ON)), "slip applied"


def _spans(t, on) -> list[tuple[float, float]]:
    spans, start = [], None
    for k in range(len(on)):
        if on[k] and start is None:
            start = t[k]
        if start is not None and (not on[k] or k == len(on) - 1):
            spans.append((float(start), float(t[k])))
            start = None
    return spans


def _shade(ax, shade, label: bool) -> None:
    spans, name = shade if shade else ([], "")
    for k, (t0, t1) in enumerate(spans):
        ax.axvspan(t0, t1, label=name if label and k == 0 else None, **SLIP_SHADE)


def path_figure(runs: list[Run], out: Path) -> Path | None:
    runs = [r for r in runs if r.has("x") and r.has("y")]
    if not runs:
        return None
    fig, ax = plt.subplots(figsize=(5.2, 5.2))
    ref = next(((r.data["x_r"], r.data["y_r"]) for r in runs if r.has("x_r")), None)
    if ref is None:
        ref = next(((r.ref_path[:, 0], r.ref_path[:, 1]) for r in runs if r.ref_path is not None
                    and len(r.ref_path)), None)
    if ref is not None:
        ax.plot(*ref, label="reference", **REF_STYLE)
    for i, r in enumerate(runs):
        ax.plot(r.data["x"], r.data["y"], label=r.label, **style(i, len(r.data["x"])))
        ax.plot(r.data["x"][0], r.data["y"][0], "k.", ms=5, label="_start")
    ax.set(xlabel="x [m]", ylabel="y [m]", title="Path")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best")
    return _save(fig, out)


def _stacked(runs: list[Run], rows: list[tuple[str, str, str | None]], title: str, out: Path,
             spans=None) -> Path | None:
    """One subplot per (series, y label, reference series) row, one line per run."""
    rows = [row for row in rows if any(r.has(row[0]) for r in runs)]
    if not rows:
        return None
    fig, axes = plt.subplots(len(rows), 1, figsize=(7.5, 2.1 * len(rows) + 0.4), sharex=True,
                             squeeze=False)
    for k, (ax, (name, ylabel, ref)) in enumerate(zip(axes[:, 0], rows)):
        _shade(ax, spans, label=k == 0)
        if ref:
            r0 = next((r for r in runs if r.has(ref)), None)
            if r0 is not None:
                ax.plot(r0.t_of(ref), r0.data[ref], label="reference", **REF_STYLE)
        for i, r in enumerate(runs):
            if r.has(name):
                ax.plot(r.t_of(name), r.data[name], label=r.label, **style(i, len(r.data[name])))
        ax.set_ylabel(ylabel)
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3))
    axes[0, 0].legend(loc="upper right", ncol=min(4, len(runs) + 2), framealpha=0.9)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].set_title(title)
    return _save(fig, out)


def slip_figure(runs: list[Run], out: Path, spans=None) -> Path | None:
    """True (grey band) against estimated slip ratio per wheel, one line per controller with an
    observer; the lateral slip speed v_lat below when a plant has any."""
    if not any(r.has("i_hat_l") or r.has("i_l") for r in runs):
        return None
    lateral = any(r.has("v_lat") and np.any(r.data["v_lat"] != 0) for r in runs)
    rows = [("l", "left"), ("r", "right")] + ([("lat", "lateral")] if lateral else [])
    fig, axes = plt.subplots(len(rows), 1, figsize=(7.5, 2.2 * len(rows) + 0.4), sharex=True)
    for k, (ax, (side, wheel)) in enumerate(zip(axes, rows)):
        _shade(ax, spans, label=k == 0)
        true_name, est_name = (("v_lat", "v_lat_hat") if side == "lat" else (f"i_{side}", f"i_hat_{side}"))
        truth = next((r for r in runs if r.has(true_name)), None)
        if truth is not None:
            ax.plot(truth.t_of(true_name), truth.data[true_name], label="true", **REF_STYLE)
        for i, r in enumerate(runs):
            if r.has(est_name):
                ax.plot(r.t_of(est_name), r.data[est_name], label=f"{r.label} (estimate)",
                        **style(i, len(r.data[est_name])))
        ax.set_ylabel("v_lat [m/s]" if side == "lat" else f"i_{side} ({wheel} wheel) [1]")
        ax.legend(loc="lower right", framealpha=0.9)
    axes[0].set_title("Slip: true vs estimated")
    axes[-1].set_xlabel("t [s]")
    return _save(fig, out)


def _stats(r: Run, name: str, from_s: float) -> tuple[float, float] | None:
    if not r.has(name):
        return None
    keep = r.t_of(name) >= from_s - 1e-9
    v = np.asarray(r.data[name], dtype=float)[keep]
    if not len(v):
        return None
    return float(np.max(np.abs(v))), float(np.sqrt(np.mean(v * v)))


def summary_table(runs: list[Run], from_s: float = 0.0) -> str:
    """Markdown: per run, max and RMS of x_e [m], y_e [m], θ_e [rad] over t ≥ `from_s` [s] (the
    scenario's `eval_from_s`, as the demo's table; max in its `{:.2e}`, RMS `{:.3e}`, Rust
    style), and peak |τ| [N·m] over the same span (3 decimals)."""
    head = ("| controller | max\\|x_e\\| [m] | max\\|y_e\\| [m] | max\\|θ_e\\| [rad] | "
            "RMS x_e [m] | RMS y_e [m] | RMS θ_e [rad] | peak \\|τ\\| [N·m] |\n"
            "|---|---|---|---|---|---|---|---|\n")
    body = ""
    for r in runs:
        st = [_stats(r, n, from_s) for n in ("x_e", "y_e", "theta_e")]
        if all(s is None for s in st):
            continue
        maxes = [rust_e(s[0], 2) if s else "-" for s in st]
        rms = [rust_e(s[1], 3) if s else "-" for s in st]
        taus = [s[0] for s in (_stats(r, n, from_s) for n in ("tau_l", "tau_r")) if s]
        tau = f"{max(taus):.3f}" if taus else "-"
        body += f"| {r.label} | {' | '.join(maxes)} | {' | '.join(rms)} | {tau} |\n"
    return head + body if body else ""


def make_figures(runs: list[Run], out_dir: Path, eval_from_s: float = 0.0) -> list[Path]:
    """Writes every figure the runs have data for, and `summary.md` (over t ≥ `eval_from_s`
    [s]); returns the files written."""
    out_dir.mkdir(parents=True, exist_ok=True)
    spans = slip_intervals(runs)
    made = [
        path_figure(runs, out_dir / "path.png"),
        _stacked(runs, [("x_e", "x_e [m]", None), ("y_e", "y_e [m]", None),
                        ("theta_e", "θ_e [rad]", None)], "Tracking errors", out_dir / "errors.png", spans),
        _stacked(runs, [("v", "v [m/s]", "v_r"), ("w", "w [rad/s]", "w_r")],
                 "Linear and angular speed", out_dir / "speeds.png", spans),
        slip_figure(runs, out_dir / "slip.png", spans),
        _stacked(runs, [("tau_l", "τ_l [N·m]", None), ("tau_r", "τ_r [N·m]", None)],
                 "Wheel torques", out_dir / "torques.png", spans),
    ]
    table = summary_table(runs, eval_from_s)
    if table:
        md = out_dir / "summary.md"
        md.write_text(f"Tracking errors per controller, t ≥ {eval_from_s:g} s (from the figures' data)\n\n"
                      + table)
        made.append(md)
    return [p for p in made if p is not None]
