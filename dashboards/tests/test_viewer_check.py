"""The screenshot check fails on empty panels: the real headless viewer showing a recording
with the dashboard's blueprint and series styles but no samples.

The viewer's chrome alone is "not blank" by pixel statistics; the panel check finds no series
drawn and no robot on the floor. (The live test runs the same check on the live recording.)
"""

from __future__ import annotations

from wmr_dashboard.pixels import pixel_stats
from wmr_dashboard.screenshot import screenshot
from wmr_dashboard.viewer_check import PANELS, empty_recording, floor_marker, not_drawn, panel_report

ROBOT = "r1"


def test_empty_panels_fail_the_check(tmp_path):
    rrd = empty_recording(tmp_path / "empty.rrd", ROBOT)
    cap = screenshot(rrd, tmp_path / "empty.png", views_dir=tmp_path / "views")
    assert {f"/{ROBOT}/{p}" for p in PANELS} <= set(cap.views), cap.views
    report = panel_report(cap.views, ROBOT)
    every = [f"{p}/{s}" for p, ss in PANELS.items() for s in ss]
    assert sorted(not_drawn(report)) == sorted(every), report
    assert all(c == 0 for ss in report.values() for c in ss.values()), report
    assert floor_marker(cap.views[f"/{ROBOT}/floor"]) is None
    print("empty recording:", pixel_stats(cap.viewer), cap.timings)
