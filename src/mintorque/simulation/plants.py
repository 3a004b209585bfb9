"""Plants: what turns the scheme's command into the next state.

`IdealPlant` is the model itself, integrated exactly as the schemes assume:
q_{k+1} = q_k + q̇_k T_s + ½ q̈_k T_s², q̇_{k+1} = q̇_k + q̈_k T_s.

`MujocoPlant` is a physics engine: the torque τ_k is held for one sample while MuJoCo
integrates the arm's own dynamics (RK4, `substeps` steps per sample, contacts off), and the
scheme reads the next state back from MuJoCo. Planar arms become generated MJCF; URDF arms
load the same prepared URDF that built their Pinocchio model.
"""

from __future__ import annotations

import functools
from typing import Any, Protocol

import numpy as np

from mintorque.exceptions import ConfigError
from mintorque.input_limits import check_substeps
from mintorque.robots.base import Array, Robot
from mintorque.robots.pinocchio import PinocchioArm
from mintorque.robots.planar import PlanarArm

PLANTS = ("ideal", "mujoco")


class Plant(Protocol):
    """The arm being controlled: reset to rest, report the state, advance one sample."""

    name: str

    def reset(self, q0: Array) -> None: ...

    def state(self) -> tuple[Array, Array]: ...

    def advance(self, tau: Array, qdd: Array, ts: float) -> None: ...


def integrate(q: Array, qd: Array, qdd: Array, ts: float) -> tuple[Array, Array]:
    """The schemes' integration of one sample: q + q̇ T_s + ½ q̈ T_s², q̇ + q̈ T_s."""
    return q + qd * ts + 0.5 * qdd * ts**2, qd + qdd * ts


class IdealPlant:
    """The schemes' own model and integration (`integrate`)."""

    name = "ideal"

    def reset(self, q0: Array) -> None:
        self.q: Array = np.array(q0, dtype=float)
        self.qd: Array = np.zeros(len(q0))

    def state(self) -> tuple[Array, Array]:
        return self.q, self.qd

    def advance(self, tau: Array, qdd: Array, ts: float) -> None:
        self.q, self.qd = integrate(self.q, self.qd, qdd, ts)


def planar_mjcf(arm: PlanarArm, timestep: float) -> str:
    """MJCF of a planar arm: hinge joints about z, link i along its body's x axis."""
    bodies, closing = [], []
    for i, (m, l, c, inertia) in enumerate(zip(arm.masses, arm.lengths, arm.com, arm.inertias, strict=True)):
        pos = "0 0 0" if i == 0 else f"{arm.lengths[i - 1]!r} 0 0"
        # a rod along x: no inertia about its own axis (MuJoCo needs a positive floor), I about y and z
        rod, inertia = 1e-12, max(inertia, 1e-12)
        bodies.append(
            f'<body name="link{i + 1}" pos="{pos}">'
            f'<joint name="joint{i + 1}" type="hinge" axis="0 0 1"/>'
            f'<inertial pos="{c!r} 0 0" mass="{m!r}" diaginertia="{rod!r} {inertia!r} {inertia!r}"/>'
            f'<geom type="capsule" fromto="0 0 0 {l!r} 0 0" size="0.02" contype="0" conaffinity="0" '
            'mass="0"/>'
        )
        closing.append("</body>")
    gx, gy = arm.gravity_vector
    return (
        '<mujoco model="planar_arm"><compiler angle="radian" inertiafromgeom="false"/>'
        f'<option timestep="{timestep!r}" integrator="RK4" gravity="{gx!r} {gy!r} 0">'
        '<flag contact="disable"/></option>'
        f"<worldbody>{''.join(bodies)}{''.join(closing)}</worldbody></mujoco>"
    )


def urdf_mjcf_options(urdf: str, timestep: float, gravity: Array) -> str:
    """The prepared URDF with MuJoCo's compiler options: keep links apart, take inertias as given."""
    extension = (
        '<mujoco><compiler angle="radian" fusestatic="false" discardvisual="true" balanceinertia="false" '
        'inertiafromgeom="false"/></mujoco>'
    )
    return urdf.replace(">", ">" + extension, 1) if urdf.lstrip().startswith("<robot") else urdf


def _ignore_warning(message: str) -> None:
    """MuJoCo's warning callback: nothing printed, nothing logged."""


def _one_line(error: Exception) -> str:
    return " ".join(line.strip() for line in str(error).splitlines() if line.strip()).removeprefix("Error: ")


@functools.singledispatch
def mujoco_model(robot: Robot, dt: float) -> tuple[Any, np.ndarray]:
    """MuJoCo's model of `robot` with the time step dt, and the index of each of the arm's joints
    in MuJoCo's q and q̇: one adapter per kind of robot, registered below."""
    raise ConfigError(f"control.plant: no MuJoCo model for {robot.describe()}")


@mujoco_model.register
def _(robot: PlanarArm, dt: float) -> tuple[Any, np.ndarray]:
    import mujoco

    try:
        model = mujoco.MjModel.from_xml_string(planar_mjcf(robot, dt))
    except ValueError as error:
        raise ConfigError(f"control.plant: MuJoCo cannot load this arm: {_one_line(error)}") from None
    return model, np.arange(robot.n)


@mujoco_model.register
def _(robot: PinocchioArm, dt: float) -> tuple[Any, np.ndarray]:
    import mujoco

    if robot.urdf is None:
        raise ConfigError(f"control.plant: no MuJoCo model for {robot.describe()} (it has no URDF)")
    gravity = np.asarray(robot.model.gravity.linear)
    spec = urdf_mjcf_options(robot.urdf, dt, gravity)
    try:
        model = mujoco.MjModel.from_xml_string(spec)
    except ValueError as error:
        raise ConfigError(f"control.plant: MuJoCo cannot load this robot: {_one_line(error)}") from None
    model.opt.timestep = dt
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.opt.gravity[:] = gravity
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    missing = [name for name in robot.joint_names if name not in names]
    if missing or model.nv != robot.n:
        raise ConfigError(f"control.plant: MuJoCo's model of this robot has other joints ({missing})")
    return model, np.array([model.jnt_dofadr[names.index(name)] for name in robot.joint_names])


class MujocoPlant:
    """MuJoCo integrating the arm under the applied joint torque (held for one sample)."""

    name = "mujoco"

    def __init__(self, robot: Robot, ts: float, substeps: int = 10) -> None:
        import mujoco

        # MuJoCo's own warnings (an unstable simulation) would be printed and logged to a file in
        # the working folder; a run that goes unstable is reported as diverged instead
        mujoco.set_mju_user_warning(_ignore_warning)
        self._mj = mujoco
        check_substeps(substeps)
        self.substeps = substeps
        dt = ts / substeps
        self.model, self._index = mujoco_model(robot, dt)
        self.data = mujoco.MjData(self.model)

    def reset(self, q0: Array) -> None:
        self._mj.mj_resetData(self.model, self.data)
        self.data.qpos[self._index] = q0
        self.data.qvel[:] = 0.0
        self._mj.mj_forward(self.model, self.data)

    def state(self) -> tuple[Array, Array]:
        return np.array(self.data.qpos[self._index]), np.array(self.data.qvel[self._index])

    def advance(self, tau: Array, qdd: Array, ts: float) -> None:
        self.data.qfrc_applied[:] = 0.0
        self.data.qfrc_applied[self._index] = tau
        for _ in range(self.substeps):
            self._mj.mj_step(self.model, self.data)

    def inertia(self, q: Array) -> Array:
        """MuJoCo's joint-space inertia at q (for checks against the model)."""
        self.data.qpos[self._index] = q
        self._mj.mj_forward(self.model, self.data)
        full = np.zeros((self.model.nv, self.model.nv))
        self._mj.mj_fullM(self.model, self.data, full)
        return full[np.ix_(self._index, self._index)]


def make_plant(kind: str, robot: Robot, ts: float, substeps: int = 10) -> Any:
    """'ideal' or 'mujoco'."""
    if kind == "ideal":
        return IdealPlant()
    if kind == "mujoco":
        return MujocoPlant(robot, ts, substeps)
    raise ConfigError(f"control.plant: unknown plant {kind!r} (known: {', '.join(PLANTS)})")
