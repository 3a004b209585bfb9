"""Bounded schemes: the same objective with the arm's torque, velocity and position limits, as a QP.

    min_z ½ zᵀ Q z + rᵀ z   subject to   A z = b,
                                         −τmax ≤ M_k q̈_k + n_k ≤ τmax        (torque)
                                         lo_k ≤ q̈_k ≤ hi_k                   (velocity, position, viability)

with (Q, r, A, b) the scheme's own substitutions, τ_k = M_k q̈_k + n_k the real torque applied at
this step (n_k = S_k q̇_k + g_k; the previewed τ_{k+1} is a guess and is not bounded) and lo_k, hi_k
the joint acceleration bounds of `mintorque.schemes.limits` (Del Prete 2018). Rows of a limit the
arm does not have are left out. Each step:

1. the closed-form solution of the unbounded scheme; if it keeps every bound it is the answer
   (so a bounded scheme equals its unbounded one wherever the limits are inactive);
2. otherwise the QP with the bounds, hot-started from the previous step's solution;
3. if that QP is infeasible (the bounds and the task cannot all hold), the task is relaxed:
   the slack s = b − A z is penalised by ½ ρ ‖s‖² (ρ = 10⁴ max(1, max|Q|)) instead of forced to
   zero, every bound kept (stage "relaxed");
4. if even the bounds cannot all hold (a state that is not viable, or a braking the torque
   limits cannot give), the torque limits are kept and the acceleration bounds relaxed too:
   lo − σ ≤ q̈_k ≤ hi + σ with ½ ρ_σ ‖σ‖² added (ρ_σ = 10⁴ max(1, max|H|), H the Hessian of
   stage 3), so a bound gives way only where it must (stage "relaxed bounds").

Stages 3 and 4 count as relaxed steps. The compiled kernels (`mintorque.fast.bounds`) solve the
same four stages with their own dense QP (`mintorque.fast.qp`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mintorque.exceptions import ConfigError
from mintorque.robots.base import Array, Robot
from mintorque.robots.limits import Limits, joint_limits
from mintorque.schemes.limits import acceleration_bounds
from mintorque.schemes.lq import solve
from mintorque.schemes.scheme import Scheme, Step
from mintorque.tasks.reference import TaskReference

#: weight ρ of the task slack, relative to the largest entry of Q (and of the bound slack,
#: relative to the largest entry of the relaxed Hessian)
SLACK_WEIGHT = 1e4
#: accuracy asked of ProxSuite
QP_EPS = 1e-10
#: the stages of a bounded step, in the order they are tried
STAGES = ("closed form", "qp", "relaxed", "relaxed bounds")


@dataclass(frozen=True)
class BoundedStep(Step):
    """A step of a bounded scheme: q̈, τ, which stage answered and the task slack ‖s‖."""

    stage: str = "closed form"
    slack: float = 0.0

    @property
    def relaxed(self) -> bool:
        return self.stage in ("relaxed", "relaxed bounds")


@dataclass
class BoundedScheme:
    """`scheme` with the `limits` (a `Limits` record of the arm's) kept each step (ProxSuite)."""

    scheme: Scheme
    limits: Limits
    _qps: dict[tuple[str, int, int, int], Any] = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        lim = self.limits
        if not np.isfinite(np.concatenate((lim.lower, lim.upper, lim.velocity, lim.torque))).any():
            raise ConfigError("control.bounded: the robot has no torque, velocity or position limits to keep")

    @classmethod
    def of(cls, scheme: Scheme, robot: Robot) -> BoundedScheme:
        """`scheme` bounded by the robot's own limits."""
        return cls(scheme, joint_limits(robot))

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
            # the relaxed problems carry the large slack weights: stop on residuals relative to them
            qp.settings.eps_rel = 0.0 if kind == "qp" else QP_EPS
            qp.settings.max_iter = 1_000 if kind == "qp" else 10_000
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
        solved = qp.results.info.status == proxqp.QPSolverOutput.PROXQP_SOLVED
        entry[1] = solved
        return np.array(qp.results.x) if solved else None

    def bounds(self, q: Array, qd: Array) -> tuple[Array, Array]:
        """lo_k ≤ q̈_k ≤ hi_k of the velocity, position and viability limits (`schemes.limits`)."""
        lim = self.limits
        lo, hi = np.empty(len(q)), np.empty(len(q))
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        acceleration_bounds(q, qd, self.ts, lim.lower, lim.upper, lim.velocity, lim.braking, lo, hi)
        return lo, hi

    def step(self, robot: Robot, q: Array, qd: Array, ref: TaskReference) -> BoundedStep:
        """q̈_k and τ_k within the bounds; the task holds unless the step is reported relaxed."""
        n, lim = robot.n, self.limits
        problem = self.scheme.problem(robot, q, qd, ref)
        M, n_k = robot.M(q), robot.n_vec(q, qd)
        lo, hi = self.bounds(q, qd)
        z = solve(problem)
        tau = M @ z[:n] + n_k
        if np.all(np.abs(tau) <= lim.torque) and np.all(lo <= z[:n]) and np.all(z[:n] <= hi):
            return BoundedStep(z[:n], tau)
        nz = problem.Q.shape[0]
        torque = np.flatnonzero(np.isfinite(lim.torque))
        box = np.flatnonzero(np.isfinite(lo) | np.isfinite(hi))
        C = np.zeros((len(torque) + len(box), nz))
        C[: len(torque), :n] = M[torque]
        C[len(torque) + np.arange(len(box)), box] = 1.0
        l = np.concatenate((-lim.torque[torque] - n_k[torque], lo[box]))
        u = np.concatenate((lim.torque[torque] - n_k[torque], hi[box]))
        x = self._solve("qp", problem.Q, problem.r, problem.A, problem.b, C, l, u)
        if x is not None:
            return BoundedStep(x[:n], M @ x[:n] + n_k, "qp")
        # relaxed: s = b − A z eliminated, ½ ρ ‖A z − b‖² added to the cost, the bounds kept
        rho = SLACK_WEIGHT * max(1.0, float(np.abs(problem.Q).max()))
        H = problem.Q + rho * problem.A.T @ problem.A
        g = problem.r - rho * problem.A.T @ problem.b
        none = np.zeros((0, nz))
        x = self._solve("relaxed", H, g, none, np.zeros(0), C, l, u)
        stage = "relaxed"
        if x is None:
            x = self._relax_bounds(H, g, C[: len(torque)], l[: len(torque)], u[: len(torque)], box, lo, hi)
            stage = "relaxed bounds"
        z = x[:nz]
        qdd = z[:n]
        return BoundedStep(qdd, M @ qdd + n_k, stage, float(np.linalg.norm(problem.b - problem.A @ z)))

    def _relax_bounds(
        self, H: Array, g: Array, C: Array, l: Array, u: Array, box: np.ndarray, lo: Array, hi: Array
    ) -> Array:
        """Stage 4: over (z, σ), the relaxed cost + ½ ρ_σ ‖σ‖² with the torque rows C kept and
        q̈_b + σ ≥ lo_b, q̈_b − σ ≤ hi_b for the bounded joints b."""
        nz, nb = H.shape[0], len(box)
        rho = SLACK_WEIGHT * max(1.0, float(np.abs(H).max()))
        H2 = np.zeros((nz + nb, nz + nb))
        H2[:nz, :nz], H2[nz:, nz:] = H, rho * np.eye(nb)
        g2 = np.concatenate((g, np.zeros(nb)))
        rows = np.zeros((len(C) + 2 * nb, nz + nb))
        rows[: len(C), :nz] = C
        pick = np.arange(nb)
        rows[len(C) + pick, box] = 1.0
        rows[len(C) + pick, nz + pick] = 1.0
        rows[len(C) + nb + pick, box] = 1.0
        rows[len(C) + nb + pick, nz + pick] = -1.0
        inf = np.full(nb, np.inf)
        low = np.concatenate((l, lo[box], -inf))
        high = np.concatenate((u, inf, hi[box]))
        x = self._solve("relaxed bounds", H2, g2, np.zeros((0, nz + nb)), np.zeros(0), rows, low, high)
        if x is None:
            raise np.linalg.LinAlgError("the bounded QP with relaxed bounds was not solved")
        return x
