"""Rest-to-rest straight lines with a bang-bang speed profile.

From x0 along the unit direction u, length L, peak acceleration A, duration T_f = 2 √(L/A):

    s(t) = ½ A t²                 for 0 ≤ t ≤ T_f/2
    s(t) = L − ½ A (T_f − t)²     for T_f/2 < t ≤ T_f
    s(t) = L, ṡ = s̈ = 0           for t > T_f

    x_d(t) = x0 + s(t) u
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mintorque.compiled import kernel
from mintorque.exceptions import ConfigError, WorkspaceError
from mintorque.robots.base import Array, Robot
from mintorque.tasks.base import REACH_SAMPLES, TimedTask, shown
from mintorque.tasks.reference import TaskReference

#: the seed's paths: direction (1, 1)/√2, 1 m/s² per axis, and their lengths
SEED_DIRECTION = (1.0, 1.0)
SEED_ACCEL = math.sqrt(2.0)
SEED_LENGTHS = {"long": 0.83 * math.sqrt(2.0), "short": 0.2 * math.sqrt(2.0)}


@kernel(error_model="python", fastmath=False)
def bang_bang(t: float, L: float, A: float) -> tuple[float, float, float]:
    """(s, ṡ, s̈) at time t of the profile of length L and peak acceleration A (the table above).

    Compiled, and the one copy: `BangBang` calls it from Python, the compiled rollouts from
    their loop (after changing it, clear the kernels' cache, `src/mintorque/fast/__pycache__`:
    Numba's cache of a kernel does not see a change in a function it calls from another module).
    """
    Tf = 2.0 * math.sqrt(L / A)
    if t <= 0.5 * Tf:
        return 0.5 * A * t * t, A * t, A
    if t <= Tf:
        tau = Tf - t
        return L - 0.5 * A * tau * tau, A * tau, -A
    return L, 0.0, 0.0


def unit_vector(u: Array, key: str) -> Array:
    """u / ‖u‖, scaled by max |u_i| first so that neither 1e308 nor 1e-200 over- or underflows.

    Refused when u is non-finite or zero (all components zero: a direction has no other scale).
    """
    u = np.asarray(u, dtype=float)
    if not np.all(np.isfinite(u)):
        raise ConfigError(f"{key}: must be finite, got {u.tolist()}")
    scale = float(np.max(np.abs(u))) if u.size else 0.0
    if scale == 0.0:
        raise ConfigError(f"{key}: must be a non-zero vector, got {u.tolist()}")
    v = u / scale
    return v / float(np.linalg.norm(v))


@dataclass(frozen=True)
class BangBang:
    """Bang-bang profile s(t) of length L with peak acceleration A."""

    length: float
    accel: float

    def __post_init__(self) -> None:
        for name, value in (("length", self.length), ("accel", self.accel)):
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"task.{name}: must be positive and finite, got {value}")

    @property
    def duration(self) -> float:
        """T_f = 2 √(L/A)."""
        return 2.0 * math.sqrt(self.length / self.accel)

    def __call__(self, t: float) -> tuple[float, float, float]:
        """(s, ṡ, s̈) at time t."""
        s, sd, sdd = bang_bang(float(t), self.length, self.accel)
        return float(s), float(sd), float(sdd)


class BangBangTask(TimedTask):
    """A task timed by a bang-bang profile along its path: T_f and the peak s̈ are the profile's."""

    profile: BangBang

    @property
    def timing(self) -> BangBang:
        return self.profile


@dataclass(frozen=True)
class LineTask(BangBangTask):
    """Straight line x_d(t) = x0 + s(t) u with a bang-bang profile s."""

    x0: tuple[float, ...]
    direction: tuple[float, ...]
    profile: BangBang
    name: str = "line"

    def __post_init__(self) -> None:
        u = np.asarray(self.direction, dtype=float)
        if u.shape != np.shape(self.x0):
            raise ConfigError(f"task.direction: needs {len(self.x0)} components for this robot, got {len(u)}")
        object.__setattr__(self, "direction", tuple(float(v) for v in unit_vector(u, "task.direction")))

    @classmethod
    def from_start(
        cls,
        x0: Array,
        direction: tuple[float, ...] | list[float],
        length: float,
        accel: float,
        name: str = "line",
    ) -> LineTask:
        return cls(tuple(float(v) for v in x0), tuple(direction), BangBang(length, accel), name)

    @classmethod
    def seed(cls, name: str, x0: Array) -> LineTask:
        """The seed's `long` or `short` path from x0."""
        if name not in SEED_LENGTHS:
            raise ConfigError(f"task.path: unknown path {name!r} (known: long, short, line)")
        return cls.from_start(x0, SEED_DIRECTION, SEED_LENGTHS[name], SEED_ACCEL, name)

    @property
    def length(self) -> float:
        return self.profile.length

    @property
    def end(self) -> Array:
        return np.asarray(self.x0) + self.length * np.asarray(self.direction)

    def describe(self) -> str:
        """A few words on the path, for pages and messages."""
        direction = ", ".join(f"{v:.4g}" for v in self.direction)
        return f"a {self.length:.4f} m line ({self.name}) in direction ({direction})"

    def desired(self, t: float) -> tuple[Array, Array, Array]:
        """(x_d, ẋ_d, ẍ_d) at time t."""
        s, sd, sdd = self.profile(t)
        u = np.asarray(self.direction)
        return np.asarray(self.x0) + s * u, sd * u, sdd * u

    def desired_many(self, t: Array) -> tuple[Array, Array, Array]:
        """(x_d, ẋ_d, ẍ_d) at the times t (K), each K × m."""
        profile = np.array([self.profile(float(v)) for v in np.ravel(t)]).reshape(-1, 3)
        u, x0 = np.asarray(self.direction), np.asarray(self.x0)
        return x0 + profile[:, :1] * u, profile[:, 1:2] * u, profile[:, 2:3] * u

    def reference(self, t: float, T: float = 0.0, steps: int = 1) -> TaskReference:
        """What a scheme needs at t_k: x_d, ẋ_d, ẍ_d at t_k and ẍ_d at t_k + T (`steps` = N > 1:
        at t_k + j T, j = 1 … N, as N rows)."""
        x, xd, xdd = self.desired(t)
        if steps == 1:
            return TaskReference(x, xd, xdd, self.desired(t + T)[2])
        return TaskReference(x, xd, xdd, np.array([self.desired(t + j * T)[2] for j in range(1, steps + 1)]))

    def check_reachable(self, robot: Robot, samples: int = REACH_SAMPLES) -> None:
        """Raise WorkspaceError, saying where, if the line leaves the reachable workspace."""
        s = np.linspace(0.0, self.length, samples)
        u = np.asarray(self.direction)
        points = np.asarray(self.x0)[None, :] + s[:, None] * u[None, :]
        first = robot.unreachable(points)
        if first is None:
            return
        lo, hi = (0.0, 0.0) if first == 0 else (s[first - 1], s[first])
        for _ in range(50):  # bisect to the crossing between the last good and first bad sample
            mid = 0.5 * (lo + hi)
            if robot.unreachable(np.asarray(self.x0) + mid * u) is None:
                lo = mid
            else:
                hi = mid
        where = np.asarray(self.x0) + hi * u
        coords = ", ".join(shown(v) for v in where)
        raise WorkspaceError(
            f"task: the line leaves the reachable workspace of the {robot.describe()} "
            f"at s = {shown(hi)} m of {shown(self.length)} m, x = ({coords}) m"
        )
