"""The whole-trajectory optimum: the bound every local scheme is measured against.

Over the samples k = 0 … N of a run (t_k = k T_s, N = round(T_f / T_s)):

    min_{q̈_0 … q̈_N}   Σ_k ‖τ_k − γ g(q_k)‖²_{W_k} T_s,      τ_k = M(q_k) q̈_k + S(q_k, q̇_k) q̇_k + g(q_k)
    subject to        q_{k+1} = q_k + q̇_k T_s + ½ q̈_k T_s²,   q̇_{k+1} = q̇_k + q̈_k T_s,
                      q_0 = q0,  q̇_0 = 0,
                      J_k q̈_k = b_k,
                      b_k = ẍ_d(t_k) + K_D (ẋ_d(t_k) − J_k q̇_k) + K_P e(q_k, x_d(t_k)) − h_k,
                      optionally |τ_k,i| ≤ τ_max,i,

with W_k = I, M_k⁻¹, M_k⁻² or the torque-range weighting W_B, and γ = 0 with gravity
compensation (the schemes' objective τ − g(q), the default of URDF arms), 1 otherwise. The task
constraint is the one every local scheme satisfies (J_k q̈_k + h_k = ẍ_d + K_D(…) + K_P(…)), so
each local run is feasible and the optimum's value is a lower bound on the local schemes' cost
with the same W, on the same discretisation.

The task error is the robot's: e = x_d − f(q) for a position task; for a pose task of a URDF arm
(x = (p, r), r = log R, six rows) e = (p_d − p, log(R_d Rᵀ)) with R_d = exp(r_d), J the frame
Jacobian whose last rows give the angular velocity ω, and ẋ_d, ẍ_d's last rows ω_d, ω̇_d. In the
NLP each sample's error takes the parameter (p_d, vec R_d), R_d computed in NumPy, and the log
map is written out in CasADi (:func:`~mintorque.optimum.chain_model.so3_log`).

Variant `rest`: the self-motion has stopped at the end, q̇_N = J(q_N)ᵀ μ for some μ ∈ R^m, i.e. q̇_N
has no component in the null space of J(q_N). This is written with μ as m extra variables rather
than as N(q_N) q̇_N = 0 with the projector N = I − J⁺J: the projector gives n equations of rank
n − m only, and such redundant rows break the full-rank constraint Jacobian IPOPT's Newton steps
rely on (and J⁺ puts a matrix inverse under the derivatives). q̇_N − J(q_N)ᵀ μ = 0 has the
Jacobian [I, −Jᵀ] with respect to (q̇_N, μ), of full row rank, and describes the same set
whenever J(q_N) has full rank. q̇_N = 0 itself is not imposed: with the feedback inside the task
constraint it is ill-posed.

Transcription (multiple shooting): the states (q_k, q̇_k), k = 1 … N, and q̈_k, k = 0 … N, are all
variables and the integration is a set of linear equality constraints; the per-sample terms
(τ_k, the task residual J_k q̈_k − b_k and ‖τ_k‖²_W) are one SX function mapped over the samples,
and IPOPT gets exact first and second derivatives from CasADi.
"""

from __future__ import annotations

import math
import os
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np

from mintorque.exceptions import ConfigError, MintorqueError, raise_signalled
from mintorque.input_limits import MAX_OPTIMUM_SAMPLES, check_hold
from mintorque.optimum.chain_model import error_parameters, symbolic_model
from mintorque.optimum.model import SymbolicArm, weighted_norm_sq
from mintorque.robots.base import Array, Robot, matvec
from mintorque.robots.pinocchio import PinocchioArm
from mintorque.robots.planar import PlanarArm
from mintorque.schemes.objectives import Weighting, range_weights, torque_span
from mintorque.schemes.scheme import SEED_KD, SEED_KP, SEED_TS, Scheme
from mintorque.simulation.loop import check_start, sample_count
from mintorque.simulation.run import Origin, Run
from mintorque.tasks.base import Task
from mintorque.tasks.reference import TaskReference

#: the IPOPT statuses that count as converged
CONVERGED = ("Solve_Succeeded",)
#: largest constraint violation (recomputed in NumPy) a converged solve may show
FEASIBILITY_TOL = 1e-6
#: IPOPT options used unless overridden; quiet, exact Hessian, the MUMPS shipped with CasADi
IPOPT_DEFAULTS: dict[str, Any] = {
    "print_level": 0,
    "sb": "yes",
    "print_user_options": "no",
    "tol": 1e-8,
    "constr_viol_tol": 1e-10,
    "max_iter": 500,
    "linear_solver": "mumps",
    # a start that stalls (an arm of absurd masses, say) gives up instead of running on
    "max_wall_time": 120.0,
}
#: threads the per-sample functions are evaluated on
THREADS = min(os.cpu_count() or 1, 8)
#: the instantaneous scheme of each weighting, which an optimum's run is filed under


class OptimumError(MintorqueError):
    """No start of the whole-trajectory optimum converged (a result, not bad input: exit status 1)."""

    exit_status = 1


def check_model(robot: Robot) -> None:
    """Raise ConfigError unless the optimum has a symbolic model of `robot`: a planar arm, or a
    URDF arm of revolute and prismatic joints with a position or a pose task."""
    if isinstance(robot, PlanarArm):
        return
    if not isinstance(robot, PinocchioArm):
        raise ConfigError(f"the whole-trajectory optimum has no model for {type(robot).__name__}")
    from mintorque.fast.chain import chain_record

    try:
        chain_record(robot)
    except TypeError as error:
        raise ConfigError(f"the whole-trajectory optimum: {error}") from None


@dataclass(frozen=True)
class TrajectoryProblem:
    """min Σ_k ‖τ_k − γ g(q_k)‖²_W T_s  s.t. the integration, q_0 = q0, q̇_0 = 0, J_k q̈_k = b_k
    (k = 0 … N), optionally q̇_N = J(q_N)ᵀ μ (`rest`) and |τ_k,i| ≤ τ_max,i (`torque_limits`);
    γ = 0 with `gravity_compensation`, else 1.

    The robot is a planar arm or a URDF arm with a position or a pose task (`PinocchioArm`,
    joints of one degree of freedom each). K_P = kp I, K_D = kd I, T_s = ts and the gravity
    compensation are those of :class:`~mintorque.schemes.Scheme`; the samples are those of a local
    run with the same `hold`.
    """

    robot: Robot
    task: Task
    q0: tuple[float, ...]
    weighting: Weighting = Weighting.I
    rest: bool = False
    torque_limits: tuple[float, ...] | None = None
    kp: float = SEED_KP
    kd: float = SEED_KD
    ts: float = SEED_TS
    hold: float = 0.0
    gravity_compensation: bool = False
    #: τmax − τmin of each joint for W = W_B (None for the other W), from the robot's torque limits
    span: Array | None = field(init=False, repr=False, compare=False)

    @classmethod
    def of(
        cls, experiment: Any, weighting: Weighting | None = None, rest: bool = False, bounded: bool = False
    ) -> TrajectoryProblem:
        """The optimum an experiment's run is measured against: its robot, task, start, gains, T_s,
        hold and gravity compensation, W the scheme's own unless given, and with `bounded` its
        torque limits."""
        s = experiment.scheme
        if bounded and experiment.robot.torque_limits is None:
            raise ConfigError("--bounded needs robot.torque_limits")
        return cls(
            experiment.robot,
            experiment.task,
            tuple(float(v) for v in experiment.q0),
            weighting or s.info.weighting,
            rest,
            experiment.robot.torque_limits if bounded else None,
            s.kp,
            s.kd,
            s.ts,
            experiment.hold,
            s.gravity_compensation,
        )

    def __post_init__(self) -> None:
        check_model(self.robot)
        q0 = np.asarray(self.q0, dtype=float).ravel()
        check_start(self.robot, q0)
        object.__setattr__(self, "q0", tuple(float(v) for v in q0))
        self.scheme("MTN")  # validates kp, kd and ts
        check_hold(self.hold)
        if self.samples > MAX_OPTIMUM_SAMPLES:
            raise ConfigError(
                f"control.ts: the whole-trajectory optimum of {self.samples:,} samples is too large an NLP; "
                f"the limit is {MAX_OPTIMUM_SAMPLES:,} samples"
            )
        self.task.check_reachable(self.robot)
        span = torque_span(self.robot.torque_limits) if self.weighting is Weighting.B else None
        if self.weighting is Weighting.B and span is None:
            raise ConfigError(
                "the optimum of W = W_B (--weight B) needs robot.torque_limits, a finite limit per joint"
            )
        object.__setattr__(self, "span", span)
        if self.torque_limits is not None:
            limits = tuple(float(v) for v in self.torque_limits)
            if len(limits) != self.robot.n or not all(v > 0 and math.isfinite(v) for v in limits):
                raise ConfigError(
                    f"optimum.torque_limits: needs {self.robot.n} positive finite values, got {list(limits)}"
                )
            object.__setattr__(self, "torque_limits", limits)

    @property
    def samples(self) -> int:
        """K = N + 1, the samples k = 0 … N of a local run on the same task."""
        return sample_count(self.task, self.ts, self.hold)

    @property
    def t(self) -> Array:
        return np.arange(self.samples) * self.ts

    def scheme(self, method: str, damping: float = 0.0) -> Scheme:
        """A local scheme with this problem's gains and sample time."""
        return Scheme(
            method,
            damping=damping,
            kp=self.kp,
            kd=self.kd,
            ts=self.ts,
            gravity_compensation=self.gravity_compensation,
        )

    def reference(self) -> tuple[Array, Array, Array]:
        """x_d(t_k), ẋ_d(t_k), ẍ_d(t_k) at every sample, each K × m."""
        return self.task.desired_many(self.t)


@dataclass(frozen=True)
class InitialGuess:
    """Time series q_k, q̇_k, q̈_k (K × n) to start the solver from, and a name for it."""

    q: Array
    qd: Array
    qdd: Array
    label: str

    @classmethod
    def from_run(cls, run: Run) -> InitialGuess:
        """The time series of a local run, named after its scheme (e.g. 'MBP D=10I')."""
        return cls(run.q, run.qd, run.qdd, run.origin.label)


@dataclass(frozen=True)
class Attempt:
    """One solve of a multi-start: where it started, what IPOPT said, what it reached."""

    start: str
    status: str
    success: bool
    iterations: int
    cost: float
    violation: float
    solve_time: float


@dataclass(frozen=True)
class OptimumResult:
    """A solution of a :class:`TrajectoryProblem`, with the time series of a run (samples k = 0 … N).

    `cost` = Σ_k ‖τ_k‖²_W T_s and `violation` (the largest residual of every constraint, see
    :func:`residuals`) are recomputed in NumPy from q, q̇, q̈. `success` is true only when IPOPT
    reports convergence (`CONVERGED`) and the violation is at most `FEASIBILITY_TOL`; anything else
    is not an optimum, whatever its cost. `z` and `lam_g` are IPOPT's primal and constraint
    multipliers, for checking the KKT conditions (:meth:`TrajectoryNLP.stationarity`).
    """

    problem: TrajectoryProblem
    success: bool
    status: str
    iterations: int
    cost: float
    violation: float
    #: the solution's time series as a run (origin "OPT"; its extra holds the solver's report)
    run: Run
    start: str
    solve_time: float
    attempts: tuple[Attempt, ...] = ()
    z: Array = field(default_factory=lambda: np.zeros(0), repr=False)
    lam_g: Array = field(default_factory=lambda: np.zeros(0), repr=False)

    def attempt(self) -> Attempt:
        return Attempt(
            self.start, self.status, self.success, self.iterations, self.cost, self.violation, self.solve_time
        )

    def metrics(self) -> dict[str, float | bool]:
        """The run metrics of :mod:`mintorque.metrics` for the optimal time series."""
        return self.run.metrics()


# --------------------------------------------------------------------------- NumPy side
def weighted_cost(
    robot: Robot, q: Array, tau: Array, ts: float, weighting: Weighting, gravity_compensation: bool = False
) -> float:
    """Σ_k e_kᵀ W(M(q_k)) e_k T_s, e_k = τ_k − γ g(q_k) (γ = 0 with `gravity_compensation`, else 1);
    with W = I and γ = 1 it is the metric torque_norm_sq_integral; W_B is made from the robot's
    torque limits."""
    if gravity_compensation:
        tau = tau - robot.along(robot.g, q)
    if weighting is Weighting.I:
        return float(np.sum(tau * tau) * ts)
    if weighting is Weighting.B:
        span = torque_span(robot.torque_limits)
        if span is None:
            raise ConfigError(
                "the torque-range weighting W_B needs robot.torque_limits (finite, every joint)"
            )
        return float(np.sum((tau * range_weights(span)) ** 2) * ts)
    W = robot.along(lambda q_k: weighting.W(robot.M(q_k)), q)  # M⁻¹ or M⁻² (I and W_B returned above)
    return float(np.einsum("ki,kij,kj->", tau, W, tau) * ts)


def run_cost(run: Run, weighting: Weighting) -> float:
    """The weighted cost of a local run (of τ − g(q) if its scheme compensates gravity), to compare
    with the optimum of the same W and the same compensation."""
    compensate = run.scheme is not None and run.scheme.gravity_compensation
    return weighted_cost(run.robot, run.q, run.tau, run.ts, weighting, compensate)


def residuals(problem: TrajectoryProblem, q: Array, qd: Array, qdd: Array) -> dict[str, float]:
    """The largest absolute residual of each group of constraints at the time series q, q̇, q̈:

    initial      q_0 − q0, q̇_0
    integration  q_{k+1} − (q_k + q̇_k T_s + ½ q̈_k T_s²), q̇_{k+1} − (q̇_k + q̈_k T_s)
    task         J_k q̈_k − b_k
    rest         (I − J⁺J) q̇_N at k = N, the null-space part of q̇_N (with `rest`)
    torque       max(|τ_k,i| − τ_max,i, 0) (with torque limits)
    """
    robot, ts, K = problem.robot, problem.ts, problem.samples
    if not (q.shape == qd.shape == qdd.shape == (K, robot.n)):
        raise ConfigError(f"optimum: time series of shape {q.shape} for {K} samples of {robot.n} joints")
    scheme = problem.scheme("MTN")
    out = {
        "initial": float(max(np.abs(q[0] - np.asarray(problem.q0)).max(), np.abs(qd[0]).max())),
        "integration": float(
            max(
                np.abs(q[1:] - (q[:-1] + qd[:-1] * ts + 0.5 * qdd[:-1] * ts**2)).max(initial=0.0),
                np.abs(qd[1:] - (qd[:-1] + qdd[:-1] * ts)).max(initial=0.0),
            )
        ),
    }

    def task(q_k: Array, qd_k: Array, qdd_k: Array, x: Array, xd: Array, xdd: Array) -> Array:
        b = scheme.task_rhs(robot, q_k, qd_k, TaskReference(x, xd, xdd, xdd))  # (no preview is read)
        return matvec(robot.J(q_k), qdd_k) - b

    out["task"] = float(np.abs(robot.along(task, q, qd, qdd, *problem.reference())).max())
    if problem.rest:
        J = robot.J(q[-1])
        out["rest"] = float(np.abs(qd[-1] - np.linalg.pinv(J) @ (J @ qd[-1])).max())
    if problem.torque_limits is not None:
        tau = robot.along(robot.tau, q, qd, qdd)
        out["torque"] = float(np.maximum(np.abs(tau) - np.asarray(problem.torque_limits), 0.0).max())
    return out


def constraint_violation(problem: TrajectoryProblem, q: Array, qd: Array, qdd: Array) -> float:
    """max of :func:`residuals`: 0 for a feasible point, round-off for a local run (without `rest`)."""
    return max(residuals(problem, q, qd, qdd).values())


# --------------------------------------------------------------------------- CasADi side
def _stage_function(model: SymbolicArm, problem: TrajectoryProblem) -> ca.Function:
    """(q_k, q̇_k, q̈_k, x_d, ẋ_d, ẍ_d) ↦ (τ_k, J_k q̈_k − b_k, ‖τ_k − γ g(q_k)‖²_W), one sample, SX,
    with b_k = ẍ_d + K_D (ẋ_d − J_k q̇_k) + K_P e(q_k) − h_k and e = `model.error`(q_k, x_d).

    ẋ_d and ẍ_d have the task's m rows; x_d is the error's parameter
    (:func:`~mintorque.optimum.chain_model.error_parameters`): the m rows of x_d(t_k) for a
    position task, (p_d, vec R_d), 12 rows, for a pose task.
    """
    n = model.n
    q, qd, qdd = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
    m = problem.robot.m
    x_d = ca.SX.sym("x_d", model.error.size1_in(1))
    xd_d, xdd_d = ca.SX.sym("xd_d", m), ca.SX.sym("xdd_d", m)
    M, J = model.M(q), model.J(q)
    tau = model.tau(q, qd, qdd)
    objective = tau - model.g(q) if problem.gravity_compensation else tau
    b = xdd_d + problem.kd * (xd_d - J @ qd) + problem.kp * model.error(q, x_d) - model.h(q, qd)
    return ca.Function(
        "stage",
        [q, qd, qdd, x_d, xd_d, xdd_d],
        [tau, J @ qdd - b, weighted_norm_sq(problem.weighting, M, objective, problem.span)],
        ["q", "qd", "qdd", "x_d", "xd_d", "xdd_d"],
        ["tau", "task", "cost"],
    )


class TrajectoryNLP:
    """The NLP of a :class:`TrajectoryProblem`, built once and solved from any number of starts.

    Variables z = (q_1 … q_N, q̇_1 … q̇_N, q̈_0 … q̈_N[, μ]); constraints, in this order,
    g = (integration of q, integration of q̇, task residuals[, q̇_N − J(q_N)ᵀ μ][, τ_k]), all equal
    to 0 except τ_k ∈ [−τ_max, τ_max].
    """

    def __init__(
        self,
        problem: TrajectoryProblem,
        max_iter: int = 500,
        options: dict[str, Any] | None = None,
    ) -> None:
        started = time.perf_counter()
        self.problem = problem
        n, K, ts = problem.robot.n, problem.samples, problem.ts
        self.model = symbolic_model(problem.robot)
        Xq, Xqd, U = ca.MX.sym("q", n, K - 1), ca.MX.sym("qd", n, K - 1), ca.MX.sym("qdd", n, K)
        mu = ca.MX.sym("mu", problem.robot.m if problem.rest else 0)
        q0 = ca.DM(problem.q0)
        Q, Qd = ca.horzcat(q0, Xq), ca.horzcat(ca.DM.zeros(n), Xqd)
        x_d, xd_d, xdd_d = problem.reference()
        reference = [ca.DM(r.T) for r in (error_parameters(problem.robot, x_d), xd_d, xdd_d)]
        tau, task, cost = _stage_function(self.model, problem).map(K, "thread", THREADS)(Q, Qd, U, *reference)
        g = [
            ca.vec(Xq - (Q[:, :-1] + Qd[:, :-1] * ts + 0.5 * U[:, :-1] * ts**2)),
            ca.vec(Xqd - (Qd[:, :-1] + U[:, :-1] * ts)),
            ca.vec(task),
        ]
        if problem.rest:
            g.append(Qd[:, -1] - self.model.J(Q[:, -1]).T @ mu)
        equalities = sum(c.numel() for c in g)
        lbg, ubg = np.zeros(equalities), np.zeros(equalities)
        if problem.torque_limits is not None:
            g.append(ca.vec(tau))
            limits = np.tile(np.asarray(problem.torque_limits), K)
            lbg, ubg = np.concatenate((lbg, -limits)), np.concatenate((ubg, limits))
        self.z = ca.vertcat(ca.vec(Xq), ca.vec(Xqd), ca.vec(U), mu)
        self.f = ts * ca.sum2(cost)
        self.g = ca.vertcat(*g)
        self.lbg, self.ubg = lbg, ubg
        ipopt = {**IPOPT_DEFAULTS, "max_iter": int(max_iter), **(options or {})}
        self.solver = ca.nlpsol(
            "optimum",
            "ipopt",
            {"x": self.z, "f": self.f, "g": self.g},
            {"ipopt": ipopt, "print_time": False, "error_on_fail": False},
        )
        self._gradient: ca.Function | None = None
        self.build_time = time.perf_counter() - started

    def pack(self, guess: InitialGuess) -> Array:
        """z from a guess's time series (μ by least squares from q̇_N = J(q_N)ᵀ μ)."""
        K, n = self.problem.samples, self.problem.robot.n
        for name in ("q", "qd", "qdd"):
            shape = getattr(guess, name).shape
            if shape != (K, n):
                raise ConfigError(
                    f"optimum: start {guess.label!r} has {name} of shape {shape}, needs {(K, n)}"
                )
        parts = [guess.q[1:].ravel(), guess.qd[1:].ravel(), guess.qdd.ravel()]
        if self.problem.rest:
            J = self.problem.robot.J(guess.q[-1])
            parts.append(np.linalg.lstsq(J.T, guess.qd[-1], rcond=None)[0])
        return np.concatenate(parts)  # row-major K × n equals CasADi's column-major n × K

    def unpack(self, z: Array) -> tuple[Array, Array, Array]:
        """(q, q̇, q̈), each K × n, from z."""
        K, n = self.problem.samples, self.problem.robot.n
        m = (K - 1) * n
        q = np.vstack((np.asarray(self.problem.q0), z[:m].reshape(K - 1, n)))
        qd = np.vstack((np.zeros(n), z[m : 2 * m].reshape(K - 1, n)))
        return q, qd, z[2 * m : 2 * m + K * n].reshape(K, n)

    def evaluate(self, z: Array) -> tuple[float, Array]:
        """(f(z), g(z)) as the solver sees them, to check them against the NumPy side."""
        f, g = ca.Function("fg", [self.z], [self.f, self.g])(z)
        return float(f), np.asarray(g).ravel()

    def stationarity(self, z: Array, lam_g: Array) -> Array:
        """∇f(z) + ∇g(z)ᵀ λ_g, the gradient of the Lagrangian (z has no bounds, so no λ_x)."""
        if self._gradient is None:
            lam = ca.MX.sym("lam", self.g.numel())
            self._gradient = ca.Function(
                "grad_L", [self.z, lam], [ca.gradient(self.f + ca.dot(lam, self.g), self.z)]
            )
        return np.asarray(self._gradient(z, lam_g)).ravel()

    def objective_gradient(self, z: Array) -> Array:
        """∇f(z), the scale the stationarity residual is measured against."""
        return self.stationarity(z, np.zeros(self.g.numel()))

    def solve(self, start: InitialGuess | Run) -> OptimumResult:
        """Solve from one start. Never raises on a failed solve: success is false instead."""
        guess = start if isinstance(start, InitialGuess) else InitialGuess.from_run(start)
        p = self.problem
        started = time.perf_counter()
        sol = self.solver(x0=self.pack(guess), lbg=self.lbg, ubg=self.ubg)
        raise_signalled()  # a Ctrl-C or SIGTERM during the solve, which CasADi swallows
        solve_time = time.perf_counter() - started
        stats = self.solver.stats()
        status = str(stats.get("return_status", "unknown"))
        z = np.asarray(sol["x"]).ravel()
        q, qd, qdd = self.unpack(z)
        robot = p.robot
        tau = robot.along(robot.tau, q, qd, qdd)
        finite = bool(np.all(np.isfinite(z)) and np.all(np.isfinite(tau)))
        violation = constraint_violation(p, q, qd, qdd) if finite else math.inf
        cost = weighted_cost(robot, q, tau, p.ts, p.weighting, p.gravity_compensation) if finite else math.inf
        P = robot.position_rows  # a pose task's run records the positions and the orientation error
        x = robot.along(robot.f, q)[:, :P]
        x_d = p.reference()[0]
        orientation = (
            np.array([np.linalg.norm(robot.task_error(q_k, r)[P:]) for q_k, r in zip(q, x_d, strict=True)])
            if robot.pose
            else None
        )
        report: dict[str, object] = {
            "objective": cost,
            "constraint_violation": violation,
            "ipopt_status": status,
            "iterations": int(stats.get("iter_count", 0)),
            "start": guess.label,
        }
        origin = Origin.optimum(p.weighting, p.rest, p.torque_limits is not None)
        series = (p.t, q, qd, qdd, tau, x, x_d[:, :P])
        run = Run(robot, p.task, origin, p.ts, *series, False, report, orientation_error=orientation)
        return OptimumResult(
            problem=p,
            success=status in CONVERGED and violation <= FEASIBILITY_TOL,
            status=status,
            iterations=int(stats.get("iter_count", 0)),
            cost=cost,
            violation=violation,
            run=run,
            start=guess.label,
            solve_time=solve_time,
            z=z,
            lam_g=np.asarray(sol["lam_g"]).ravel(),
        )


def solve(
    problem: TrajectoryProblem,
    start: InitialGuess | Run,
    max_iter: int = 500,
    options: dict[str, Any] | None = None,
) -> OptimumResult:
    """Solve the problem from one start (success may be false; see :class:`OptimumResult`)."""
    return TrajectoryNLP(problem, max_iter, options).solve(start)


def multistart(
    problem: TrajectoryProblem,
    starts: Sequence[InitialGuess | Run],
    max_iter: int = 500,
    options: dict[str, Any] | None = None,
) -> OptimumResult:
    """The best converged solution over several starts (local runs, e.g. `mintorque.runner.local_starts`).

    The problem is not convex, so each start may reach a different local optimum; the one of
    least cost among the converged solves is returned, with every attempt in `attempts`.
    A run that diverged cannot seed the solver and is recorded as not solved; a start of the
    wrong length raises ConfigError.
    `options` are IPOPT's, over `IPOPT_DEFAULTS`.
    Raises OptimumError if no start converged.
    """
    if not starts:
        raise ConfigError("optimum: no start to solve from")
    nlp = TrajectoryNLP(problem, max_iter, options)
    results: list[OptimumResult] = []
    attempts: list[Attempt] = []
    for start in starts:
        if isinstance(start, Run) and start.diverged:
            label = start.origin.label
            attempts.append(Attempt(label, "not solved: the run diverged", False, 0, math.inf, math.inf, 0.0))
            continue
        result = nlp.solve(start)
        results.append(result)
        attempts.append(result.attempt())
    converged = [r for r in results if r.success]
    if not converged:
        statuses = Counter(a.status for a in attempts)
        summary = ", ".join(f"{status} ×{count}" for status, count in statuses.most_common())
        raise OptimumError(
            f"whole-trajectory optimum ({problem.task.name}, W = {problem.weighting.label}): "
            f"none of {len(attempts)} starts converged (IPOPT: {summary})"
        )
    least = min(r.cost for r in converged)
    best = next(r for r in converged if r.cost <= least + 1e-9 * abs(least))  # the first of equals
    return replace(best, attempts=tuple(attempts))
