"""Bounded schemes: the same objective with the joint torque limits, as a QP solved by ProxSuite.

    min_z ½ zᵀ Q z + rᵀ z   subject to   A z = b,   −τ_max ≤ M_k q̈_k + n_k ≤ τ_max

with (Q, r, A, b) the scheme's own substitutions and τ_k = M_k q̈_k + n_k the real torque
applied at this step (n_k = S_k q̇_k + g_k; the previewed τ_{k+1} is a guess and is not bounded).
Each step:

1. the closed-form solution of the unbounded scheme; if it respects the limits it is the answer
   (so a bounded scheme equals its unbounded one wherever the limits are inactive);
2. otherwise the QP with the limits, hot-started from the previous step's solution;
3. if that QP is infeasible (the limits and the task cannot both hold), the task is relaxed:
   the slack s = b − A z is penalised by ½ ρ ‖s‖² (ρ = 10⁴ max|Q|) instead of forced to zero,
   the limits stay hard constraints, and the step is reported as relaxed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mintorque.exceptions import ConfigError
from mintorque.robots.base import Array, Robot
from mintorque.schemes.lq import solve
from mintorque.schemes.scheme import Scheme, Step
from mintorque.tasks.reference import TaskReference

#: weight ρ of the task slack, relative to the largest entry of Q
SLACK_WEIGHT = 1e4
#: accuracy asked of ProxSuite
QP_EPS = 1e-10


@dataclass(frozen=True)
class BoundedStep(Step):
    """A step of a bounded scheme: q̈, τ, which stage answered and the task slack ‖s‖."""

    stage: str = "closed form"
    slack: float = 0.0

    @property
    def relaxed(self) -> bool:
        return self.stage == "relaxed"


@dataclass
class BoundedScheme:
    """`scheme` with |τ_k,i| ≤ limits_i enforced each step (ProxSuite, hot-started)."""

    scheme: Scheme
    limits: tuple[float, ...]
    _qps: dict[tuple[str, int, int, int], Any] = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        if not self.limits or not all(np.isfinite(v) and v > 0 for v in self.limits):
            raise ConfigError(f"robot.torque_limits: bounded schemes need positive limits, got {self.limits}")

    @property
    def ts(self) -> float:
        return self.scheme.ts

    @property
    def horizon(self) -> float:
        return self.scheme.horizon

    def _qp(self, kind: str, nz: int, n_eq: int, n_in: int) -> Any:
        from proxsuite import proxqp

        key = (kind, nz, n_eq, n_in)
        if key not in self._qps:
            qp = proxqp.dense.QP(nz, n_eq, n_in)
            qp.settings.eps_abs = QP_EPS
            # the relaxed problem carries the large slack weight: stop on residuals relative to it
            qp.settings.eps_rel = 0.0 if kind == "hard" else QP_EPS
            qp.settings.max_iter = 1_000 if kind == "hard" else 10_000
            qp.settings.verbose = False
            self._qps[key] = [qp, False]
        return self._qps[key]

    def _solve(self, kind: str, H: Array, g: Array, A: Array, b: Array, C: Array, l: Array, u: Array) -> Any:
        from proxsuite import proxqp

        entry = self._qp(kind, H.shape[0], A.shape[0], C.shape[0])
        qp, warm = entry
        if warm:  # hot start from the previous step's solution
            qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            qp.update(H, g, A, b, C, l, u)
        else:  # first use, or the previous attempt failed: its iterate is no start
            qp.settings.initial_guess = proxqp.InitialGuess.NO_INITIAL_GUESS
            qp.init(H, g, A, b, C, l, u)
        qp.solve()
        entry[1] = qp.results.info.status == proxqp.QPSolverOutput.PROXQP_SOLVED
        return qp.results

    def step(self, robot: Robot, q: Array, qd: Array, ref: TaskReference) -> BoundedStep:
        """q̈_k and τ_k within the limits; the task holds unless the step is reported relaxed."""
        from proxsuite import proxqp

        n, tau_max = robot.n, np.asarray(self.limits)
        problem = self.scheme.problem(robot, q, qd, ref)
        M, n_k = robot.M(q), robot.n_vec(q, qd)
        z = solve(problem)
        tau = M @ z[:n] + n_k
        if np.all(np.abs(tau) <= tau_max):
            return BoundedStep(z[:n], tau)
        nz = problem.Q.shape[0]
        C = np.zeros((n, nz))
        C[:, :n] = M
        l, u = -tau_max - n_k, tau_max - n_k
        res = self._solve("hard", problem.Q, problem.r, problem.A, problem.b, C, l, u)
        if res.info.status == proxqp.QPSolverOutput.PROXQP_SOLVED:
            qdd = np.array(res.x[:n])
            return BoundedStep(qdd, M @ qdd + n_k, "qp")
        # relaxed: s = b − A z eliminated, ½ ρ ‖A z − b‖² added to the cost, the bounds kept
        rho = SLACK_WEIGHT * max(1.0, float(np.abs(problem.Q).max()))
        H = problem.Q + rho * problem.A.T @ problem.A
        g = problem.r - rho * problem.A.T @ problem.b
        res = self._solve("relaxed", H, g, np.zeros((0, nz)), np.zeros(0), C, l, u)
        if res.info.status != proxqp.QPSolverOutput.PROXQP_SOLVED:
            raise np.linalg.LinAlgError(f"the relaxed bounded QP was not solved ({res.info.status})")
        z = np.array(res.x)
        qdd = z[:n]
        return BoundedStep(qdd, M @ qdd + n_k, "relaxed", float(np.linalg.norm(problem.b - problem.A @ z)))
