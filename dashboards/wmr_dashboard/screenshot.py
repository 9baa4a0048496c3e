"""A picture of the real Rerun viewer showing a recording, rendered headless (no GPU needed).

Runs `rerun FILE.rrd --headless --screenshot-to OUT.png` (software Vulkan/GL via Mesa; see
install.sh for the packages) on a free local port, and tells a blank picture from a real one.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np


def rerun_executable() -> str:
    """The `rerun` CLI of this environment (next to the Python running us), else PATH's."""
    here = Path(sys.executable).parent / "rerun"
    if here.exists():
        return str(here)
    found = shutil.which("rerun")
    if not found:
        raise FileNotFoundError("the rerun CLI (from rerun-sdk) is not installed")
    return found


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def screenshot(rrd: Path, out: Path, size: str = "1600x900", timeout_s: float = 180) -> Path:
    """Renders `rrd` in the headless viewer and writes `out`; raises with the viewer's log."""
    out.parent.mkdir(parents=True, exist_ok=True)
    out.unlink(missing_ok=True)
    cmd = [rerun_executable(), str(rrd), "--headless", "--screenshot-to", str(out),
           "--window-size", size, "--port", str(_free_port()), "--bind", "127.0.0.1"]
    env = dict(os.environ, RERUN_ANALYTICS="0")  # no first-run banner or telemetry
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, env=env)
    if proc.returncode != 0 or not out.exists():
        raise RuntimeError(
            f"rerun screenshot failed (exit {proc.returncode}): {' '.join(cmd)}\n"
            + (proc.stderr or proc.stdout)[-4000:])
    return out


def pixel_stats(png: Path) -> dict:
    """How much a picture varies: colour count and pixel standard deviation."""
    import matplotlib.image as mpimg

    img = np.asarray(mpimg.imread(str(png)))[..., :3]
    flat = (img.reshape(-1, 3) * 255).astype(np.uint8)
    return {
        "shape": img.shape,
        "colors": int(len(np.unique(flat.view([("", np.uint8)] * 3)))),
        "std": float(flat.std()),
    }


def is_blank(png: Path) -> bool:
    """True for a picture with (almost) nothing on it."""
    s = pixel_stats(png)
    return s["colors"] < 64 or s["std"] < 5.0
