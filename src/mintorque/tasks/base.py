"""What every task is: a desired end-effector motion x_d(t) with its derivatives, from x0 at rest.

A task gives (x_d, ẋ_d, ẍ_d) at any time t ≥ 0 (vectorised over times in `desired_many`); after
its duration T_f it holds its end point with ẋ_d = ẍ_d = 0 (also inside a preview). Schemes read
it through `reference(t_k, T)`: x_d, ẋ_d, ẍ_d at t_k and ẍ_d at t_k + T. The compiled rollouts
read the same values sampled at t_k = k T_s (`sampled`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from mintorque.exceptions import WorkspaceError
from mintorque.robots.base import Array, Robot
from mintorque.tasks.reference import TaskReference

#: the points of a task's path tested against the robot's workspace, evenly in time (besides the
#: times the task is given at, `Task.given_times`)
REACH_SAMPLES = 2001
#: the most points evaluated at once by the reach check (its memory stays bounded)
REACH_BLOCK = 100_000


def shown(value: float) -> str:
    """A length or time in a message: four decimals, or four digits where it is huge."""
    return f"{value:.4f}" if abs(value) < 1e6 else f"{value:.4g}"


class Task(ABC):
    """A desired motion of the task x = f(q) ∈ R^m, from x0 (where the arm starts, at rest)."""

    name: str
    x0: tuple[float, ...]

    @property
    @abstractmethod
    def duration(self) -> float:
        """T_f: the time at which the motion ends (it holds its end point after)."""

    @property
    @abstractmethod
    def accel(self) -> float:
        """The peak of ‖ẍ_d‖ (or of the profile's s̈), m/s²: a feature of the window policies."""

    @abstractmethod
    def desired_many(self, t: Array) -> tuple[Array, Array, Array]:
        """(x_d, ẋ_d, ẍ_d) at the times t (K), each K × m."""

    @abstractmethod
    def describe(self) -> str:
        """A few words on the path, for pages and messages."""

    def desired(self, t: float) -> tuple[Array, Array, Array]:
        """(x_d, ẋ_d, ẍ_d) at time t."""
        x, xd, xdd = self.desired_many(np.array([float(t)]))
        return x[0], xd[0], xdd[0]

    def reference(self, t: float, T: float = 0.0, steps: int = 1) -> TaskReference:
        """What a scheme needs at t_k: x_d, ẋ_d, ẍ_d at t_k and ẍ_d at t_k + T (`steps` = N > 1:
        at t_k + j T, j = 1 … N, as N rows)."""
        x, xd, xdd = self.desired_many(float(t) + float(T) * np.arange(steps + 1))
        return TaskReference(x[0], xd[0], xdd[0], xdd[1] if steps == 1 else xdd[1:])

    @property
    def end(self) -> Array:
        """Where the motion ends."""
        return self.desired(self.duration)[0]

    def sampled(self, ts: float, count: int) -> tuple[Array, Array, Array]:
        """(x_d, ẋ_d, ẍ_d) at t_k = k T_s, k = 0 … count − 1: the table the compiled rollouts read."""
        return self.desired_many(np.arange(count) * ts)

    @property
    def given_times(self) -> Array:
        """The times at which the task itself is given (a file's rows, the arrivals at waypoints):
        the reach check tests them besides its even grid. Empty by default."""
        return np.empty(0)

    def reach_times(self) -> Array:
        """The times whose points `check_reachable` tests, in order: REACH_SAMPLES evenly over
        [0, T_f] and the task's `given_times` in that span."""
        grid = np.linspace(0.0, self.duration, REACH_SAMPLES)
        given = np.asarray(self.given_times, dtype=float)
        if given.size == 0:
            return grid
        return np.union1d(grid, given[(given >= 0.0) & (given <= self.duration)])

    def when(self, t: float) -> str:
        """When time t is on the path, for a message."""
        return f"t = {shown(t)} s of {shown(self.duration)} s"

    def check_reachable(self, robot: Robot) -> None:
        """Raise WorkspaceError, saying when and where, if the path leaves the robot's workspace at
        one of its `reach_times` (evaluated REACH_BLOCK at a time)."""
        times = self.reach_times()
        for start in range(0, len(times), REACH_BLOCK):
            t = times[start : start + REACH_BLOCK]
            points = self.desired_many(t)[0]
            first = robot.unreachable(points)
            if first is None:
                continue
            coords = ", ".join(shown(v) for v in points[first])
            raise WorkspaceError(
                f"task: the {self.name} path leaves the reachable workspace of the {robot.describe()} "
                f"at {self.when(float(t[first]))}, x = ({coords}) m"
            )


class TimedTask(Task):
    """A task that follows another's time law (`timing`: a profile along its path, or the position
    task of a pose task): its duration T_f and peak acceleration are those of its timing."""

    @property
    @abstractmethod
    def timing(self) -> Any:
        """What times the motion: anything with a `duration` and an `accel`."""

    @property
    def duration(self) -> float:
        return float(self.timing.duration)

    @property
    def accel(self) -> float:
        return float(self.timing.accel)
