"""Weighted torque norms written as the (Q, r) of the general solution.

Each previewed time step j contributes a torque that is affine in the decision variable z,
τ_j = Φ_j z + e_j, weighted by ω_j ‖·‖²_{W_j}:

    ½ Σ_j ω_j ‖Φ_j z + e_j‖²_{W_j} = ½ zᵀ Q z + rᵀ z + const,
    Q = Σ_j ω_j Φ_jᵀ W_j Φ_j,     r = Σ_j ω_j Φ_jᵀ W_j e_j.

The weighting W is I (minimum torque norm), M⁻¹ (inverse-inertia weighted) or M⁻²
(squared inverse-inertia weighted), evaluated at each step's own inertia matrix, or the
torque-range weighting of Hollerbach and Suh (IEEE J. Robotics and Automation 3(4), 1987), which
measures each joint's torque in units of its range s_i = τmax_i − τmin_i: diag(1 / s_i²), here
scaled by s_min² so that its largest entry is 1,

    W_B = diag((s_min / s_i)²),

the same minimiser, W_B = I exactly when every range is the same, and cost values on the scale of
W = I. That weighting measures the torque from the middle of its range, τ_c = (τmax + τmin) / 2
(the substitution e_j → e_j − τ_c); mintorque's torque limits are symmetric, |τ_i| ≤ τmax_i, so
τ_c = 0 and s_i = 2 τmax_i. Like every W it weighs τ − g(q) when gravity is compensated.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np

from mintorque.exceptions import ConfigError
from mintorque.robots.base import Array


class Weighting(Enum):
    """W in ‖τ‖²_W = τᵀ W τ: a power of the inertia matrix, W = M⁻ᵏ (k = 0, 1, 2), or the
    torque-range weighting W_B (`B`)."""

    I = 0
    Minv = 1
    Minv2 = 2
    B = 3

    def W(self, M: Array, span: Array | None = None) -> Array:
        """W = I, M⁻¹, M⁻², or W_B = diag((s_min / s_i)²) with s = span = τmax − τmin."""
        if self is Weighting.B:
            if span is None:
                raise ValueError("the torque-range weighting W_B needs the torque ranges")
            return np.diag(range_weights(span) ** 2)
        if self is Weighting.I:
            return np.eye(M.shape[0])
        Minv = np.linalg.inv(M)
        return Minv if self is Weighting.Minv else Minv @ Minv

    @property
    def label(self) -> str:
        return {Weighting.I: "I", Weighting.Minv: "M⁻¹", Weighting.Minv2: "M⁻²", Weighting.B: "W_B"}[self]

    @property
    def needs_torque_limits(self) -> bool:
        """Whether W is made from the robot's torque limits (W_B)."""
        return self is Weighting.B

    @classmethod
    def parse(cls, name: str) -> Weighting:
        """'I', 'Minv', 'Minv2' or 'B'."""
        try:
            return cls[name]
        except KeyError:
            known = ", ".join(w.name for w in cls)
            raise ValueError(f"unknown weighting {name!r} (known: {known})") from None


#: the largest s_max / s_min W_B accepts: its condition (s_max / s_min)² ≤ 1e6 keeps a step's
#: solution to about 1e-9 (measured: 1e-7 at 1e4, 1e-5 at 1e5, and no Cholesky factor at 1e8)
MAX_RANGE_RATIO = 1e3


def range_weights(span: Sequence[float] | Array) -> Array:
    """s_min / s_i of each joint: W_B = diag(w²), the torque in units of its range scaled to the smallest."""
    s = np.asarray(span, dtype=float)
    return s.min() / s


def torque_span(limits: Sequence[float] | Array | None) -> Array | None:
    """τmax − τmin of each joint from symmetric torque limits |τ_i| ≤ τmax_i: 2 τmax; None unless
    every joint has a finite limit (W_B is made from it)."""
    if limits is None:
        return None
    span = 2.0 * np.asarray(limits, dtype=float)
    return span if np.all(np.isfinite(span)) else None


def range_span(limits: Sequence[float] | Array | None, n: int, method: str, missing: str) -> Array:
    """s_i = τmax_i − τmin_i of each of n joints, for W_B = diag((s_min / s_i)²) (`range_weights`):
    ConfigError(missing) without a finite, positive limit on each, and ConfigError when the ranges
    are more than MAX_RANGE_RATIO apart (W_B's conditioning)."""
    span = torque_span(limits)
    if span is None or len(span) != n or not np.all(span > 0):
        raise ConfigError(missing)
    ratio = float(span.max() / span.min())
    if not ratio <= MAX_RANGE_RATIO:
        raise ConfigError(
            f"robot.torque_limits: {method} weights each torque by its range, and these are "
            f"{ratio:.3g} times apart; W_B = diag((s_min / s_i)²) is solvable to double precision for "
            f"ranges within {MAX_RANGE_RATIO:g} of each other"
        )
    return span


@dataclass(frozen=True)
class TorqueStage:
    """One weighted torque in the objective: ω ‖Φ z + e‖²_W."""

    Phi: Array
    e: Array
    W: Array
    omega: float


def torque_objective(stages: Sequence[TorqueStage]) -> tuple[Array, Array]:
    """Q = Σ_j ω_j Φ_jᵀ W_j Φ_j,   r = Σ_j ω_j Φ_jᵀ W_j e_j."""
    size = stages[0].Phi.shape[1]
    Q, r = np.zeros((size, size)), np.zeros(size)
    for s in stages:
        WPhi = s.W @ s.Phi
        Q += s.omega * s.Phi.T @ WPhi
        r += s.omega * WPhi.T @ s.e
    return 0.5 * (Q + Q.T), r  # exact symmetry for the Cholesky factor
