"""The one solver every scheme uses: an equality-constrained linear-quadratic problem; and the same
problem with bounds, the one type every bounded step of the reference path solves (ProxSuite)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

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
    import scipy.linalg  # imported on first use, not with the package

    Q, r, A, b = problem.Q, problem.r, problem.A, problem.b
    factor = scipy.linalg.cho_factor(Q)
    Qinv_r = scipy.linalg.cho_solve(factor, r)
    Qinv_At = scipy.linalg.cho_solve(factor, A.T)
    y = np.linalg.solve(A @ Qinv_At, b + A @ Qinv_r)
    return Qinv_At @ y - Qinv_r


# --- with bounds: the same objective and task, and inequality rows (ProxSuite) -------------------

#: ProxSuite's absolute tolerance on the residuals of every bounded problem
QP_EPS = 1e-10
#: ρ of ½ ρ ‖A z − b‖², the cost that replaces a task that cannot hold, relative to max |H| (≥ 1)
SLACK_WEIGHT = 1e4


@dataclass(frozen=True)
class BoundedLQ(LQProblem):
    """The `LQProblem` with bounds: min_z ½ zᵀ Q z + rᵀ z subject to A z = b and l ≤ C z ≤ u
    (l, u may be ±inf)."""

    C: Array
    l: Array
    u: Array

    def relaxed(self) -> BoundedLQ:
        """The task A z = b moved into the cost, ½ ρ ‖A z − b‖² with ρ = SLACK_WEIGHT max(1, max |Q|):
        Q + ρ AᵀA and r − ρ Aᵀb, the bounds kept, no equality rows."""
        rho = SLACK_WEIGHT * max(1.0, float(np.abs(self.Q).max()))
        Q = self.Q + rho * self.A.T @ self.A
        r = self.r - rho * self.A.T @ self.b
        nz = self.Q.shape[0]
        return BoundedLQ(Q, r, np.zeros((0, nz)), np.zeros(0), self.C, self.l, self.u)

    def residual(self, z: Array) -> float:
        """‖A z − b‖: how far z is from the task."""
        return float(np.linalg.norm(self.b - self.A @ z))

    def violation(self, z: Array) -> float:
        """The largest violation of a bound, max(l − C z, C z − u, 0)."""
        Cz = self.C @ z
        return float(max(0.0, np.max(self.l - Cz, initial=0.0), np.max(Cz - self.u, initial=0.0)))


@dataclass(frozen=True)
class QPSettings:
    """How a bounded problem is solved: ProxSuite's relative tolerance and iterations (None: its
    default); its first guess, "none" (ProxSuite's NO_INITIAL_GUESS) or "equality" (its default,
    the equality-constrained solution); and `warm`: from the previous solution of the same kind
    when that one was solved (a control loop's hot start). `kind` keeps problems of one size but
    another role apart. `eps_infeasible`: ProxSuite's tolerance of its infeasibility test (None:
    its default, 1e-4), for problems whose scales make that test answer too soon."""

    kind: str
    eps_rel: float = 0.0
    max_iter: int | None = None
    guess: str = "none"
    warm: bool = False
    eps_infeasible: float | None = None


@dataclass
class QPSolvers:
    """ProxSuite's dense solvers, one per kind and size of problem, kept between solves."""

    _qps: dict[tuple[QPSettings, int, int, int], list[Any]] = field(default_factory=dict, repr=False)

    def solve(self, problem: BoundedLQ, settings: QPSettings) -> tuple[Array, Array] | None:
        """(z, the multipliers of A z = b) of `problem`, or None when ProxSuite does not solve it."""
        from proxsuite import proxqp

        p = problem
        key = (settings, p.Q.shape[0], p.A.shape[0], p.C.shape[0])
        if key not in self._qps:
            qp = proxqp.dense.QP(*key[1:])
            qp.settings.eps_abs = QP_EPS
            qp.settings.eps_rel = settings.eps_rel
            if settings.max_iter is not None:
                qp.settings.max_iter = settings.max_iter
            if settings.eps_infeasible is not None:
                qp.settings.eps_primal_inf = settings.eps_infeasible
                qp.settings.eps_dual_inf = settings.eps_infeasible
            qp.settings.verbose = False
            self._qps[key] = [qp, False]
        entry = self._qps[key]
        qp, solved_before = entry
        if settings.warm and solved_before:
            qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            qp.update(p.Q, p.r, p.A, p.b, p.C, p.l, p.u)
        else:  # first use, or the previous attempt failed: its iterate is no start
            if settings.guess == "none":
                qp.settings.initial_guess = proxqp.InitialGuess.NO_INITIAL_GUESS
            qp.init(p.Q, p.r, p.A, p.b, p.C, p.l, p.u)
        qp.solve()
        entry[1] = solved = qp.results.info.status == proxqp.QPSolverOutput.PROXQP_SOLVED
        return (np.array(qp.results.x), np.array(qp.results.y)) if solved else None
