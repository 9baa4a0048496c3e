"""PNG figures like the paper's Fig. 5-18, one line per run (controller) on the same axes.

`path.png` (x-y, reference dashed), `errors.png` (x_e, y_e, theta_e), `speeds.png` (v, w with
their references), `slip.png` (true vs estimated i_l, i_r), `torques.png` (tau_l, tau_r).
A figure whose series no run has is skipped.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from .series import Run  # noqa: E402

COLORS = ["tab:blue", "tab:red", "tab:green", "tab:purple", "tab:orange", "tab:brown"]


def _save(fig, out: Path) -> Path:
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def path_figure(runs: list[Run], out: Path) -> Path | None:
    runs = [r for r in runs if r.has("x") and r.has("y")]
    if not runs:
        return None
    fig, ax = plt.subplots(figsize=(6, 6))
    ref = next(((r.data["x_r"], r.data["y_r"]) for r in runs if r.has("x_r")), None)
    if ref is None:
        ref = next(((r.ref_path[:, 0], r.ref_path[:, 1]) for r in runs if r.ref_path is not None
                    and len(r.ref_path)), None)
    if ref is not None:
        ax.plot(*ref, "k--", lw=1.2, label="reference")
    for c, r in zip(COLORS, runs):
        ax.plot(r.data["x"], r.data["y"], color=c, lw=1.2, label=r.label)
        ax.plot(r.data["x"][0], r.data["y"][0], "o", color=c, ms=4)
    ax.set(xlabel="x [m]", ylabel="y [m]", title="Path")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend()
    return _save(fig, out)


def _stacked(runs: list[Run], rows: list[tuple[str, str, str | None]], title: str, out: Path
             ) -> Path | None:
    """One subplot per (series, y label, reference series) row, one line per run."""
    rows = [row for row in rows if any(r.has(row[0]) for r in runs)]
    if not rows:
        return None
    fig, axes = plt.subplots(len(rows), 1, figsize=(8, 2.3 * len(rows)), sharex=True, squeeze=False)
    for ax, (name, ylabel, ref) in zip(axes[:, 0], rows):
        if ref:
            r0 = next((r for r in runs if r.has(ref)), None)
            if r0 is not None:
                ax.plot(r0.t_of(ref), r0.data[ref], "k--", lw=1.0, label="reference")
        for c, r in zip(COLORS, runs):
            if r.has(name):
                ax.plot(r.t_of(name), r.data[name], color=c, lw=1.0, label=r.label)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].set_title(title)
    return _save(fig, out)


def slip_figure(runs: list[Run], out: Path) -> Path | None:
    if not any(r.has("i_hat_l") or r.has("i_l") for r in runs):
        return None
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for ax, side in zip(axes, ("l", "r")):
        truth = next((r for r in runs if r.has(f"i_{side}")), None)
        if truth is not None:
            ax.plot(truth.t_of(f"i_{side}"), truth.data[f"i_{side}"], "k--", lw=1.0, label=f"true i_{side}")
        for c, r in zip(COLORS, runs):
            if r.has(f"i_hat_{side}"):
                ax.plot(r.t_of(f"i_hat_{side}"), r.data[f"i_hat_{side}"], color=c, lw=1.0,
                        label=f"î_{side} {r.label}")
        ax.set_ylabel(f"slip i_{side} [1]")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
    axes[0].set_title("Slip: true vs estimated")
    axes[-1].set_xlabel("t [s]")
    return _save(fig, out)


def make_figures(runs: list[Run], out_dir: Path) -> list[Path]:
    """Writes every figure the runs have data for; returns the files written."""
    out_dir.mkdir(parents=True, exist_ok=True)
    made = [
        path_figure(runs, out_dir / "path.png"),
        _stacked(runs, [("x_e", "x_e [m]", None), ("y_e", "y_e [m]", None),
                        ("theta_e", "θ_e [rad]", None)], "Tracking errors", out_dir / "errors.png"),
        _stacked(runs, [("v", "v [m/s]", "v_r"), ("w", "w [rad/s]", "w_r")],
                 "Linear and angular speed", out_dir / "speeds.png"),
        slip_figure(runs, out_dir / "slip.png"),
        _stacked(runs, [("tau_l", "τ_l [N·m]", None), ("tau_r", "τ_r [N·m]", None)],
                 "Wheel torques", out_dir / "torques.png"),
    ]
    return [p for p in made if p is not None]

