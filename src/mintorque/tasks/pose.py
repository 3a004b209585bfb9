"""A pose task: a task of the frame's position with its orientation held or turning.

For an arm whose task is the frame's pose (`Robot.pose`: x = (p, r), r the rotation vector of the
frame's rotation), the desired motion is the position task's, with the orientation held at R_d =
exp(r_d), the start orientation:

    x_d = (p_d, r_d),   ẋ_d = (ṗ_d, ω_d) = (ṗ_d, 0),   ẍ_d = (p̈_d, 0).

The velocity and acceleration rows of the orientation are the angular velocity ω_d and its rate
(what J q̇ and J q̈ + h give on those rows, world frame), not the derivatives of r_d.

Waypoints may also turn the frame (`turns`): waypoint i has the orientation R_i = exp(ρ_i) R_0,
ρ_i the rotation from the start orientation R_0, in world axes. Leg i turns from R_{i−1} to R_i
about the fixed world axis of φ_i = log(R_i R_{i−1}ᵀ) (the shorter way, ‖φ_i‖ ≤ π) with the leg's
own time law σ(t) of the position (`WaypointsTask.profile`), so position and orientation arrive
together:

    R_d = exp(σ φ_i) R_{i−1},   ω_d = σ̇ φ_i,   ω̇_d = σ̈ φ_i,

and R_d stays at the last waypoint's orientation after the end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from mintorque.exceptions import ConfigError
from mintorque.input_limits import MAX_MAGNITUDE
from mintorque.robots.base import Array, Robot
from mintorque.tasks.base import Task, TimedTask
from mintorque.tasks.waypoints import WaypointsTask

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation


@dataclass(frozen=True)
class PoseTask(TimedTask):
    """The position task `position` (x0, its start, is a position) with the orientation held at
    the rotation vector `rotation` (r_d, rad, in the world frame), or, for waypoints, turning to
    exp(ρ_i) R_0 at waypoint i, ρ_i = `turns[i]` (rad, world axes; the module's equations)."""

    position: Task
    rotation: tuple[float, float, float]
    turns: tuple[tuple[float, float, float], ...] = ()
    #: R_0 … R_n and φ_1 … φ_n (`orientations`, `legs`), made once
    _orientations: Rotation = field(init=False, repr=False, compare=False)
    _legs: Array = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if len(self.rotation) != 3 or not all(math.isfinite(v) for v in self.rotation):
            raise ConfigError(
                f"task: an orientation needs a finite rotation vector, got {list(self.rotation)}"
            )
        object.__setattr__(self, "rotation", tuple(float(v) for v in self.rotation))
        if self.turns:
            self._check_turns()
        object.__setattr__(self, "turns", tuple(tuple(float(v) for v in turn) for turn in self.turns))
        from scipy.spatial.transform import Rotation  # SciPy's spatial module: only for pose tasks

        start = Rotation.from_rotvec(self.rotation)
        R = Rotation.concatenate([start, *(Rotation.from_rotvec(turn) * start for turn in self.turns)])
        object.__setattr__(self, "_orientations", R)
        object.__setattr__(self, "_legs", (R[1:] * R[:-1].inv()).as_rotvec())

    def _check_turns(self) -> None:
        """The turns are for waypoints, one finite rotation vector per waypoint."""
        if not isinstance(self.position, WaypointsTask):
            raise ConfigError("task.orientation: only for path = 'waypoints'")
        if len(self.turns) != len(self.position.points):
            raise ConfigError(
                f"task.orientation: needs one rotation per waypoint ({len(self.position.points)}), "
                f"got {len(self.turns)}"
            )
        for i, turn in enumerate(self.turns):
            if len(turn) != 3 or not all(math.isfinite(v) and abs(v) <= MAX_MAGNITUDE for v in turn):
                raise ConfigError(
                    f"task.orientation: waypoint {i + 1} needs a finite rotation vector [rx, ry, rz] (rad), "
                    f"got {list(turn)}"
                )

    def orientations(self) -> Rotation:
        """R_0, R_1, … R_n: the start orientation and the orientation at each waypoint."""
        return self._orientations

    def legs(self) -> Array:
        """φ_i = log(R_i R_{i−1}ᵀ) of each leg (n × 3, world axes, ‖φ_i‖ ≤ π)."""
        return self._legs

    @property
    def name(self) -> str:  # type: ignore[override]
        return self.position.name

    @property
    def x0(self) -> tuple[float, ...]:  # type: ignore[override]
        """The start position (the orientation is `rotation`)."""
        return tuple(self.position.x0)

    @property
    def timing(self) -> Task:
        return self.position

    def describe(self) -> str:
        if self.turns:
            return f"{self.position.describe()}, turning to {len(self.turns)} orientations"
        return f"{self.position.describe()}, orientation held"

    def desired_many(self, t: Array) -> tuple[Array, Array, Array]:
        """(x_d, ẋ_d, ẍ_d) at the times t (K), each K × (m + 3): the position's, then r_d, ω_d, ω̇_d
        (r_d held and ω_d = ω̇_d = 0 without turns)."""
        x, xd, xdd = self.position.desired_many(t)
        K = x.shape[0]
        if not self.turns:
            r = np.broadcast_to(np.asarray(self.rotation), (K, 3))
            zeros = np.zeros((K, 3))
            return np.hstack((x, r)), np.hstack((xd, zeros)), np.hstack((xdd, zeros))
        assert isinstance(self.position, WaypointsTask)
        leg, sigma, sigma_d, sigma_dd, _ = self.position.profile(t)
        phi = self.legs()[leg]
        from scipy.spatial.transform import Rotation

        R = Rotation.from_rotvec(sigma[:, None] * phi) * self.orientations()[leg]
        omega, omega_d = sigma_d[:, None] * phi, sigma_dd[:, None] * phi
        return np.hstack((x, R.as_rotvec())), np.hstack((xd, omega)), np.hstack((xdd, omega_d))

    def check_reachable(self, robot: Robot) -> None:
        """The position task's check (any orientation is taken as reachable)."""
        self.position.check_reachable(robot)
