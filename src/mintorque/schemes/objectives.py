"""Weighted torque norms written as the (Q, r) of the general solution.

Each previewed time step j contributes a torque that is affine in the decision variable z,
τ_j = Φ_j z + e_j, weighted by ω_j ‖·‖²_{W_j}:

    ½ Σ_j ω_j ‖Φ_j z + e_j‖²_{W_j} = ½ zᵀ Q z + rᵀ z + const,
    Q = Σ_j ω_j Φ_jᵀ W_j Φ_j,     r = Σ_j ω_j Φ_jᵀ W_j e_j.

The weighting W is I (minimum torque norm), M⁻¹ (inverse-inertia weighted) or M⁻²
(squared inverse-inertia weighted), evaluated at each step's own inertia matrix.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np

from mintorque.robots.base import Array


class Weighting(Enum):
    """W in ‖τ‖²_W = τᵀ W τ, as a power of the inertia matrix: W = M⁻ᵏ."""

    I = 0
    Minv = 1
    Minv2 = 2

    def W(self, M: Array) -> Array:
        """W = I, M⁻¹ or M⁻²."""
        if self is Weighting.I:
            return np.eye(M.shape[0])
        Minv = np.linalg.inv(M)
        return Minv if self is Weighting.Minv else Minv @ Minv

    @property
    def label(self) -> str:
        return {Weighting.I: "I", Weighting.Minv: "M⁻¹", Weighting.Minv2: "M⁻²"}[self]

    @classmethod
    def parse(cls, name: str) -> Weighting:
        """'I', 'Minv' or 'Minv2'."""
        try:
            return cls[name]
        except KeyError:
            known = ", ".join(w.name for w in cls)
            raise ValueError(f"unknown weighting {name!r} (known: {known})") from None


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
