"""The viewer layout: per robot, the floor (path) view beside the time-series panels.

    | floor: reference vs actual path, robot pose | errors     | speed v / v_r   |
    |                                             | torques    | turn rate w/w_r |
    |                                             | slip (true | FWNN output     |
    |                                             |  vs est.)  | loop timing     |
    |                                             |            | events (modes)  |

Several robots get one tab each.
"""

from __future__ import annotations

from collections.abc import Iterable

import rerun.blueprint as rrb


def robot_layout(robot: str) -> rrb.Container:
    """The panels of one robot."""
    r = f"/{robot}"
    floor = rrb.Spatial2DView(name=f"{robot}: floor (x right, y up)", origin=f"{r}/floor")
    middle = rrb.Vertical(
        rrb.TimeSeriesView(name="tracking errors x_e, y_e, θ_e", origin=f"{r}/errors"),
        rrb.TimeSeriesView(name="wheel torques τ_l, τ_r", origin=f"{r}/torque"),
        rrb.TimeSeriesView(name="slip: true vs estimated", origin=f"{r}/slip"),
    )
    right = rrb.Vertical(
        rrb.TimeSeriesView(name="linear speed", origin=f"{r}/speed"),
        rrb.TimeSeriesView(name="angular speed", origin=f"{r}/turn"),
        rrb.TimeSeriesView(name="FWNN output û", origin=f"{r}/fwnn"),
        rrb.TimeSeriesView(name="loop timing", origin=f"{r}/loop"),
        rrb.TextLogView(name="events", origin=f"{r}/events"),
        row_shares=[2, 2, 2, 2, 1.5],
    )
    return rrb.Horizontal(floor, middle, right, column_shares=[2.2, 2, 1.6], name=robot)


def dashboard_blueprint(robots: Iterable[str]) -> rrb.Blueprint:
    """The whole layout for the robots known so far (one tab each when more than one)."""
    robots = sorted(set(robots))
    if len(robots) == 1:
        root = robot_layout(robots[0])
    elif robots:
        root = rrb.Tabs(*(robot_layout(r) for r in robots))
    else:
        root = rrb.Spatial2DView(name="waiting for robots", origin="/")
    return rrb.Blueprint(root, rrb.TimePanel(state="collapsed", timeline="sim_time", play_state="following"), collapse_panels=True)
