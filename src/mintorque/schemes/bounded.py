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

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from mintorque.exceptions import ConfigError
from mintorque.robots.base import Array, Robot
from mintorque.robots.limits import Limits, joint_limits
from mintorque.schemes.limits import acceleration_bounds
from mintorque.schemes.lq import QP_EPS, SLACK_WEIGHT, BoundedLQ, QPSettings, QPSolvers, solve
from mintorque.schemes.scheme import Scheme, Step
from mintorque.tasks.reference import TaskReference

#: how each stage's problem is solved: the bounded QP hot-started from the last one solved, the
#: relaxed ones too, on residuals relative to their large slack weights
SETTINGS = {
    "qp": QPSettings("qp", eps_rel=0.0, max_iter=1_000, warm=True),
    "relaxed": QPSettings("relaxed", eps_rel=QP_EPS, max_iter=10_000, warm=True),
    "relaxed bounds": QPSettings("relaxed bounds", eps_rel=QP_EPS, max_iter=10_000, warm=True),
}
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
    _solvers: QPSolvers = field(default_factory=QPSolvers, init=False, repr=False)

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

    def on(self, robot: Robot) -> Callable[[Array, Array, TaskReference], BoundedStep]:
        """The bounded step on `robot` as the closed loop calls it, (q, q̇, ref) → step."""
        return lambda q, qd, ref: self.step(robot, q, qd, ref)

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
        bounded = BoundedLQ(problem.Q, problem.r, problem.A, problem.b, C, l, u)
        x = self._solve("qp", bounded)
        if x is not None:
            return BoundedStep(x[:n], M @ x[:n] + n_k, "qp")
        # relaxed: s = b − A z eliminated, ½ ρ ‖A z − b‖² added to the cost, the bounds kept
        relaxed = bounded.relaxed()
        x = self._solve("relaxed", relaxed)
        stage = "relaxed"
        if x is None:
            x = self._relax_bounds(relaxed, len(torque), box, lo, hi)
            stage = "relaxed bounds"
        z = x[:nz]
        qdd = z[:n]
        return BoundedStep(qdd, M @ qdd + n_k, stage, bounded.residual(z))

    def _solve(self, stage: str, problem: BoundedLQ) -> Array | None:
        solution = self._solvers.solve(problem, SETTINGS[stage])
        return None if solution is None else solution[0]

    def _relax_bounds(self, relaxed: BoundedLQ, torques: int, box: np.ndarray, lo: Array, hi: Array) -> Array:
        """Stage 4: over (z, σ), the relaxed cost + ½ ρ_σ ‖σ‖² with the torque rows (the first
        `torques` of C) kept and q̈_b + σ ≥ lo_b, q̈_b − σ ≤ hi_b for the bounded joints b."""
        H, g = relaxed.Q, relaxed.r
        C, l, u = relaxed.C[:torques], relaxed.l[:torques], relaxed.u[:torques]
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
        none = np.zeros((0, nz + nb))
        x = self._solve("relaxed bounds", BoundedLQ(H2, g2, none, np.zeros(0), rows, low, high))
        if x is None:
            raise np.linalg.LinAlgError("the bounded QP with relaxed bounds was not solved")
        return x
