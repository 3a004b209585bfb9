"""The one solver every scheme uses: an equality-constrained linear-quadratic problem."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from mintorque.robots.base import Array


@dataclass(frozen=True)
class LQProblem:
    """min_z ½ zᵀ Q z + rᵀ z   subject to   A z = b   (Q ≻ 0, A of full row rank)."""

    Q: Array
    r: Array
    A: Array
    b: Array

    def cost(self, z: Array) -> float:
        """½ zᵀ Q z + rᵀ z."""
        return float(0.5 * z @ self.Q @ z + self.r @ z)


def solve(problem: LQProblem) -> Array:
    """z = A_Q# (b + A Q⁻¹ r) − Q⁻¹ r,   A_Q# = Q⁻¹ Aᵀ (A Q⁻¹ Aᵀ)⁻¹.

    Q⁻¹ is applied through a Cholesky factor; the (A Q⁻¹ Aᵀ) system is m × m (2m with a preview).
    """
    Q, r, A, b = problem.Q, problem.r, problem.A, problem.b
    factor = scipy.linalg.cho_factor(Q)
    Qinv_r = scipy.linalg.cho_solve(factor, r)
    Qinv_At = scipy.linalg.cho_solve(factor, A.T)
    y = np.linalg.solve(A @ Qinv_At, b + A @ Qinv_r)
    return Qinv_At @ y - Qinv_r
