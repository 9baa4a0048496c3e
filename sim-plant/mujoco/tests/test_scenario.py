"""Scenario files: the shared ones load (or are refused for their slip schedule, clearly),
floors, patches and payloads as the format says, and the trace has the Rust columns plus
three."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from wmr_mujoco.plant import MujocoPlant
from wmr_mujoco.scenario import Floor, LinkSpec, Patch, ScenarioError, load_scenario, plant_spec
from wmr_mujoco.trace import CSV_HEADER

from conftest import REPO, SCENARIOS

RUST_COLUMNS = "step,t,t_ns,x,y,theta,eta_l,eta_r,omega_l,omega_r,i_l,i_r,tau_l,tau_r"


@pytest.mark.parametrize("path", sorted((REPO / "sim-plant" / "scenarios").glob("*.toml")), ids=lambda p: p.stem)
def test_every_shared_scenario_loads_or_is_refused_for_prescribed_slip(path: Path):
    try:
        spec = load_scenario(path)
    except ScenarioError as e:
        refused_slip = "[plant.slip]" in str(e) and "floor" in str(e)
        refused_base = "[plant.base]" in str(e) and "torque commands only" in str(e)
        assert refused_slip or refused_base, e
        return
    assert spec.steps() > 0 and spec.floor.mu > 0


def test_no_floor_is_uniform_dry_and_later_patches_lie_on_top():
    assert plant_spec({}, "x", Path(".")).floor == Floor(0.8, ())
    doc = {"plant": {"floor": {"mu": 0.7, "patches": [
        {"name": "wet", "mu": 0.3, "x": [0, 2], "y": [0, 2]},
        {"name": "ice", "mu": 0.08, "x": [1, 3], "y": [1, 3]}]},
        "tyre": {"anything": 1}, "disturbance": {"amplitude": [0.1, 0.1]}},
        "planner": {}, "controller": {}, "eval_from_s": 2.0}
    f = plant_spec(doc, "x", Path(".")).floor
    assert f.patches[0] == Patch("wet", 0.3, (0.0, 2.0), (0.0, 2.0))
    assert (f.mu_at(0.5, 0.5), f.mu_at(1.5, 1.5), f.mu_at(2.5, 2.5), f.mu_at(5, 5)) == (0.3, 0.08, 0.08, 0.7)


@pytest.mark.parametrize("plant, why", [
    ({"slip": {"left": [{"from_s": 1, "to_s": 2, "value": 0.2}]}}, "[plant.slip]"),
    ({"floor": {"mu": -1}}, "mu"),
    ({"floor": {"patches": [{"mu": 0.3, "x": [2, 1], "y": [0, 1]}]}}, "min < max"),
    ({"payload": {"at_s": 1, "mass_kg": 0}}, "payload"),
    ({"actuator": {"torque_limit": 0}}, "torque_limit"),
    ({"sensors": {"profile": "perfect"}}, "profile"),
    ({"wheelz": 3}, "unknown"),
    ({"wheels": 3}, "[plant.wheels] must be a table"),
    ({"wheels": {"radius_scale": [1.05]}}, "radius_scale must be [left, right]"),
    ({"wheels": {"radius_scale": [1.0, 2.5]}}, "radius_scale (right) must be in [0.5, 2]"),
    ({"wheels": {"scale": 1.0}}, "unknown"),
    ({"link": {"loss_prob": 1.0}}, "link.loss_prob"),
    ({"link": {"loss_prob": -0.1}}, "link.loss_prob"),
    ({"link": {"burst_max": 0}}, "link.burst_max"),
    ({"link": {"burst_max": 2.5}}, "link.burst_max must be an integer"),
    ({"link": {"jitter_s": 0.001}}, "link.jitter_s"),
    ({"dt_s": 0.01, "link": {"jitter_s": 0.02}}, "link.jitter_s must be in [0, dt_s = 0.01)"),
    ({"link": {"latency_periods": 10_001}}, "link.latency_periods"),
    ({"link": {"latency_periods": -1}}, "link.latency_periods"),
    ({"link": {"drop": 0.1}}, "unknown"),
    ({"actuator": {"torque_sigma": 0.1}}, "needs actuator.report_torque = true"),
    ({"actuator": {"report_torque": 1}}, "report_torque must be true or false"),
    ({"actuator": {"report_torque": True, "torque_sigma": -1.0}}, "torque_sigma"),
    ({"actuator": {"limit": 1.0}}, "unknown"),
    ({"slip": {"left": [{"from_s": 1, "to_s": 2, "value": 0.2, "sine_amplitude": 0.1,
                         "sine_period_s": 1.0}]}}, "[plant.slip]"),
])
def test_refused(plant: dict, why: str):
    with pytest.raises(ScenarioError, match=__import__("re").escape(why)):
        plant_spec({"plant": plant}, "x", Path("."))


def test_the_faults_of_a_real_base_parse_with_the_rust_defaults():
    """`[plant.link]`, `[plant.wheels]`, `[plant.actuator]` report keys (docs/sim-faults.md):
    absent, every fault is off; given, the values as written."""
    off = plant_spec({}, "x", Path("."))
    assert (off.link, off.radius_scale, off.report_torque, off.torque_sigma, off.torque_limit) \
        == (LinkSpec(0.0, 1, 0.0, 0), (1.0, 1.0), False, 0.0, None) and off.link.is_ideal()
    on = plant_spec({"plant": {
        "link": {"loss_prob": 0.02, "burst_max": 3, "jitter_s": 0.002, "latency_periods": 1},
        "dt_s": 0.01, "wheels": {"radius_scale": [1.05, 1]},
        "actuator": {"torque_limit": 1.0, "report_torque": True, "torque_sigma": 0.01}}}, "x", Path("."))
    assert on.link == LinkSpec(0.02, 3, 0.002, 1) and not on.link.is_ideal()
    assert (on.radius_scale, on.torque_limit, on.report_torque, on.torque_sigma) == ((1.05, 1.0), 1.0, True, 0.01)
    wheels = load_scenario(REPO / "sim-plant" / "scenarios" / "calibration-wheels-lab.toml")
    assert wheels.radius_scale == (1.03, 0.98)


def test_payload_adds_mass_at_its_time():
    spec = plant_spec({"plant": {"duration_s": 0.01, "payload": {"at_s": 0.005, "mass_kg": 6.0, "i_kg_m2": 2.3}}},
                      "x", Path("."))
    p = MujocoPlant(spec)
    m0 = float(p.robot.model.body_mass[p.robot.chassis])
    while not p.is_done():
        p.sample()
        p.apply((0.0, 0.0))
    assert p.payload_added and math.isclose(p.robot.model.body_mass[p.robot.chassis], m0 + 6.0)
    assert math.isclose(p.robot.model.body_inertia[p.robot.chassis][2], 4.625 + 2.3)


def test_trace_has_the_rust_columns_then_three(tmp_path: Path):
    assert CSV_HEADER == RUST_COLUMNS + ",v_lat,mu_l,mu_r"
    p = MujocoPlant(load_scenario(SCENARIOS / "dry-circle.toml").with_duration(0.003))
    while not p.is_done():
        p.sample()
        p.apply((9.0, -9.0))
    p.trace.write_csv(tmp_path / "t.csv")
    lines = (tmp_path / "t.csv").read_text().splitlines()
    assert lines[0] == CSV_HEADER and len(lines) == 4
    row = lines[2].split(",")
    assert row[0] == "1" and row[2] == "1000000" and float(row[12]) == 5.0 and float(row[13]) == -5.0
    assert p.saturated_steps == 3
