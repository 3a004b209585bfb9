"""A real arm's joint limits, and the arrays every path reads them from.

    q_lo,i ≤ q_i ≤ q_hi,i        position (rad, or m for a prismatic joint)
    |q̇_i| ≤ q̇max_i               velocity (rad/s)
    |τ_i| ≤ τmax_i                torque (N·m)
    a_i                           the deceleration joint i counts on to stop before a position
                                  limit (rad/s²): the viability bound's braking (`schemes.limits`)

A robot holds each as a tuple (one value per joint, a (lo, hi) pair for positions) or None when
it has no such limit; a joint without one (a continuous joint's range, a URDF that leaves a
velocity at 0) holds ±inf. `joint_limits` turns them into the `Limits` record of arrays that the
reference path, the compiled kernels and the metrics read.
"""

from __future__ import annotations

import math
from collections import namedtuple
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from mintorque.exceptions import ConfigError

if TYPE_CHECKING:
    from mintorque.robots.base import Array, Robot

#: the limits as arrays of n: lower, upper (±inf where none), velocity, torque, braking (inf where none)
Limits = namedtuple("Limits", ["lower", "upper", "velocity", "torque", "braking"])

#: the share of the torque left over gravity at q0 that the automatic braking counts on
AUTO_BRAKING_SHARE = 0.5


def joint_limits(robot: Robot) -> Limits:
    """The robot's limits as a `Limits` record of float arrays, ±inf where a limit is undefined."""
    n = robot.n
    inf = np.full(n, np.inf)

    def values(limits: Sequence[float] | None) -> Array:
        return inf.copy() if limits is None else np.array(limits, dtype=float)

    if robot.position_limits is None:
        lower, upper = -inf, inf.copy()
    else:
        pairs = np.array(robot.position_limits, dtype=float).reshape(n, 2)
        lower, upper = np.ascontiguousarray(pairs[:, 0]), np.ascontiguousarray(pairs[:, 1])
    return Limits(
        lower,
        upper,
        values(robot.velocity_limits),
        values(robot.torque_limits),
        values(robot.acceleration_limits),
    )


def defined(limits: Sequence[float] | None) -> bool:
    """Whether a robot's limit of one kind is defined for at least one joint."""
    return limits is not None and any(math.isfinite(v) for v in limits)


def check_values(name: str, values: Sequence[float], n: int, *, infinite: bool = False) -> tuple[float, ...]:
    """One positive value per joint (inf allowed for a joint without the limit when `infinite`)."""
    values = tuple(float(v) for v in values)
    if len(values) != n:
        raise ConfigError(f"robot.{name}: needs {n} values, one per joint, got {len(values)}")
    for v in values:
        if not (v > 0 and (math.isfinite(v) or (infinite and v == math.inf))):
            raise ConfigError(f"robot.{name}: values must be positive and finite, got {list(values)}")
    return values


def check_pairs(values: Sequence[Sequence[float]], n: int) -> tuple[tuple[float, float], ...]:
    """One (lower, upper) pair per joint with lower < upper (±inf for a joint without a range)."""
    if len(values) != n:
        raise ConfigError(
            f"robot.position_limits: needs {n} [lower, upper] pairs, one per joint, got {len(values)}"
        )
    pairs = []
    for i, pair in enumerate(values):
        if len(pair) != 2:
            raise ConfigError(f"robot.position_limits: joint {i + 1} needs [lower, upper], got {list(pair)}")
        lo, hi = float(pair[0]), float(pair[1])
        if math.isnan(lo) or math.isnan(hi) or not lo < hi or lo == math.inf or hi == -math.inf:
            raise ConfigError(
                f"robot.position_limits: joint {i + 1} needs lower < upper, got [{lo:g}, {hi:g}]"
            )
        pairs.append((lo, hi))
    return tuple(pairs)


def auto_braking(robot: Robot, q0: Array) -> tuple[float, ...] | None:
    """a_i = ½ (τmax_i − |g_i(q0)|) / M_ii(q0): half the deceleration joint i's torque limit gives it
    alone at the start configuration, over what gravity takes; 10 % of τmax_i / M_ii(q0) at least.

    None when the arm has no torque limits (the viability bound then has no braking to count on).
    """
    if not defined(robot.torque_limits):
        return None
    assert robot.torque_limits is not None
    tau_max = np.array(robot.torque_limits, dtype=float)
    M, g = robot.M(q0), robot.g(q0)
    spare = np.maximum(tau_max - np.abs(g), 0.1 * tau_max)
    return tuple(float(v) for v in AUTO_BRAKING_SHARE * spare / np.diag(M))


def start_within(robot: Robot, q0: Array) -> None:
    """Refuse a start configuration outside the position limits."""
    if robot.position_limits is None:
        return
    for i, ((lo, hi), q, slides) in enumerate(zip(robot.position_limits, q0, robot.prismatic, strict=True)):
        if not lo <= q <= hi:
            if slides:  # a prismatic joint's start is a length
                raise ConfigError(
                    f"robot.q0: joint {i + 1} starts at {q:.6g} m outside its position limits "
                    f"[{lo:.6g} m, {hi:.6g} m]"
                )
            raise ConfigError(
                f"robot.q0_deg: joint {i + 1} starts at {math.degrees(q):.6g}° outside its position limits "
                f"[{math.degrees(lo):.6g}°, {math.degrees(hi):.6g}°]"
            )
