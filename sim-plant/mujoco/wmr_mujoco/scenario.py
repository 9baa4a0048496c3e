"""The `[plant]` table of a scenario file, as the MuJoCo plant reads it.

Same file and keys as the Rust `wmr-plant` (`sim-plant/src/spec.rs`): `duration_s`, `dt_s`,
`seed`, `[plant.initial]`, `[plant.sensors]`, `[plant.actuator]` (`torque_limit`,
`report_torque`, `torque_sigma`), `[plant.link]` (loss bursts, stamp jitter, latency),
`[plant.wheels]` (`radius_scale`), `[plant.robot]` or `robot_file`, plus `[plant.floor]` (μ
everywhere, rectangular patches on top) and `[plant.payload]`. The fault keys have the
meaning, ranges and defaults (off) of the Rust plant (`docs/sim-faults.md`). `[plant.tyre]` and `[plant.disturbance]` are accepted and ignored (the
floor makes the traction; no disturbance torque is applied). A `[plant.slip]` schedule is
refused: on this plant slip must emerge from the floor. Other top-level tables (`[planner]`,
`[controller]`, ...) belong to the other systems.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from .sensors import SensorSpec, parse_sensors


class ScenarioError(ValueError):
    """A scenario this plant cannot run (unreadable, invalid, or asking for what it refuses)."""


@dataclass(frozen=True)
class RobotParams:
    """The robot (`wmr_model::RobotParams`, the paper's robot by default) [m, kg, kg·m²]."""

    r: float = 0.05
    b: float = 0.15
    d: float = 0.3
    m_c: float = 10.0
    m_o: float = 1.0
    i_c: float = 4.625
    i_w: float = 0.0016
    i_m: float = 0.0004


@dataclass(frozen=True)
class Initial:
    """Initial pose of the axle midpoint and body speeds."""

    x: float = 1.0
    y: float = 0.0
    theta: float = math.pi / 2
    v: float = 1.0
    w: float = 1.0


@dataclass(frozen=True)
class Patch:
    """An axis-aligned rectangle of the floor with its own friction coefficient."""

    name: str
    mu: float
    x: tuple[float, float]
    y: tuple[float, float]


@dataclass(frozen=True)
class Floor:
    """μ everywhere, and patches on top (the last one containing a point wins)."""

    mu: float = 0.8
    patches: tuple[Patch, ...] = ()

    def mu_at(self, x: float, y: float) -> float:
        """The friction coefficient at (x, y) [1]."""
        for p in reversed(self.patches):
            if p.x[0] <= x <= p.x[1] and p.y[0] <= y <= p.y[1]:
                return p.mu
        return self.mu


@dataclass(frozen=True)
class Payload:
    """A mass added on the chassis at its centre of mass at time `at_s`."""

    at_s: float
    mass_kg: float
    i_kg_m2: float = 0.0


MAX_LATENCY_PERIODS = 10_000  # link.latency_periods ≤ this (sim-plant/src/link.rs)
MAX_BURST = 1_000_000  # link.burst_max ≤ this [periods]


@dataclass(frozen=True)
class LinkSpec:
    """`[plant.link]`: what the wire does to the samples (`sim-plant/src/link.rs`); every
    default means "no fault"."""

    loss_prob: float = 0.0  # probability per period that a loss burst starts, in [0, 1)
    burst_max: int = 1  # a burst loses U{1..burst_max} consecutive deliveries
    jitter_s: float = 0.0  # stamp error bound [s], in [0, dt_s)
    latency_periods: int = 0  # the controller receives the sample of period k − N at k

    def is_ideal(self) -> bool:
        """True when the link does nothing to the samples."""
        return self.loss_prob == 0.0 and self.jitter_s == 0.0 and self.latency_periods == 0


@dataclass(frozen=True)
class PlantSpec:
    """Everything the MuJoCo plant needs of a scenario."""

    name: str
    duration_s: float = 20.0
    dt_s: float = 1e-3
    seed: int = 1
    robot: RobotParams = field(default_factory=RobotParams)
    initial: Initial = field(default_factory=Initial)
    sensors: SensorSpec = field(default_factory=SensorSpec)
    torque_limit: float | None = None
    report_torque: bool = False  # the sample carries the torque applied over the last period
    torque_sigma: float = 0.0  # Gaussian σ of that report [N·m]
    link: LinkSpec = field(default_factory=LinkSpec)
    radius_scale: tuple[float, float] = (1.0, 1.0)  # true rolling radius over r, [left, right]
    floor: Floor = field(default_factory=Floor)
    payload: Payload | None = None

    def steps(self) -> int:
        """Periods of the run."""
        return round(self.duration_s / self.dt_s)

    def dt_ns(self) -> int:
        """The period [ns]."""
        return round(self.dt_s * 1e9)

    def with_duration(self, duration_s: float) -> PlantSpec:
        """The same plant run for another duration [s]."""
        if not (math.isfinite(duration_s) and duration_s > 0):
            raise ScenarioError(f"--duration-s {duration_s} must be > 0")
        return replace(self, duration_s=duration_s)


_KNOWN = {"duration_s", "dt_s", "seed", "plant_substeps", "robot", "robot_file", "initial",
          "sensors", "actuator", "link", "wheels", "floor", "payload", "tyre", "disturbance",
          "slip", "base"}


def _sub(plant: dict[str, Any], name: str, keys: set[str]) -> dict[str, Any]:
    """The sub-table `[plant.<name>]` (empty if absent), refusing keys not in `keys`."""
    raw = plant.get(name, {})
    if not isinstance(raw, dict):
        raise ScenarioError(f"[plant.{name}] must be a table, got {raw!r}")
    unknown = set(raw) - keys
    if unknown:
        raise ScenarioError(f"[plant.{name}]: unknown keys {sorted(unknown)}")
    return raw


def _number(raw: dict[str, Any], key: str, default: float, where: str) -> float:
    v = raw.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ScenarioError(f"{where}.{key} must be a number, got {v!r}")
    return float(v)


def _integer(raw: dict[str, Any], key: str, default: int, where: str) -> int:
    v = raw.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int):
        raise ScenarioError(f"{where}.{key} must be an integer, got {v!r}")
    return v


def _link(plant: dict[str, Any], dt_s: float) -> LinkSpec:
    """`[plant.link]`, with the ranges of `LinkSpec::validate` (sim-plant/src/link.rs)."""
    raw = _sub(plant, "link", {"loss_prob", "burst_max", "jitter_s", "latency_periods"})
    spec = LinkSpec(_number(raw, "loss_prob", 0.0, "link"), _integer(raw, "burst_max", 1, "link"),
                    _number(raw, "jitter_s", 0.0, "link"),
                    _integer(raw, "latency_periods", 0, "link"))
    if not (math.isfinite(spec.loss_prob) and 0.0 <= spec.loss_prob < 1.0):
        raise ScenarioError(f"link.loss_prob must be in [0, 1), got {spec.loss_prob}")
    if not 1 <= spec.burst_max <= MAX_BURST:
        raise ScenarioError(f"link.burst_max must be in 1..={MAX_BURST} periods, got {spec.burst_max}")
    if not (math.isfinite(spec.jitter_s) and 0.0 <= spec.jitter_s < dt_s):
        raise ScenarioError(f"link.jitter_s must be in [0, dt_s = {dt_s}) s, got {spec.jitter_s}")
    if not 0 <= spec.latency_periods <= MAX_LATENCY_PERIODS:
        raise ScenarioError(f"link.latency_periods must be in 0..={MAX_LATENCY_PERIODS}, "
                            f"got {spec.latency_periods}")
    return spec


def _radius_scale(plant: dict[str, Any]) -> tuple[float, float]:
    """`[plant.wheels] radius_scale = [l, r]`, each in [0.5, 2] (sim-plant/src/wheels.rs)."""
    raw = _sub(plant, "wheels", {"radius_scale"}).get("radius_scale", [1.0, 1.0])
    if not (isinstance(raw, list) and len(raw) == 2
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in raw)):
        raise ScenarioError(f"wheels.radius_scale must be [left, right], got {raw!r}")
    for side, s in zip(("left", "right"), raw):
        if not (math.isfinite(s) and 0.5 <= s <= 2.0):
            raise ScenarioError(f"wheels.radius_scale ({side}) must be in [0.5, 2], got {s}")
    return float(raw[0]), float(raw[1])


def _table(cls: type, raw: dict[str, Any], where: str) -> Any:
    names = {f.name for f in fields(cls)}
    unknown = set(raw) - names
    if unknown:
        raise ScenarioError(f"{where}: unknown keys {sorted(unknown)}")
    try:
        return cls(**{k: float(v) for k, v in raw.items()})
    except (TypeError, ValueError) as e:
        raise ScenarioError(f"{where}: {e}") from None


def _interval(raw: Any, where: str) -> tuple[float, float]:
    if not (isinstance(raw, list) and len(raw) == 2):
        raise ScenarioError(f"{where}: need [min, max]")
    lo, hi = float(raw[0]), float(raw[1])
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ScenarioError(f"{where}: need finite min < max, got {raw}")
    return lo, hi


def _mu(v: Any, where: str) -> float:
    mu = float(v)
    if not (math.isfinite(mu) and 0 < mu <= 5):
        raise ScenarioError(f"{where}: mu must be in (0, 5], got {v}")
    return mu


def _floor(raw: dict[str, Any]) -> Floor:
    unknown = set(raw) - {"mu", "patches"}
    if unknown:
        raise ScenarioError(f"[plant.floor]: unknown keys {sorted(unknown)}")
    patches = []
    for n, p in enumerate(raw.get("patches", [])):
        where = f"[[plant.floor.patches]] #{n + 1}"
        if set(p) - {"name", "mu", "x", "y"}:
            raise ScenarioError(f"{where}: unknown keys {sorted(set(p) - {'name', 'mu', 'x', 'y'})}")
        patches.append(Patch(str(p.get("name", f"patch{n + 1}")), _mu(p.get("mu"), where),
                             _interval(p.get("x"), f"{where} x"), _interval(p.get("y"), f"{where} y")))
    return Floor(_mu(raw.get("mu", 0.8), "[plant.floor]"), tuple(patches))


def _payload(raw: dict[str, Any]) -> Payload:
    p = _table(Payload, raw, "[plant.payload]")
    if not (p.at_s >= 0 and p.mass_kg > 0 and p.i_kg_m2 >= 0
            and all(map(math.isfinite, (p.at_s, p.mass_kg, p.i_kg_m2)))):
        raise ScenarioError("[plant.payload]: need at_s >= 0, mass_kg > 0, i_kg_m2 >= 0")
    return p


def _sensors(raw: dict[str, Any]) -> SensorSpec:
    try:
        return parse_sensors(raw)
    except ValueError as e:
        raise ScenarioError(str(e)) from None


def _robot(plant: dict[str, Any], base: Path) -> RobotParams:
    raw = plant.get("robot", {})
    if "robot_file" in plant:
        path = base / plant["robot_file"]
        try:
            raw = tomllib.loads(path.read_text())
        except (OSError, tomllib.TOMLDecodeError) as e:
            raise ScenarioError(f"robot_file {path}: {e}") from None
    robot = _table(RobotParams, raw, "[plant.robot]")
    values = [getattr(robot, f.name) for f in fields(robot)]
    if not (all(map(math.isfinite, values)) and robot.r > 0 and robot.b > 0 and robot.m_c > 0
            and robot.m_o >= 0 and robot.i_c >= 0 and robot.i_w > 0 and robot.i_m >= 0):
        raise ScenarioError("[plant.robot]: parameters not physical")
    return robot


def plant_spec(doc: dict[str, Any], name: str, base: Path) -> PlantSpec:
    """The plant of a parsed scenario document; `base` is the directory of its file."""
    plant = doc.get("plant", {})
    unknown = set(plant) - _KNOWN
    if unknown:
        raise ScenarioError(f"[plant]: unknown keys {sorted(unknown)}")
    base_kind = plant.get("base", {}).get("kind", "torque")
    if base_kind != "torque":
        # The Rust plant's velocity base (an inner wheel-speed PI loop, `sim-plant/src/base.rs`)
        # has no MuJoCo counterpart: its motors take torque commands only.
        raise ScenarioError(f"[plant.base] kind = {base_kind!r}: this plant's motors take torque "
                            "commands only (a velocity base is in the Rust plant, wmr-plant "
                            "--base velocity)")
    if plant.get("slip"):
        raise ScenarioError("[plant.slip] prescribes slip ratios; the MuJoCo plant refuses it: "
                            "slip must emerge from the floor ([plant.floor] friction patches)")
    actuator = _sub(plant, "actuator", {"torque_limit", "report_torque", "torque_sigma"})
    limit = actuator.get("torque_limit")
    if limit is not None and not (math.isfinite(float(limit)) and float(limit) > 0):
        raise ScenarioError("actuator.torque_limit must be > 0")
    report = actuator.get("report_torque", False)
    if not isinstance(report, bool):
        raise ScenarioError(f"actuator.report_torque must be true or false, got {report!r}")
    sigma = _number(actuator, "torque_sigma", 0.0, "actuator")
    if not (math.isfinite(sigma) and sigma >= 0):
        raise ScenarioError(f"actuator.torque_sigma must be finite and ≥ 0 N·m, got {sigma}")
    if sigma > 0 and not report:
        raise ScenarioError("actuator.torque_sigma needs actuator.report_torque = true")
    dt_s = float(plant.get("dt_s", 1e-3))
    if not (math.isfinite(dt_s) and 0 < dt_s <= 0.1):
        raise ScenarioError("dt_s must be in (0, 0.1]")
    seed = int(plant.get("seed", 1))
    if not 0 <= seed < 2**64:
        raise ScenarioError(f"seed must be in [0, 2^64), got {seed}")
    spec = PlantSpec(
        name=name,
        duration_s=float(plant.get("duration_s", 20.0)),
        dt_s=dt_s,
        seed=seed,
        robot=_robot(plant, base),
        initial=_table(Initial, plant.get("initial", {}), "[plant.initial]"),
        sensors=_sensors(plant.get("sensors", {})),
        torque_limit=None if limit is None else float(limit),
        report_torque=report,
        torque_sigma=sigma,
        link=_link(plant, dt_s),
        radius_scale=_radius_scale(plant),
        floor=_floor(plant.get("floor", {})),
        payload=_payload(plant["payload"]) if "payload" in plant else None,
    )
    if not (math.isfinite(spec.duration_s) and spec.duration_s > 0 and spec.duration_s / spec.dt_s < 1e8):
        raise ScenarioError("duration_s must be > 0 and < 1e8 steps")
    return spec


def load_scenario(path: Path) -> PlantSpec:
    """The plant of a scenario file, named by its `name` (else the file stem)."""
    try:
        doc = tomllib.loads(Path(path).read_text())
    except OSError as e:
        raise ScenarioError(f"cannot read {path}: {e}") from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"scenario parse error: {e}") from None
    return plant_spec(doc, str(doc.get("name") or Path(path).stem), Path(path).parent)
