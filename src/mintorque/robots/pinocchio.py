"""Robots computed with Pinocchio's algorithms (the `pin` package).

    M = crba(q),  S = computeCoriolisMatrix(q, q̇),  g = computeGeneralizedGravity(q),
    J = rows of the frame Jacobian (LOCAL_WORLD_ALIGNED),  h = frame classical acceleration at q̈ = 0,
    x = rows of the frame's position.

The rows are `axes` of the frame's 6-vectors (linear x, y, z; angular x, y, z), as Pinocchio
orders them. A pose task, axes (0, 1, 2, 3, 4, 5), adds the orientation: x = (p, log R), J's
angular rows give the frame's angular velocity ω in the world frame, h's the angular acceleration
at q̈ = 0, and the task error of the orientation is log(R_d Rᵀ) (`task_error`, `pin.log3`).

`planar_model` builds the Pinocchio model of a `PlanarArm`, so that the two implementations can
be checked against each other.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mintorque.robots.base import Array, Robot
from mintorque.robots.planar import PlanarArm


def _pin() -> Any:
    import pinocchio

    return pinocchio


def planar_model(arm: PlanarArm) -> tuple[Any, int]:
    """Pinocchio model of a planar arm (revolute z joints along x) and its end-effector frame id."""
    pin = _pin()
    model = pin.Model()
    parent, placement = 0, pin.SE3.Identity()
    for i, (m, l, c, inertia) in enumerate(zip(arm.masses, arm.lengths, arm.com, arm.inertias, strict=True)):
        joint = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{i + 1}")
        body = pin.Inertia(m, np.array([c, 0.0, 0.0]), np.diag([0.0, inertia, inertia]))
        model.appendBodyToJoint(joint, body, pin.SE3.Identity())
        placement, parent = pin.SE3(np.eye(3), np.array([l, 0.0, 0.0])), joint
    frame = model.addFrame(pin.Frame("end_effector", parent, placement, pin.FrameType.OP_FRAME))
    model.gravity.linear[:] = [arm.gravity_vector[0], arm.gravity_vector[1], 0.0]
    if arm.torque_limits is not None:
        model.effortLimit[:] = arm.torque_limits
    return model, frame


#: the axes of a pose task (position and orientation); a position task takes axes below 3
POSE_AXES = (0, 1, 2, 3, 4, 5)


@dataclass
class PinocchioArm(Robot):
    """A Pinocchio model and one of its frames; the task is that frame's position on `axes`
    (0, 1, 2: x, y, z), and with axes 3, 4, 5 its orientation too (a pose task)."""

    model: Any
    frame: int
    axes: tuple[int, ...] = (0, 1, 2)
    name: str = "pinocchio arm"
    torque_limits: tuple[float, ...] | None = None
    velocity_limits: tuple[float, ...] | None = None
    position_limits: tuple[tuple[float, float], ...] | None = None
    acceleration_limits: tuple[float, ...] | None = None
    data: Any = field(init=False, repr=False)
    #: the prepared URDF text the model was built from, if any (a MuJoCo plant loads it too)
    urdf: str | None = field(default=None, init=False, repr=False)
    joint_names: tuple[str, ...] = field(default=(), init=False, repr=False)
    #: the URDF file the arm was loaded from
    source: str | None = field(default=None, init=False, repr=False)
    #: the URDF's joints held fixed (`robot.lock`), each at q = 0, its URDF origin
    locked_joints: tuple[str, ...] = field(default=(), init=False, repr=False)
    #: joints the URDF calls continuous (revolute, without a position limit)
    continuous_joints: tuple[str, ...] = field(default=(), init=False, repr=False)

    def __post_init__(self) -> None:
        self.data = self.model.createData()
        if any(a >= 3 for a in self.axes) and tuple(self.axes) != POSE_AXES:
            raise ValueError(f"axes: rows of the position, or all six (a pose), got {self.axes}")
        self._axes = list(self.axes)
        self._point_axes = [a for a in self.axes if a < 3]
        self._reach: float | None = None

    @classmethod
    def from_planar(cls, arm: PlanarArm) -> PinocchioArm:
        model, frame = planar_model(arm)
        return cls(
            model,
            frame,
            (0, 1),
            f"{arm.describe()} (Pinocchio)",
            arm.torque_limits,
            arm.velocity_limits,
            arm.position_limits,
            arm.acceleration_limits,
        )

    @property
    def n(self) -> int:  # type: ignore[override]
        return int(self.model.nv)

    @property
    def m(self) -> int:  # type: ignore[override]
        return len(self.axes)

    @property
    def position_rows(self) -> int:
        return len(self._point_axes)

    def M(self, q: Array) -> Array:
        """M = crba(q), symmetrised (CRBA fills the upper triangle)."""
        M = _pin().crba(self.model, self.data, q)
        return np.triu(M) + np.triu(M, 1).T

    def S(self, q: Array, qd: Array) -> Array:
        """S = computeCoriolisMatrix(q, q̇)."""
        return np.reshape(_pin().computeCoriolisMatrix(self.model, self.data, q, qd), (self.n, self.n))

    def g(self, q: Array) -> Array:
        return np.array(_pin().computeGeneralizedGravity(self.model, self.data, q))

    def f(self, q: Array) -> Array:
        pin = _pin()
        pin.framesForwardKinematics(self.model, self.data, q)
        placement = self.data.oMf[self.frame]
        if not self.pose:
            return np.array(placement.translation[self._axes])
        return np.concatenate((placement.translation, pin.log3(placement.rotation)))

    def task_error(self, q: Array, x_d: Array) -> Array:
        """x_d − f(q) on the position's rows; log(R_d Rᵀ) on the orientation's (a pose task),
        R_d = exp(r_d): the rotation that takes R to R_d, in the world frame."""
        if not self.pose:
            return np.asarray(x_d) - self.f(q)
        pin = _pin()
        pin.framesForwardKinematics(self.model, self.data, q)
        placement = self.data.oMf[self.frame]
        x_d = np.asarray(x_d, dtype=float)
        R_d = pin.exp3(x_d[3:])
        return np.concatenate((x_d[:3] - placement.translation, pin.log3(R_d @ placement.rotation.T)))

    def J(self, q: Array) -> Array:
        pin = _pin()
        J = pin.computeFrameJacobian(self.model, self.data, q, self.frame, pin.LOCAL_WORLD_ALIGNED)
        return np.reshape(J, (6, self.n))[self._axes]  # one joint: Pinocchio returns a vector

    def h(self, q: Array, qd: Array) -> Array:
        """J̇ q̇: the frame's classical acceleration with q̈ = 0."""
        pin = _pin()
        pin.forwardKinematics(self.model, self.data, q, qd, np.zeros(self.n))
        acc = pin.getFrameClassicalAcceleration(self.model, self.data, self.frame, pin.LOCAL_WORLD_ALIGNED)
        return np.concatenate((acc.linear, acc.angular))[self._axes]

    def joint_positions(self, q: Array) -> Array:
        pin = _pin()
        pin.framesForwardKinematics(self.model, self.data, q)
        points = [self.data.oMi[j].translation for j in range(1, self.model.njoints)]
        points.append(self.data.oMf[self.frame].translation)
        return np.array(points)[:, self._point_axes]

    @property
    def prismatic(self) -> tuple[bool, ...]:
        """Which joints are prismatic (Pinocchio's JointModelP…: PX, PY, PZ, PrismaticUnaligned)."""
        return tuple(
            self.model.joints[j].shortname().startswith("JointModelP") for j in range(1, self.model.njoints)
        )

    def unreachable(self, points: Array) -> int | None:
        """Conservative: a point farther from the first joint than the chain's total length.

        The reach is the sum of the distances between consecutive joint origins and the frame at
        q = 0, plus each prismatic joint's largest travel from 0, max(|q_lo|, |q_hi|) of its
        `position_limits` (without a range there, nothing is unreachable): an upper bound for any
        configuration, so that points beyond it are certainly unreachable.
        """
        pin = _pin()
        if self._reach is None:
            pin.framesForwardKinematics(self.model, self.data, pin.neutral(self.model))
            origins = [np.array(self.data.oMi[j].translation) for j in range(1, self.model.njoints)]
            origins.append(np.array(self.data.oMf[self.frame].translation))
            self._base = origins[0][self._point_axes]
            self._reach = sum(float(np.linalg.norm(b - a)) for a, b in itertools.pairwise(origins))
        ranges = self.position_limits or ((-math.inf, math.inf),) * self.n
        slides = self.prismatic
        travel = sum(max(abs(lo), abs(hi)) for (lo, hi), s in zip(ranges, slides, strict=True) if s)
        reach = self._reach + travel
        # the position's columns of the points (a pose task's points carry the orientation too)
        positions = np.atleast_2d(points)[:, : len(self._point_axes)]
        radius = np.linalg.norm(positions - self._base, axis=1)
        bad = radius >= reach
        return int(np.argmax(bad)) if bad.any() else None

    def describe(self) -> str:
        return self.name
