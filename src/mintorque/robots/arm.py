"""`Arm`: the documented constructors of the arms mintorque models, for use from Python.

    Arm.from_urdf(path, frame, lock=...)   any URDF arm, through Pinocchio (a `PinocchioArm`)
    Arm.panda()                            the Franka Panda of `example-robot-data` (a `PinocchioArm`)
    Arm.planar(masses, lengths)            a planar arm of rigid links (a `PlanarArm`)

Each is a thin wrapper over the loaders the experiment files use (`mintorque.robots.urdf`,
`PlanarArm`), with the same checks: a bad input raises `ConfigError` with one line saying what
is wrong. Units throughout: m, kg, kg·m², rad, rad/s, N·m, and m/s² for gravity.

An arm is built without the braking a bounded scheme counts on before a position limit
(`acceleration_limits`, rad/s², none: the viability bound is then the position bound);
experiments set it from the start configuration, `auto_braking(arm, q0)` of
`mintorque.robots.limits` (assigned on a URDF arm, `dataclasses.replace` on a planar one).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Literal, cast

from mintorque.exceptions import ConfigError
from mintorque.robots.limits import check_pairs, check_values
from mintorque.robots.planar import PlanarArm

if TYPE_CHECKING:
    from mintorque.robots.pinocchio import PinocchioArm

#: a limit given to a URDF arm: the URDF's own ("urdf"), none (None), or one value per joint
LimitValues = Literal["urdf"] | Sequence[float] | None
#: a position limit given to a URDF arm: the URDF's, none, or one (lower, upper) pair per joint
LimitPairs = Literal["urdf"] | Sequence[Sequence[float]] | None

Pairs = tuple[tuple[float, float], ...]

#: the task spaces of a URDF arm: the frame's position in 3-D, its x-y, or its pose
SPACES = ("position", "planar", "pose")


def _floats(name: str, values: Sequence[float]) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ConfigError(f"robot.{name}: needs a sequence of numbers, got {values!r}") from None


def _pairs(values: Sequence[Sequence[float]]) -> list[tuple[float, ...]]:
    """One tuple per (lower, upper) pair given (`check_pairs` checks their count and order)."""
    if isinstance(values, str) or not all(hasattr(p, "__len__") and not isinstance(p, str) for p in values):
        raise ConfigError(f"robot.position_limits: needs one [lower, upper] pair per joint, got {values!r}")
    return [_floats("position_limits", pair) for pair in values]


def _with_limits(
    arm: PinocchioArm,
    torque_limits: LimitValues,
    velocity_limits: LimitValues,
    position_limits: LimitPairs,
) -> PinocchioArm:
    """The arm with each limit the URDF's ("urdf"), none (None) or the values given (checked)."""
    given = {
        "torque_limits": torque_limits,
        "velocity_limits": velocity_limits,
        "position_limits": position_limits,
    }
    for key, value in given.items():
        if isinstance(value, str) and value != "urdf":
            raise ConfigError(f"robot.{key}: 'urdf', None or one value per joint, got {value!r}")
    n = arm.n
    if torque_limits is None:
        arm.torque_limits = None
    elif not isinstance(torque_limits, str):
        arm.torque_limits = check_values(
            "torque_limits", _floats("torque_limits", torque_limits), n, infinite=True
        )
    if velocity_limits is None:
        arm.velocity_limits = None
    elif not isinstance(velocity_limits, str):
        speeds = _floats("velocity_limits", velocity_limits)
        arm.velocity_limits = check_values("velocity_limits", speeds, n, infinite=True)
    if position_limits is None:
        arm.position_limits = None
    elif not isinstance(position_limits, str):
        arm.position_limits = check_pairs(_pairs(position_limits), n)
    return arm


class Arm:
    """The constructors of mintorque's arms; every one returns a `mintorque.Robot` that every
    scheme, `CompiledStep` and `simulate` take."""

    def __init__(self) -> None:
        raise TypeError("Arm is a namespace of constructors: Arm.from_urdf, Arm.panda, Arm.planar")

    @staticmethod
    def from_urdf(
        path: str | Path,
        frame: str,
        *,
        space: str = "position",
        lock: Sequence[str] = (),
        gravity: Sequence[float] | None = None,
        torque_limits: LimitValues = "urdf",
        velocity_limits: LimitValues = "urdf",
        position_limits: LimitPairs = "urdf",
        name: str | None = None,
    ) -> PinocchioArm:
        """A URDF arm through Pinocchio: the dynamics of the URDF's movable joints, the task the
        named `frame`'s position.

        path: the URDF file (its visual and collision meshes are not needed, nor read).
        frame: the task frame, a link or frame name of the URDF (the error lists the candidates).
        space: "position" (the frame's x, y, z in m), "planar" (its x, y) or "pose" (position and
            orientation, the rotation vector in rad).
        lock: joints held fixed at q = 0 (e.g. a gripper's fingers); they leave q.
        gravity: the gravity vector in the URDF's base frame (m/s², 3 values); default (0, 0, −9.81).
        torque_limits, velocity_limits: "urdf" (the URDF's effort and velocity limits, N·m and
            rad/s, or m/s for a slide), None (none), or one positive value per movable joint (inf
            for a joint without one).
        position_limits: "urdf" (the URDF's ranges, rad or m), None, or one (lower, upper) pair
            per movable joint (±inf for a joint without one).
        name: what reports call the arm (default: the file's stem, joints and frame).

        Returns a `PinocchioArm` of n = the movable joints left after `lock` (joint_names lists
        them in q's order) and m = 3, 2 or 6 task rows. Raises `ConfigError` for a missing or
        unreadable file, a URDF that is no arm, an unknown frame or joint, or a limit of the wrong
        length or sign.
        """
        from mintorque.robots.urdf import load_urdf

        if space not in SPACES:
            raise ConfigError(f"robot.space: unknown space {space!r} (known: {', '.join(SPACES)})")
        if isinstance(lock, str):
            lock = (lock,)
        arm = load_urdf(path, frame, space, tuple(lock), _gravity(gravity), name)
        return _with_limits(arm, torque_limits, velocity_limits, position_limits)

    @staticmethod
    def panda(
        space: str = "position",
        *,
        gravity: Sequence[float] | None = None,
        torque_limits: LimitValues = "urdf",
        velocity_limits: LimitValues = "urdf",
        position_limits: LimitPairs = "urdf",
    ) -> PinocchioArm:
        """The 7-joint Franka Panda of `example-robot-data`, fingers locked, the task its tool
        centre point `panda_hand_tcp` (`Arm.from_urdf` of `mintorque.robots.urdf.panda_urdf_path()`
        with the same arguments). Its URDF's limits: ±87 N·m (joints 1–4) and ±12 N·m (5–7),
        2.175–2.61 rad/s, and its joint ranges; a ready pose is `mintorque.robots.urdf.PANDA_Q0_DEG`
        (degrees)."""
        from mintorque.robots.urdf import panda

        if space not in SPACES:
            raise ConfigError(f"robot.space: unknown space {space!r} (known: {', '.join(SPACES)})")
        return _with_limits(panda(space, _gravity(gravity)), torque_limits, velocity_limits, position_limits)

    @staticmethod
    def planar(
        masses: Sequence[float],
        lengths: Sequence[float],
        *,
        com: Sequence[float] | None = None,
        inertias: Sequence[float] | None = None,
        gravity: Sequence[float] = (0.0, 0.0),
        torque_limits: Sequence[float] | None = None,
        velocity_limits: Sequence[float] | None = None,
        position_limits: Sequence[Sequence[float]] | None = None,
    ) -> PlanarArm:
        """A planar arm of revolute joints, link i of mass masses[i] (kg) and length lengths[i] (m),
        its task the end effector's x, y (m).

        com: each link's centre of mass from its joint along the link (m; default the middle).
        inertias: each link's moment of inertia about its centre of mass (kg·m²; default a
            uniform rod's, m l²/12).
        gravity: the gravity vector in the plane (m/s²; default none, a horizontal plane).
        torque_limits (N·m), velocity_limits (rad/s): one positive value per joint, or None.
        position_limits: one (lower, upper) pair per joint (rad), or None.

        Returns a `PlanarArm` (`PlanarArm.seed()` is the seed's 3R). Raises `ConfigError` for fewer
        than 2 links, values of the wrong count or sign, or a link without inertia about its joint.
        """
        plane = _floats("gravity", gravity)
        if len(plane) != 2:
            raise ConfigError(f"robot.gravity: needs 2 components for a planar arm, got {len(plane)}")
        return PlanarArm(
            masses=_floats("mass", masses),
            lengths=_floats("length", lengths),
            com=() if com is None else _floats("com", com),
            inertias=() if inertias is None else _floats("inertia", inertias),
            gravity_vector=(plane[0], plane[1]),
            torque_limits=None if torque_limits is None else _floats("torque_limits", torque_limits),
            velocity_limits=None if velocity_limits is None else _floats("velocity_limits", velocity_limits),
            position_limits=None if position_limits is None else cast(Pairs, tuple(_pairs(position_limits))),
        )


def _gravity(gravity: Sequence[float] | None) -> tuple[float, ...] | None:
    return None if gravity is None else _floats("gravity", gravity)
