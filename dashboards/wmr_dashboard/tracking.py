"""Tracking errors in the robot frame, from the true pose and the reference (vectorised).

    x_e =  cos(theta) (x_r - x) + sin(theta) (y_r - y)
    y_e = -sin(theta) (x_r - x) + cos(theta) (y_r - y)
    theta_e = theta_r - theta, wrapped to (-pi, pi]
"""

from __future__ import annotations

import numpy as np


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wraps angles to (-pi, pi]."""
    w = np.mod(np.asarray(a, dtype=float) + np.pi, 2.0 * np.pi) - np.pi
    return np.where(w == -np.pi, np.pi, w)


def tracking_errors(x, y, theta, x_r, y_r, theta_r) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x_e, y_e, theta_e) arrays for poses and references of equal length."""
    x, y, theta = (np.asarray(a, dtype=float) for a in (x, y, theta))
    dx = np.asarray(x_r, dtype=float) - x
    dy = np.asarray(y_r, dtype=float) - y
    c, s = np.cos(theta), np.sin(theta)
    return c * dx + s * dy, -s * dx + c * dy, wrap_angle(np.asarray(theta_r, dtype=float) - theta)
