"""The viewer layout: per robot, the floor (path) view beside the time-series panels.

One run per robot (`/<r>/…`):

    | floor: reference vs actual path, robot pose | errors     | speed v / v_r   |
    |                                             | torques    | turn rate w/w_r |
    |                                             | slip (true | lateral slip    |
    |                                             |  vs est.)  | FWNN, loop, μ   |
    |                                             |            | events (modes)  |

Named runs of one robot (`/<r>/<run>/…`, e.g. the demo's three controllers): one column per
run, side by side, each with the same panels top to bottom (floor, errors, torques, slip,
lateral slip, a tab of speeds / FWNN / loop timing / friction, events), so the runs compare
at a glance and nothing of one run is drawn in another's panel. Several robots get one tab
each.
"""

from __future__ import annotations

from collections.abc import Iterable

import rerun.blueprint as rrb


def _details(r: str) -> list:
    return [
        rrb.TimeSeriesView(name="linear speed v, v_r [m/s]", origin=f"{r}/speed"),
        rrb.TimeSeriesView(name="angular speed w, w_r [rad/s]", origin=f"{r}/turn"),
        rrb.TimeSeriesView(name="FWNN output û [N·m]", origin=f"{r}/fwnn"),
        rrb.TimeSeriesView(name="loop timing [µs]", origin=f"{r}/loop"),
        rrb.TimeSeriesView(name="friction μ under the wheels [1]", origin=f"{r}/friction"),
        rrb.TimeSeriesView(name="wheel speed set-points ω_d [rad/s] (velocity mode)",
                           origin=f"{r}/wheel_speed"),
    ]


def robot_layout(robot: str) -> rrb.Container:
    """The panels of one robot (one run)."""
    r = f"/{robot}"
    floor = rrb.Spatial2DView(name=f"{robot}: floor (x right, y up; μ shaded)", origin=f"{r}/floor")
    middle = rrb.Vertical(
        rrb.TimeSeriesView(name="tracking errors x_e, y_e [m], θ_e [rad]", origin=f"{r}/errors"),
        rrb.TimeSeriesView(name="wheel torques τ_l, τ_r [N·m]", origin=f"{r}/torque"),
        rrb.TimeSeriesView(name="slip ratio: true vs estimated [1]", origin=f"{r}/slip"),
    )
    speed, turn, fwnn, loop, friction, wheel_speed = _details(r)
    right = rrb.Vertical(
        speed, turn,
        rrb.TimeSeriesView(name="lateral slip v_lat: true vs estimated [m/s]", origin=f"{r}/lateral"),
        rrb.Tabs(fwnn, loop, friction, wheel_speed),
        rrb.TextLogView(name="events", origin=f"{r}/events"),
        row_shares=[2, 2, 2, 2, 1.5],
    )
    return rrb.Horizontal(floor, middle, right, column_shares=[2.2, 2, 1.6], name=robot)


def run_column(robot: str, run: str) -> rrb.Container:
    """One run's panels, stacked: the column of `run` in the side-by-side layout."""
    r = f"/{robot}/{run}"
    return rrb.Vertical(
        rrb.Spatial2DView(name=f"{run}: floor", origin=f"{r}/floor"),
        rrb.TimeSeriesView(name=f"{run}: errors x_e, y_e [m], θ_e [rad]", origin=f"{r}/errors"),
        rrb.TimeSeriesView(name=f"{run}: torques [N·m]", origin=f"{r}/torque"),
        rrb.TimeSeriesView(name=f"{run}: slip ratio true vs est. [1]", origin=f"{r}/slip"),
        rrb.TimeSeriesView(name=f"{run}: lateral slip [m/s]", origin=f"{r}/lateral"),
        rrb.Tabs(*_details(r)),
        rrb.TextLogView(name=f"{run}: events", origin=f"{r}/events"),
        row_shares=[2.4, 1.6, 1.6, 1.6, 1.2, 1.4, 1.2],
        name=run,
    )


def runs_layout(robot: str, runs: list[str]) -> rrb.Container:
    """The named runs of one robot side by side, one column each."""
    return rrb.Horizontal(*(run_column(robot, run) for run in runs), name=robot)


def dashboard_blueprint(robots: Iterable[str], runs: Iterable[str] = ()) -> rrb.Blueprint:
    """The whole layout for the robots known so far (one tab each when more than one); with
    `runs`, every robot shows those runs side by side."""
    robots, runs = sorted(set(robots)), list(dict.fromkeys(runs))
    layouts = [runs_layout(r, runs) if runs else robot_layout(r) for r in robots]
    if len(layouts) == 1:
        root = layouts[0]
    elif layouts:
        root = rrb.Tabs(*layouts)
    else:
        root = rrb.Spatial2DView(name="waiting for robots", origin="/")
    return rrb.Blueprint(root, rrb.TimePanel(state="collapsed", timeline="sim_time", play_state="following"),
                         collapse_panels=True)
