"""A picture of the real Rerun viewer showing a recording, rendered headless (no GPU needed).

`rerun FILE.rrd --headless --screenshot-to OUT.png` captures the first frames, before a
recording of a few MB is drawn (every panel empty, the events panel "Loading"). So this starts
`rerun --headless` (software Vulkan/GL via Mesa; see install.sh) on a free loopback port and
drives it with rerun 0.41's viewer-control API (`rerun.experimental.ViewerClient`): open the
recording, wait until the viewer reports nothing left loading, then capture the whole viewer
until the picture has stopped changing (the panels finish drawing progressively, start-up
notifications fade) and keep that one. Optionally also each view on its own (its content
rectangle only), for checking what a panel shows; a view behind another tab of its container
is not on screen and gets no picture.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path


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


@dataclass
class Capture:
    """What `screenshot` wrote, and how long the viewer took."""

    viewer: Path
    views: dict[str, Path] = field(default_factory=dict)  # view origin -> PNG of that view
    timings: dict[str, float] = field(default_factory=dict)  # seconds: start, load, settle, total


class HeadlessViewer:
    """A `rerun --headless` process of our own and a viewer-control client connected to it."""

    def __init__(self, size: str = "1600x900", timeout_s: float = 60) -> None:
        from rerun.experimental import ViewerClient

        self.port = _free_port()
        self.log = tempfile.TemporaryFile(mode="w+")
        cmd = [rerun_executable(), "--headless", "--window-size", size, "--port", str(self.port),
               "--bind", "127.0.0.1", "--hide-welcome-screen"]
        env = dict(os.environ, RERUN_ANALYTICS="0")  # no first-run banner or telemetry
        # Its own process group: the `rerun` wrapper script and the viewer binary it starts.
        self.proc = subprocess.Popen(cmd, stdout=self.log, stderr=subprocess.STDOUT, env=env,
                                     start_new_session=True)
        end = time.monotonic() + timeout_s
        while True:
            if self.proc.poll() is not None:
                raise RuntimeError(f"headless viewer exited ({self.proc.returncode}):\n{self.tail()}")
            try:
                self.client = ViewerClient(f"rerun+http://127.0.0.1:{self.port}/proxy")
                self.client.get_state()
                return
            except Exception as e:  # not listening yet
                if time.monotonic() > end:
                    self.close()
                    raise RuntimeError(f"headless viewer not answering after {timeout_s} s: {e}\n{self.tail()}")
                time.sleep(0.1)

    def tail(self, n: int = 4000) -> str:
        """The end of the viewer's own log."""
        self.log.seek(0)
        return self.log.read()[-n:]

    def open(self, rrd: Path, timeout_s: float = 120) -> None:
        """Opens a recording and returns once the viewer has nothing left loading."""
        self.client.open(str(Path(rrd).resolve()))
        end = time.monotonic() + timeout_s
        while self.client.get_state().loading:
            if time.monotonic() > end:
                raise TimeoutError(f"{rrd} still loading after {timeout_s} s")
            time.sleep(0.2)

    def settled(self, max_size: int, stable_s: float = 2.5, timeout_s: float = 120) -> bytes:
        """The whole viewer once consecutive frames, over at least `stable_s`, are identical."""
        end = time.monotonic() + timeout_s
        last, since = None, time.monotonic()
        while True:
            png = self.client.take_screenshot(max_size=max_size)
            now = time.monotonic()
            if png != last:
                last, since = png, now
            elif now - since >= stable_s:
                return png
            if now > end:
                raise TimeoutError(f"the viewer kept changing for {timeout_s} s")
            time.sleep(0.3)

    def views(self) -> dict[str, str]:
        """View origin -> view id, of the blueprint on screen (visible views only)."""
        return {v.origin: v.view_id for v in self.client.get_state().views if v.visible}

    def view_png(self, view_id: str) -> bytes:
        """One view's content, at full resolution."""
        return self.client.take_screenshot(view_id)

    def close(self) -> None:
        """Stops the viewer process group started here."""
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        self.log.close()

    def __enter__(self) -> HeadlessViewer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def screenshot(rrd: Path, out: Path, size: str = "1600x900", max_size: int = 1600,
               views_dir: Path | None = None, timeout_s: float = 180) -> Capture:
    """Renders `rrd` in the headless viewer, waits until it is drawn, and writes `out` (longest
    side at most `max_size` px); with `views_dir`, also `<origin with _ for />.png` per view."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.unlink(missing_ok=True)
    t0 = time.monotonic()
    with HeadlessViewer(size) as viewer:
        try:
            t1 = time.monotonic()
            viewer.open(rrd, timeout_s=timeout_s)
            t2 = time.monotonic()
            out.write_bytes(viewer.settled(max_size, timeout_s=timeout_s))
            t3 = time.monotonic()
            cap = Capture(out, timings={"start_s": t1 - t0, "load_s": t2 - t1, "settle_s": t3 - t2})
            if views_dir is not None:
                views_dir.mkdir(parents=True, exist_ok=True)
                for origin, view_id in sorted(viewer.views().items()):
                    p = views_dir / (origin.strip("/").replace("/", "_") + ".png")
                    try:
                        p.write_bytes(viewer.view_png(view_id))
                    except ConnectionError as e:
                        if "not found" not in str(e).lower():
                            raise
                        continue  # a view behind another tab is not on screen: no picture
                    cap.views[origin] = p
        except Exception as e:
            raise RuntimeError(f"rerun screenshot of {rrd} failed: {e}\n{viewer.tail()}") from e
    cap.timings["total_s"] = time.monotonic() - t0
    return cap
