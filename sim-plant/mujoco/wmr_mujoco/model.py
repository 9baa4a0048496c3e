"""The paper's robot in MJCF: a chassis on a free joint, two torque-driven wheels, a
frictionless caster, one flat floor.

Frames: the chassis body's origin is the axle midpoint at wheel-centre height, x forward,
y to the left. The chassis mass m_c sits d ahead of it with yaw inertia I_c; each wheel (with
its motor) has m_o, I_w about its axle and I_m' about a diameter, where I_m' = max(i_m, i_w/2):
MuJoCo rejects a rigid body with I_w > 2 I_m (the paper's i_m 0.0004 with i_w 0.0016 is no
rigid body), so the paper's robot gets I_m' = 0.0008 (its total yaw inertia grows by
0.0008 kg·m², 0.015 %). Each wheel collides
as a sphere of radius r (one contact point; a cylinder touches at both rims and scrubs in
turns) with sliding friction only (condim 3, no torsional or rolling friction); the caster is
a sphere with condim 1 (frictionless) at `CASTER_X` ahead of the axle, so the wheels carry
38 N each. All three touch the one flat floor through explicit contact pairs (no other
collisions): a pair has its own friction, which the plant sets from the floor map for each
wheel every physics step (`set_wheel_mu`), and its own `solreffriction` (geoms have none).
Contact settings are in `CONTACT`.

Radius scale (`[plant.wheels] radius_scale = [s_l, s_r]`, `sim-plant/src/wheels.rs`): tyre k
is a sphere of rolling radius r·s_k, and the chassis frame sits at the mean of the two
wheel-centre heights h = r (s_l + s_r)/2 (each wheel body r·s_k − h above it, the caster a
sphere of radius h), so that the chassis stands level and its origin stays the axle midpoint
at the height of the wheel centres. The wheels' masses and inertias are unchanged (the Rust
plant keeps I_w too).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .scenario import RobotParams

CASTER_X = 0.7  # caster ahead of the axle [m]: wheel load 0.5 m g (1 − 0.25/0.7) ≈ 37.8 N
GRAVITY = 9.81


@dataclass(frozen=True)
class ContactSettings:
    """The physics options and contact parameters of the model (reported in the README)."""

    timestep: float = 0.00025  # physics step [s]; 4 per 1 ms control period
    integrator: str = "implicitfast"
    cone: str = "elliptic"
    impratio: float = 10.0
    solref: tuple[float, float] = (0.002, 1.0)  # normal: time constant [s], damping ratio
    solimp: tuple[float, ...] = (0.5, 0.9, 0.001, 0.5, 2.0)
    solreffriction: tuple[float, float] = (0.0005, 1.0)  # τ_stick: while the tyre rolls
    slide_accel: float = 20.0  # cap A of the friction rows' reference acceleration [m/s²]
    margin: float = 5e-5  # contact margin [m]: the contact exists before the surfaces touch


CONTACT = ContactSettings()


def _vec(v: tuple[float, ...] | list[float]) -> str:
    return " ".join(repr(float(x)) for x in v)


def wheel_radii(p: RobotParams, radius_scale: tuple[float, float]) -> tuple[float, float]:
    """The true rolling radii [left, right] r·s_k [m]."""
    return (p.r * radius_scale[0], p.r * radius_scale[1])


def mjcf(p: RobotParams, torque_limit: float | None, c: ContactSettings = CONTACT,
         radius_scale: tuple[float, float] = (1.0, 1.0)) -> str:
    """The MJCF text of the robot on a flat floor, its wheels rolling on r·s_k."""
    i_m = max(p.i_m, p.i_w / 2)
    radii = wheel_radii(p, radius_scale)
    h = 0.5 * (radii[0] + radii[1])  # chassis frame height: the axle midpoint
    # Chassis about its own centre: yaw I_c, roll/pitch those of a plate (I_xx + I_yy ≥ I_zz).
    ic = (0.55 * p.i_c, 0.55 * p.i_c, p.i_c)
    ctrl = (f'ctrllimited="true" ctrlrange="{-torque_limit!r} {torque_limit!r}"'
            if torque_limit is not None else 'ctrllimited="false"')
    soft = f'solref="{_vec(c.solref)}" solimp="{_vec(c.solimp)}" margin="{c.margin!r}"'
    wheels = ""
    for side, y, rho in (("left", p.b, radii[0]), ("right", -p.b, radii[1])):
        wheels += f"""
      <body name="wheel_{side}" pos="0 {y!r} {rho - h!r}">
        <joint name="hinge_{side}" type="hinge" axis="0 1 0" damping="0" armature="0"/>
        <inertial pos="0 0 0" mass="{p.m_o!r}" diaginertia="{i_m!r} {p.i_w!r} {i_m!r}"/>
        <geom name="tyre_{side}" type="sphere" size="{rho!r}" contype="0" conaffinity="0"/>
      </body>"""
    return f"""<mujoco model="wmr-paper-robot">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="{c.timestep!r}" integrator="{c.integrator}" cone="{c.cone}"
          impratio="{c.impratio!r}" gravity="0 0 {-GRAVITY!r}"/>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1" contype="0" conaffinity="0"/>
    <body name="chassis" pos="0 0 {h!r}">
      <freejoint name="base"/>
      <inertial pos="{p.d!r} 0 0" mass="{p.m_c!r}" diaginertia="{_vec(ic)}"/>
      <geom name="caster" type="sphere" size="{h!r}" pos="{CASTER_X!r} 0 0"
            contype="0" conaffinity="0"/>{wheels}
    </body>
  </worldbody>
  <contact>
    <pair name="floor_left" geom1="tyre_left" geom2="floor" condim="3" friction="0.8 0.8 0 0 0"
          {soft} solreffriction="{_vec(c.solreffriction)}"/>
    <pair name="floor_right" geom1="tyre_right" geom2="floor" condim="3" friction="0.8 0.8 0 0 0"
          {soft} solreffriction="{_vec(c.solreffriction)}"/>
    <pair name="floor_caster" geom1="caster" geom2="floor" condim="1" {soft}/>
  </contact>
  <actuator>
    <motor name="motor_left" joint="hinge_left" gear="1" {ctrl}/>
    <motor name="motor_right" joint="hinge_right" gear="1" {ctrl}/>
  </actuator>
</mujoco>
"""


@dataclass
class Robot:
    """A compiled model with the ids the plant uses."""

    model: mujoco.MjModel
    data: mujoco.MjData
    chassis: int
    wheels: tuple[int, int]  # body ids, [left, right]
    tyres: tuple[int, int]  # geom ids
    pairs: tuple[int, int]  # contact pair ids, [left, right]
    hinges_qvel: tuple[int, int]  # dof addresses
    floor: int

    def set_wheel_mu(self, mu_l: float, mu_r: float) -> None:
        """The sliding friction of each tyre's contact with the floor [1]."""
        self.model.pair_friction[self.pairs[0], 0:2] = mu_l
        self.model.pair_friction[self.pairs[1], 0:2] = mu_r

    def set_wheel_friction_ref(self, tau_l: float, tau_r: float) -> None:
        """The time constant of each tyre's friction rows [s]."""
        self.model.pair_solreffriction[self.pairs[0], 0] = tau_l
        self.model.pair_solreffriction[self.pairs[1], 0] = tau_r

    def calibrate_tyres(self, radii: tuple[float, float]) -> None:
        """Sizes each tyre sphere so that its rolling radius (centre to contact point, which
        MuJoCo puts midway between the surfaces) is radii[k] [m] at the current contact
        distance."""
        d = self.data
        for c in range(d.ncon):
            con = d.contact[c]
            for g, rho in zip(self.tyres, radii):
                if g in (con.geom1, con.geom2):
                    self.model.geom_size[g, 0] = rho - con.dist / 2

    def wheel_mu(self) -> tuple[float, float]:
        """The sliding friction of each tyre's contact [1]."""
        return (float(self.model.pair_friction[self.pairs[0], 0]),
                float(self.model.pair_friction[self.pairs[1], 0]))


def build(p: RobotParams, torque_limit: float | None, c: ContactSettings = CONTACT,
          radius_scale: tuple[float, float] = (1.0, 1.0)) -> Robot:
    """Compiles the model; the robot stands at the origin, heading +x, at rest."""
    m = mujoco.MjModel.from_xml_string(mjcf(p, torque_limit, c, radius_scale))
    d = mujoco.MjData(m)
    body = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n)  # noqa: E731
    geom = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n)  # noqa: E731
    pair = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_PAIR, n)  # noqa: E731
    dof = lambda n: int(m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)])  # noqa: E731
    return Robot(m, d, body("chassis"), (body("wheel_left"), body("wheel_right")),
                 (geom("tyre_left"), geom("tyre_right")), (pair("floor_left"), pair("floor_right")),
                 (dof("hinge_left"), dof("hinge_right")),
                 geom("floor"))


def add_payload(robot: Robot, mass_kg: float, i_kg_m2: float) -> None:
    """Adds a payload at the chassis's centre of mass (d ahead of the axle): mass, and its yaw
    inertia (half of it about each horizontal axis, like a flat load)."""
    m, d = robot.model, robot.data
    m.body_mass[robot.chassis] += mass_kg
    m.body_inertia[robot.chassis] += np.array([0.5, 0.5, 1.0]) * i_kg_m2
    # mj_setConst recomputes the derived constants (subtree masses, ...) but overwrites the
    # state of `d` with qpos0: keep the state across it.
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state, spec)
    mujoco.mj_setConst(m, d)
    mujoco.mj_setState(m, d, state, spec)
    mujoco.mj_forward(m, d)
