"""Zenoh key expressions of wmr-slip (mirror of `protocol/src/keys.rs`)."""

from __future__ import annotations

import re

PREFIX = "wmr"
LEAVES = ("sensors", "reference", "torque", "slip", "status", "truth")
_ROBOT_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


def check_robot_id(robot: str) -> str:
    """Returns `robot` if it is a valid robot id (one key chunk, no wildcards), else raises."""
    if not _ROBOT_ID.match(robot):
        raise ValueError(f"invalid robot id {robot!r}: use 1-64 characters of [A-Za-z0-9_-]")
    return robot


def subscription(robot: str | None) -> str:
    """`wmr/<robot>/**`, or `wmr/**` for every robot."""
    return f"{PREFIX}/**" if robot is None else f"{PREFIX}/{check_robot_id(robot)}/**"


def alive(robot: str, who: str) -> str:
    """Key of one liveliness token: `wmr/<robot>/alive/<who>` (`planner`: once its first horizon
    of references is out; `controller/<id>`: while controller `id` serves the robot,
    `controller/*` for any)."""
    return f"{PREFIX}/{check_robot_id(robot)}/alive/{who}"


def liveliness(robot: str | None) -> str:
    """Key expression of every liveliness token of a robot (controllers, planner):
    `wmr/<robot|*>/alive/**`."""
    return f"{PREFIX}/{'*' if robot is None else check_robot_id(robot)}/alive/**"


def split(key: str) -> tuple[str, str] | None:
    """`wmr/<robot>/<leaf...>` -> (robot, leaf), or None for a key outside the scheme."""
    parts = key.split("/", 2)
    if len(parts) != 3 or parts[0] != PREFIX or not parts[1]:
        return None
    return parts[1], parts[2]
