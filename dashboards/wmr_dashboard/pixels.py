"""Reading a PNG's pixels: how much a picture varies, and where a given colour is drawn."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np


def rgb(png: Path | bytes) -> np.ndarray:
    """An (H, W, 3) uint8 array from a PNG file or its bytes."""
    import matplotlib.image as mpimg

    src = io.BytesIO(png) if isinstance(png, (bytes, bytearray)) else str(png)
    img = np.asarray(mpimg.imread(src, format="png"))[..., :3]
    if img.dtype != np.uint8:
        img = np.round(img * 255).astype(np.uint8)
    return img


def pixel_stats(png: Path | bytes) -> dict:
    """How much a picture varies: size, colour count and pixel standard deviation."""
    img = rgb(png)
    flat = img.reshape(-1, 3)
    return {
        "shape": img.shape,
        "colors": int(len(np.unique(flat.view([("", np.uint8)] * 3)))),
        "std": float(flat.std()),
    }


def is_blank(png: Path | bytes) -> bool:
    """True for a picture with (almost) nothing on it. The viewer's own UI (title bars, grid,
    axis labels) already passes: use `colour_mask` to tell whether data was drawn."""
    s = pixel_stats(png)
    return s["colors"] < 64 or s["std"] < 5.0


def colour_mask(img: np.ndarray, colour, tol: int = 40) -> np.ndarray:
    """(H, W) bool: pixels within `tol` of `colour` (RGB 0-255) in every channel."""
    diff = np.abs(img.astype(np.int16) - np.asarray(colour, dtype=np.int16)[:3])
    return diff.max(axis=-1) <= tol


def spread(mask: np.ndarray) -> tuple[float, float]:
    """The fraction of columns and of rows holding at least one masked pixel: a line drawn
    across a plot covers most columns, a legend swatch or a marker a few."""
    if not mask.size:
        return 0.0, 0.0
    return float(mask.any(axis=0).mean()), float(mask.any(axis=1).mean())
