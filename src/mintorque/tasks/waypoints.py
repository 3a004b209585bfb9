"""Paths through waypoints: from x0 through P_1 … P_n in order, a minimum-jerk segment per leg.

Leg i goes from P_{i−1} to P_i (P_0 = x0, d_i = P_i − P_{i−1}, L_i = ‖d_i‖) in T_i seconds, at rest
at both ends, along the straight segment with the quintic minimum-jerk time law

    x_d = P_{i−1} + σ(τ) d_i,   σ(τ) = 10 τ³ − 15 τ⁴ + 6 τ⁵,   τ = (t − t_{i−1}) / T_i ∈ [0, 1],

so x_d, ẋ_d and ẍ_d are continuous everywhere (ẍ_d vanishes at every waypoint), and the peak
acceleration of a leg is (10/√3) L_i / T_i². Either every leg has the same peak acceleration A
(`accel`: T_i = √((10/√3) L_i / A)), or the legs share a total `duration` D with that same rule
(T_i = D √L_i / Σ_j √L_j). After the last waypoint x_d stays there, ẋ_d = ẍ_d = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mintorque.exceptions import ConfigError
from mintorque.input_limits import MAX_JOINTS, MAX_MAGNITUDE
from mintorque.robots.base import Array
from mintorque.tasks.base import Task

#: the peak of σ'' over [0, 1]: 10/√3
PEAK_SIGMA_DD = 10.0 / math.sqrt(3.0)
#: the most waypoints of a path
MAX_WAYPOINTS = 10 * MAX_JOINTS


#: a leg shorter than this (relative to the waypoint's distance from the origin, at least 1 m) is no
#: leg: the waypoint repeats the point before it, the start typed to a few digits among them
ZERO_LEG = 1e-9


@dataclass(frozen=True)
class WaypointsTask(Task):
    """Minimum-jerk legs through the waypoints, one after the other (the module's equations)."""

    x0: tuple[float, ...]
    points: tuple[tuple[float, ...], ...]
    times: tuple[float, ...]  # T_i of each leg
    name: str = "waypoints"

    @classmethod
    def from_start(
        cls, x0: Array, points: list[list[float]], accel: float | None = None, duration: float | None = None
    ) -> WaypointsTask:
        """The legs' times from a peak acceleration `accel` or a total `duration` (exactly one)."""
        m = len(x0)
        if not points:
            raise ConfigError("task.points: needs at least one waypoint")
        if len(points) > MAX_WAYPOINTS:
            raise ConfigError(f"task.points: at most {MAX_WAYPOINTS} waypoints, got {len(points)}")
        path = [np.asarray(x0, dtype=float)]
        for i, point in enumerate(points):
            p = np.asarray(point, dtype=float)
            if p.shape != (m,):
                raise ConfigError(f"task.points: waypoint {i + 1} needs {m} coordinates, got {len(point)}")
            if not np.all(np.isfinite(p)) or np.any(np.abs(p) > MAX_MAGNITUDE):
                raise ConfigError(f"task.points: waypoint {i + 1} must be finite, got {list(point)}")
            gap = float(np.linalg.norm(p - path[-1]))
            if not gap > ZERO_LEG * max(1.0, float(np.linalg.norm(p))):
                where = "the start point f(q0)" if i == 0 else f"waypoint {i}"
                raise ConfigError(f"task.points: waypoint {i + 1} repeats {where} (a leg of {gap:.3g} m)")
            path.append(p)
        lengths = np.linalg.norm(np.diff(np.array(path), axis=0), axis=1)
        if (accel is None) == (duration is None):
            raise ConfigError("task.accel or task.duration: give one of them for waypoints")
        if accel is not None:
            times = np.sqrt(PEAK_SIGMA_DD * lengths / accel)
        else:
            assert duration is not None
            times = duration * np.sqrt(lengths) / np.sqrt(lengths).sum()
        if not np.all(np.isfinite(times) & (times > 0)):
            raise ConfigError("task.accel or task.duration: the legs' times are not positive and finite")
        return cls(
            tuple(float(v) for v in x0),
            tuple(tuple(float(v) for v in p) for p in path[1:]),
            tuple(float(v) for v in times),
        )

    @property
    def duration(self) -> float:
        return float(sum(self.times))

    @property
    def accel(self) -> float:
        lengths = np.linalg.norm(np.diff(np.array([self.x0, *self.points]), axis=0), axis=1)
        return float(np.max(PEAK_SIGMA_DD * lengths / np.asarray(self.times) ** 2))

    @property
    def given_times(self) -> Array:
        """The times the path reaches its waypoints, t_1 … t_n."""
        return np.cumsum(self.times)

    def when(self, t: float) -> str:
        at = np.flatnonzero(self.given_times == t)
        return super().when(t) + (f" (at waypoint {at[0] + 1})" if at.size else "")

    def describe(self) -> str:
        return f"{len(self.points)} waypoints in {self.duration:.3f} s ({self.name})"

    def profile(self, t: Array) -> tuple[np.ndarray, Array, Array, Array, np.ndarray]:
        """(leg, σ, σ̇, σ̈, done) at the times t: the leg each time falls in (0-based), the time
        law's value and its first two time derivatives there, and whether the path has ended."""
        t = np.ravel(np.asarray(t, dtype=float))
        starts = np.concatenate(([0.0], np.cumsum(self.times)))
        leg = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(self.times) - 1)
        T = np.asarray(self.times)[leg]
        tau = np.clip((t - starts[leg]) / T, 0.0, 1.0)
        done = t >= starts[-1]
        sigma = np.where(done, 1.0, tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2))
        sigma_d = np.where(done, 0.0, 30.0 * tau**2 * (1.0 - tau) ** 2 / T)
        sigma_dd = np.where(done, 0.0, 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / T**2)
        return leg, sigma, sigma_d, sigma_dd, done

    def desired_many(self, t: Array) -> tuple[Array, Array, Array]:
        leg, sigma, sigma_d, sigma_dd, done = self.profile(t)
        corners = np.array([self.x0, *self.points])
        d = corners[leg + 1] - corners[leg]
        x = np.where(done[:, None], corners[-1], corners[leg] + sigma[:, None] * d)
        return x, sigma_d[:, None] * d, sigma_dd[:, None] * d
