"""Does a screenshot of the viewer show the data? Panel by panel, from each view's own picture.

The viewer's chrome (title bars, grid, axis labels, legends) is drawn whether or not any data
is, so "not blank" proves nothing. Here each checked series is looked for by its colour
(`rerun_log.SERIES_STYLE`, the path and robot colours) in the view's content rectangle, and
must cover at least `MIN_COLUMNS` of its columns: a series drawn over the time axis (or the
path over the floor) does, a legend swatch or a stray marker does not. `empty_recording`
writes the negative case: the same blueprint and series styles (legends) with no samples.

`floor_marker` locates the robot marker within the drawn path, in map orientation, so it can
be compared with the last pose: it tells a floor drawn y-up from one drawn mirrored.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .pixels import colour_mask, rgb, spread
from .rerun_log import ACTUAL_COLOR, ROBOT_COLOR, SERIES_STYLE

MIN_COLUMNS = 0.3  # of a view's width

# Panel (view origin under /<robot>/) -> checked series -> the colours that draw it.
PANELS: dict[str, dict[str, list[tuple[int, int, int]]]] = {
    "floor": {"actual path": [ACTUAL_COLOR]},
    "errors": {k: [SERIES_STYLE[f"errors/{k}"][1]] for k in ("x_e", "y_e", "theta_e")},
    "torque": {k: [SERIES_STYLE[f"torque/{k}"][1]] for k in ("tau_l", "tau_r")},
    # True and estimated slip of a wheel overlap where the estimate has converged.
    "slip": {w: [SERIES_STYLE[f"slip/i_{w}"][1], SERIES_STYLE[f"slip/i_hat_{w}"][1]] for w in ("l", "r")},
}


def coverage(png: Path | bytes, colours) -> float:
    """Fraction of the picture's columns where any of `colours` is drawn."""
    img = rgb(png)
    mask = np.zeros(img.shape[:2], dtype=bool)
    for c in colours:
        mask |= colour_mask(img, c)
    return spread(mask)[0]


def panel_report(views: dict[str, Path], robot: str) -> dict[str, dict[str, float]]:
    """Per checked panel and series, its column coverage (0 when the view is missing)."""
    report = {}
    for panel, series in PANELS.items():
        png = views.get(f"/{robot}/{panel}")
        report[panel] = {name: (coverage(png, cols) if png else 0.0) for name, cols in series.items()}
    return report


def not_drawn(report: dict[str, dict[str, float]], min_columns: float = MIN_COLUMNS) -> list[str]:
    """The `panel/series` that are not drawn across the view."""
    return [f"{p}/{s}" for p, ss in report.items() for s, c in ss.items() if c < min_columns]


def floor_marker(png: Path | bytes) -> tuple[float, float] | None:
    """Where the robot marker sits within the drawn path's bounding box: (u, v) in [0, 1],
    u from left to right, v from bottom to top. None without both path and marker."""
    img = rgb(png)
    path, robot = colour_mask(img, ACTUAL_COLOR), colour_mask(img, ROBOT_COLOR)
    if path.sum() < 50 or robot.sum() < 10:
        return None
    rows, cols = np.nonzero(path)
    r, c = np.nonzero(robot)
    u = (c.mean() - cols.min()) / max(cols.max() - cols.min(), 1)
    v = (rows.max() - r.mean()) / max(rows.max() - rows.min(), 1)
    return float(u), float(v)


def empty_recording(path: Path, robot: str) -> Path:
    """An `.rrd` with the dashboard's blueprint for `robot`, the floor transform and every
    series style, and no samples: what the viewer shows when nothing was drawn."""
    from .blueprint import dashboard_blueprint
    from .rerun_log import RobotLogger
    from .viewer import open_recording

    rec = open_recording(save=Path(path), blueprint=dashboard_blueprint([robot]))
    rec.send_blueprint(dashboard_blueprint([robot]), make_active=True)
    logger = RobotLogger(rec, robot)
    for leaf in SERIES_STYLE:
        logger.style(leaf)
    rec.flush()
    rec.disconnect()
    return Path(path)
