"""A receding-horizon controller between the local schemes and the whole-trajectory optimum.

Every m control samples, at the solve time t_s and from the measured state (q_0, q̇_0), it plans
H knots Δ apart: the joint accelerations U = (u_0 … u_{H−1}), each held over its Δ, with the states
of the exact double integrator (linear in U, so they are not variables: the problem is condensed)

    q_{j+1} = q_j + Δ q̇_j + ½ Δ² u_j,        q̇_{j+1} = q̇_j + Δ u_j,

and solves

    min_U  Σ_j ω_j Δ ‖τ_j − τ_D,j‖²_{W_j},     τ_j = M(q_j) u_j + S(q_j, q̇_j) q̇_j + γ g(q_j),
                                              τ_D,j = −d M(q_j) q̇_j,
    s.t.   J(q_j) u_j + h(q_j, q̇_j) = ẍ_d(t_j) + K_D (ẋ_d(t_j) − J(q_j) q̇_j) + K_P e(q_j, x_d(t_j)),

t_j = t_s + j Δ (past the task's end x_d holds, ẋ_d = ẍ_d = 0), γ = 0 with gravity compensation
(else 1), W_j = I, M(q̄_j)⁻¹ or M(q̄_j)⁻² frozen at the linearisation point q̄_j, and ω_j the
share of knot j's interval [t_j, t_j + Δ) inside the run (up to t_N + T_s; 1 inside, at least
`OUTSIDE_WEIGHT` past it, so that a horizon running past the end of the run does not pay for
motion the run never makes, and J_R stays invertible). With the
terminal condition "rest", once the horizon reaches the task's end (t_s + H Δ ≥ T_f) the
self-motion must have stopped at the knot r where the task ends (the first knot with t_r ≥ T_f,
at least 1 and at most H): q̇_r has no component in the null space of J(q_r) (SPEC's rest-to-rest
condition; q̇_r = 0 itself is never forced). It is written as the n − m rows

    Z̄ᵀ (q̇_r − J(q_r)ᵀ (J(q_r) J(q_r)ᵀ)⁻¹ J(q_r) q̇_r) = 0,

Z̄ an orthonormal basis of the null space of J(q̄_r) at the linearisation point: the projection
inside is differentiated exactly (so a converged plan is a KKT point of the true problem), and Z̄
only picks n − m independent rows of it (near q̄_r the set is exactly "no self-motion"). Optionally
|τ_j,i| ≤ τmax_i at every knot (the real torque, τ with γ = 1).

Solution: Gauss–Newton SQP. With W_j = G_jᵀ G_j (G = I; L⁻¹ for M = L Lᵀ; M⁻¹) the stacked
residual R(U) = (√(ω_j Δ) G_j (τ_j − τ_D,j))_j and the constraints C(U) are linearised about the current
plan Ū by one expanded CasADi function (R̄, J_R, C̄, J_C of U and the parameters (q_0, q̇_0, the
references at the knots), `ca.jacobian` of one SX expression; G_j is applied in NumPy, frozen),
and the step δ solves the equality-constrained least-squares QP

    min_δ ½ ‖R̄ + J_R δ‖²   s.t.   J_C δ = −C̄.

That function's size grows as H² n G (G the operations of the arm's model at one knot: each of the
H n unknowns is swept through the knots after it), about 100 bytes each while it is built: 0.9 GB
for the Panda's 20 knots, 2.8 GB for its 40, 1.7 GB for the 3R's 200. A horizon estimated above
`mintorque.input_limits.MAX_HORIZON_BYTES` is refused (ConfigError naming control.knots) before
anything is built.

With W = I the converged iteration is a KKT point of the horizon problem (checked against IPOPT
in the tests); with W = M⁻¹ or M⁻² it is the fixed point of the frozen weights, which leaves out
the derivative of W(q) in the gradient.

How the QP is solved: J_R is square (H n residuals in H n unknowns) and invertible (block lower
triangular, diagonal blocks √(ω_j Δ) G_j M(q_j)), so with y = R̄ + J_R δ the QP is the minimum-norm
problem min ½ ‖y‖² s.t. B y = c, B = J_C J_R⁻¹, c = B R̄ − C̄, solved by one LU factorisation of
J_R and a thin QR factorisation Bᵀ = Q T: y = Q T⁻ᵀ c, δ = J_R⁻¹ (y − R̄), and the constraints'
multipliers λ = −T⁻¹ T⁻ᵀ c (stationarity J_Rᵀ y + J_Cᵀ λ = 0). This range-space method works on
J_R and B themselves, never on the normal matrix J_Rᵀ J_R of the KKT system (whose condition number
is the square of J_R's: M⁻² weights make J_R badly scaled), and costs O((Hn)³) like a dense KKT
solve, on a system of H n rather than H n + rows unknowns. With torque bounds the same QP, plus the
linearised torque rows, goes to ProxSuite's dense solver (hessian J_Rᵀ J_R), unless the
unbounded step already keeps them.

Warm start: the previous plan shifted by the knots elapsed since it was made, its last knot
repeated. The first solve runs `first_iterations` SQP iterations from U = 0, each backtracked on
an ℓ₁ merit function (from so far away full steps can run away), later ones
`iterations` (full steps, no line search: one iteration per solve is a real-time iteration).

The terminal condition differs from "Z(q̄_H)ᵀ q̇_H = 0 at the horizon's end" on purpose: a horizon
that reaches past T_f would stop the self-motion only at t_H > T_f, which recedes with every
solve, so the arm would still move in the null space at T_f; the rest knot r follows T_f instead
(r = H once t_s + H Δ ≥ T_f first, then fewer knots ahead).

Control at every sample k (T_s): u the plan's knot that t_k falls in, corrected to the sample's own
task constraint with the schemes' feedback b_k (`Scheme.task_rhs`):

    q̈_k = u + M⁻¹ Jᵀ (J M⁻¹ Jᵀ)⁻¹ (b_k − J u),     τ_k = M q̈_k + S q̇_k + g

(the minimum change of u in the metric M). With torque bounds, a q̈_k whose torque leaves the
limits is replaced by the QP min ½ (q̈ − u)ᵀ M (q̈ − u) s.t. J q̈ = b_k, |M q̈ + n| ≤ τmax
(ProxSuite); if that is infeasible the task constraint is relaxed (penalised) and the step is
reported relaxed.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np
import scipy.linalg

from mintorque.exceptions import ConfigError
from mintorque.input_limits import check_horizon
from mintorque.optimum.chain_model import error_parameters, symbolic_model
from mintorque.optimum.model import SymbolicArm
from mintorque.robots.base import Array, Robot
from mintorque.schemes.lq import QP_EPS, BoundedLQ, QPSettings, QPSolvers
from mintorque.schemes.objectives import Weighting
from mintorque.schemes.receding import RECEDING, RecedingHorizon
from mintorque.schemes.scheme import Scheme, Step
from mintorque.simulation.loop import simulate
from mintorque.simulation.plants import Plant
from mintorque.simulation.run import Origin, Run
from mintorque.tasks.base import Task
from mintorque.tasks.reference import TaskReference

#: how the bounded problems are solved: the SQP step with the linearised torque bounds (from no
#: guess), and the step of the plan within the torque limits, tracking or with its task relaxed
SQP_STEP = QPSettings("sqp step", eps_rel=0.0, max_iter=10_000)
TRACKING = QPSettings("tracking", eps_rel=0.0, guess="equality")
RELAXED = QPSettings("relaxed", eps_rel=QP_EPS, max_iter=10_000, guess="equality")
#: a globalised step's sufficient decrease (Armijo) and its shortest trial
ARMIJO, MIN_STEP = 1e-4, 1e-6
#: the weight ω_j of a knot past the run's end (small, not zero: J_R stays invertible)
OUTSIDE_WEIGHT = 1e-6


def receding_origin(controller: RecedingHorizon, plant: str = "ideal") -> Origin:
    """The origin of a receding-horizon run: method "RH", its W, d, H (as `preview`), the plant,
    whether it keeps the torque limits, its terminal condition and its label."""
    c = controller
    return Origin(RECEDING, c.weighting, c.damping, c.knots, plant, c.torque_bounds, c.rest, c.label())


@dataclass(frozen=True)
class Linearization:
    """R̄, J_R, C̄, J_C of a horizon about a plan Ū (C̄ with the rest rows when they apply), the
    knot states q_j, q̇_j (j = 0 … H, rows), and with torque bounds the real torques τ_j (H n) and
    their Jacobian."""

    R: Array
    JR: Array
    C: Array
    JC: Array
    q: Array
    qd: Array
    tau: Array | None = None
    Jtau: Array | None = None

    @property
    def cost(self) -> float:
        """Σ_j Δ ‖τ_j − τ_D,j‖²_{W_j} = ‖R̄‖² (W frozen at Ū)."""
        return float(self.R @ self.R)


@dataclass(frozen=True)
class QPSolution:
    """The step δ and the multipliers λ of the constraints (J_Rᵀ (R̄ + J_R δ) + J_Cᵀ λ = 0)."""

    delta: Array
    multipliers: Array
    bounded: bool = False


def solve_qp(lin: Linearization) -> QPSolution:
    """min ½ ‖R̄ + J_R δ‖² s.t. J_C δ = −C̄ by the range-space method of the module docstring."""
    lu = scipy.linalg.lu_factor(lin.JR)
    B = scipy.linalg.lu_solve(lu, lin.JC.T, trans=1).T  # J_C J_R⁻¹
    c = B @ lin.R - lin.C
    Q, T = np.linalg.qr(B.T)
    w = scipy.linalg.solve_triangular(T, c, trans="T")  # T⁻ᵀ c
    y = Q @ w
    delta = scipy.linalg.lu_solve(lu, y - lin.R)
    multipliers = -scipy.linalg.solve_triangular(T, w)
    return QPSolution(delta, multipliers)


def model_operations(model: SymbolicArm) -> int:
    """G, the operations of the arm's model at one knot (M, S q̇, g, J, h and the task error): what
    the size of a horizon's linearisation is estimated from (`mintorque.input_limits.horizon_bytes`)."""
    return sum(getattr(model, name).n_instructions() for name in ("M", "Sqd", "g", "J", "h", "error"))


class HorizonProblem:
    """The horizon problem of a `RecedingHorizon` on a robot and task: the CasADi linearisation,
    built once, and the SQP solve."""

    def __init__(self, robot: Robot, task: Task, controller: RecedingHorizon, hold: float = 0.0) -> None:
        if controller.torque_bounds:
            limits = robot.torque_limits
            if limits is None or len(limits) != robot.n or not all(math.isfinite(v) for v in limits):
                raise ConfigError("control.bounded: RH needs robot.torque_limits, a finite limit per joint")
            self.limits: Array | None = np.asarray(limits, dtype=float)
        else:
            self.limits = None
        try:
            self.model: SymbolicArm = symbolic_model(robot)
        except TypeError as error:
            raise ConfigError(f"receding: {error}") from None
        self.robot, self.task, self.controller = robot, task, controller
        #: the run's last sample time, t_N = N T_s: the cost counts the knots up to it
        self.end = (round(task.duration / controller.ts) + round(hold / controller.ts)) * controller.ts
        self.n, self.m, self.H = robot.n, robot.m, controller.knots
        if self.m >= self.n and controller.rest:
            raise ConfigError("control.terminal: 'rest' needs a redundant arm (more joints than task rows)")
        # the linearisation's size grows with H² n G: refused before it is built
        check_horizon(self.H, self.n, model_operations(self.model), 2 if self.limits is not None else 1)
        self._solvers = QPSolvers()
        self.function = self._build()

    def _build(self) -> ca.Function:
        c, model = self.controller, self.model
        n, m, H, dt = self.n, self.m, self.H, c.spacing
        U = ca.SX.sym("U", n, H)
        q0, qd0 = ca.SX.sym("q0", n), ca.SX.sym("qd0", n)
        X = ca.SX.sym("x_d", model.error.size1_in(1), H)
        XD, XDD = ca.SX.sym("xd_d", m, H), ca.SX.sym("xdd_d", m, H)
        select = ca.SX.sym("select", H + 1)  # one-hot: the knot of the rest condition
        Z = ca.SX.sym("Z", n, max(n - m, 0))
        gamma = 0.0 if c.gravity_compensation else 1.0
        q, qd = [q0], [qd0]
        residual, constraint, torque = [], [], []
        for j in range(H):
            u = U[:, j]
            M, Sqd, g = model.M(q[j]), model.Sqd(q[j], qd[j]), model.g(q[j])
            J = model.J(q[j])
            residual.append(M @ (u + c.damping * qd[j]) + Sqd + gamma * g)
            b = XDD[:, j] + c.kd * (XD[:, j] - J @ qd[j]) + c.kp * model.error(q[j], X[:, j])
            constraint.append(J @ u + model.h(q[j], qd[j]) - b)
            torque.append(M @ u + Sqd + g)
            q.append(q[j] + dt * qd[j] + 0.5 * dt**2 * u)
            qd.append(qd[j] + dt * u)
        Q, Qd = ca.horzcat(*q), ca.horzcat(*qd)
        qr, qdr = Q @ select, Qd @ select
        Jr = model.J(qr)
        rest = Z.T @ (qdr - Jr.T @ ca.solve(Jr @ Jr.T, Jr @ qdr))
        u = ca.vec(U)
        r, C = ca.vertcat(*residual), ca.vertcat(*constraint)
        outputs = [r, ca.jacobian(r, u), C, ca.jacobian(C, u), rest, ca.jacobian(rest, u), Q, Qd]
        names = ["r", "Jr", "C", "JC", "rest", "Jrest", "q", "qd"]
        if self.limits is not None:
            tau = ca.vertcat(*torque)
            outputs += [tau, ca.jacobian(tau, u)]
            names += ["tau", "Jtau"]
        inputs = [u, q0, qd0, X, XD, XDD, select, Z]
        f = ca.Function(
            "linearize", inputs, outputs, ["U", "q0", "qd0", "x_d", "xd_d", "xdd_d", "select", "Z"], names
        )
        return f  # SX already: no expansion to do

    def knot_times(self, t_s: float) -> Array:
        return t_s + np.arange(self.H) * self.controller.spacing

    def knot_weights(self, t_s: float) -> Array:
        """ω_j, the share of knot j's interval [t_j, t_j + Δ) inside the run (t ≤ t_N + T_s), at
        least `OUTSIDE_WEIGHT`: the cost is Σ_j ω_j Δ ‖τ_j − τ_D,j‖²_W."""
        c = self.controller
        inside = (self.end + c.ts - self.knot_times(t_s)) / c.spacing
        return np.clip(inside, OUTSIDE_WEIGHT, 1.0)

    def rest_knot(self, t_s: float) -> int | None:
        """r, the knot of the rest condition at the solve time t_s (None: not yet, or 'free')."""
        c = self.controller
        T_f = self.task.duration
        if not c.rest or t_s + self.H * c.spacing < T_f - 1e-12:
            return None
        return int(min(max(math.ceil((T_f - t_s) / c.spacing - 1e-9), 1), self.H))

    def references(self, t_s: float) -> tuple[Array, Array, Array]:
        """The error parameters, ẋ_d and ẍ_d at the knots, as the function takes them (columns)."""
        x, xd, xdd = self.task.desired_many(self.knot_times(t_s))
        return error_parameters(self.robot, x).T, xd.T, xdd.T

    def linearize(
        self,
        U: Array,
        q0: Array,
        qd0: Array,
        t_s: float,
        references: tuple[Array, Array, Array] | None = None,
        rest_knot: int | None = -1,
        Zbar: Array | None = None,
    ) -> Linearization:
        """R̄, J_R, C̄, J_C about the plan U (H × n) from (q_0, q̇_0) at the solve time t_s; the
        rest rows when `rest_knot` (default: `rest_knot(t_s)`) is not None, Z̄ made at Ū unless
        given."""
        n, H, dt = self.n, self.H, self.controller.spacing
        refs = self.references(t_s) if references is None else references
        knot = self.rest_knot(t_s) if rest_knot == -1 else rest_knot
        select = np.zeros(H + 1)
        Z: Array = np.zeros((n, max(n - self.m, 0)))
        if knot is not None:
            select[knot] = 1.0
            if Zbar is None:
                q_knot = _states(U, q0, qd0, dt)[0][knot]
                Z = np.asarray(scipy.linalg.null_space(self.robot.J(q_knot)), dtype=float)
                if Z.shape[1] != n - self.m:
                    raise np.linalg.LinAlgError("the task Jacobian lost rank at the rest knot")
            else:
                Z = Zbar
        out = self.function(np.ravel(U), q0, qd0, *refs, select, Z)
        r, Jr, C, JC, rest, Jrest, Q, Qd = (np.asarray(v) for v in out[:8])
        r = r.ravel()
        q, qd = Q.T, Qd.T
        R, JR = self._weigh(q[:H], r, Jr, self.knot_weights(t_s))
        C = C.ravel()
        if knot is not None:
            C, JC = np.concatenate((C, rest.ravel())), np.vstack((JC, Jrest))
        tau = Jtau = None
        if self.limits is not None:
            tau, Jtau = np.asarray(out[8]).ravel(), np.asarray(out[9])
        return Linearization(R, JR, C, JC, q, qd, tau, Jtau)

    def _weigh(self, q: Array, r: Array, Jr: Array, omega: Array) -> tuple[Array, Array]:
        """R = √(ω_j Δ) G_j r_j and J_R = √(ω_j Δ) G_j ∂r_j/∂U, G_j frozen at the knots q_j."""
        n, H = self.n, self.H
        scale = np.repeat(np.sqrt(omega * self.controller.spacing), n)
        w = self.controller.weighting
        if w is Weighting.I:
            return scale * r, scale[:, None] * Jr
        stacked = np.concatenate((r.reshape(H, n, 1), Jr.reshape(H, n, H * n)), axis=2)
        Ms = np.array([self.robot.M(q_j) for q_j in q])
        if w is Weighting.Minv:  # G = L⁻¹, M = L Lᵀ
            L = np.linalg.cholesky(Ms)
            weighted = np.array(
                [scipy.linalg.solve_triangular(L[j], stacked[j], lower=True) for j in range(H)]
            )
        else:  # G = M⁻¹
            weighted = np.linalg.solve(Ms, stacked)
        return scale * weighted[:, :, 0].ravel(), scale[:, None] * weighted[:, :, 1:].reshape(H * n, H * n)

    def step(self, lin: Linearization) -> QPSolution:
        """The SQP step at a linearisation: the range-space solve, or with torque bounds, when
        the linearised torques of that step leave the limits, ProxSuite's dense QP."""
        sol = solve_qp(lin)
        if self.limits is None or lin.tau is None or lin.Jtau is None:
            return sol
        limits = np.tile(self.limits, self.H)
        tau = lin.tau + lin.Jtau @ sol.delta
        if np.all(np.abs(tau) <= limits):
            return sol
        Hq, g = lin.JR.T @ lin.JR, lin.JR.T @ lin.R
        problem = BoundedLQ(Hq, g, lin.JC, -lin.C, lin.Jtau, -limits - lin.tau, limits - lin.tau)
        solution = self._solvers.solve(problem, SQP_STEP)
        if solution is None:
            return sol  # the linearised bounds cannot hold with the task: keep the task
        return QPSolution(*solution, True)

    def solve(
        self, U: Array, q0: Array, qd0: Array, t_s: float, iterations: int, globalize: bool = False
    ) -> tuple[Array, Linearization]:
        """`iterations` Gauss–Newton SQP steps from the plan U (H × n); the new plan and the last
        linearisation (about the plan before the last step). Full steps (a real-time iteration
        from a warm start), or with `globalize` (a cold start, far from any solution, where full
        steps can run away) each step backtracked on the ℓ₁ merit ½ ‖R‖² + ρ ‖C‖₁, ρ above the
        largest multiplier, until it decreases enough (Armijo, halving the step)."""
        refs = self.references(t_s)
        knot = self.rest_knot(t_s)
        U = np.array(U, dtype=float)
        lin = None
        for _ in range(iterations):
            lin = self.linearize(U, q0, qd0, t_s, refs, knot)
            qp = self.step(lin)
            delta = qp.delta.reshape(self.H, self.n)
            if not globalize:
                U = U + delta
                continue
            rho = 1.1 * float(np.abs(qp.multipliers).max(initial=0.0)) + 1.0
            merit = 0.5 * lin.R @ lin.R + rho * np.abs(lin.C).sum()
            slope = float(lin.R @ (lin.JR @ qp.delta)) - rho * np.abs(lin.C).sum()  # J_C δ = −C̄
            alpha = 1.0
            while alpha > MIN_STEP:
                trial = self.linearize(U + alpha * delta, q0, qd0, t_s, refs, knot)
                value = 0.5 * trial.R @ trial.R + rho * np.abs(trial.C).sum()
                if np.isfinite(value) and value <= merit + ARMIJO * alpha * min(slope, 0.0):
                    break
                alpha *= 0.5
            U = U + alpha * delta
        assert lin is not None
        return U, lin


def _states(U: Array, q0: Array, qd0: Array, dt: float) -> tuple[Array, Array]:
    """The knot states q_j, q̇_j (j = 0 … H) of the double integrator, in NumPy."""
    q, qd = [np.asarray(q0, dtype=float)], [np.asarray(qd0, dtype=float)]
    for u in np.asarray(U).reshape(-1, len(q[0])):
        q.append(q[-1] + dt * qd[-1] + 0.5 * dt**2 * u)
        qd.append(qd[-1] + dt * u)
    return np.array(q), np.array(qd)


@dataclass(frozen=True)
class RecedingStep(Step):
    """A control step: q̈, τ, and whether a torque bound made the task give way (`relaxed`)."""

    relaxed: bool = False


_ONE_RUN = (
    "RecedingController: it has planned a run already (its plan and counts are that run's); make a new one"
)


@dataclass
class RecedingController:
    """The closed loop's controller (`mintorque.simulation.loop.Controller`): called once per
    sample with (q, q̇, ref) in order (sample k at t_k = k T_s), it re-plans every m samples and
    returns the corrected knot's q̈_k and τ_k. Its loop is `mintorque.simulation.simulate` with
    `scheme` (the instantaneous scheme of the same W, gains and compensation,
    `RecedingHorizon.scheme`) and the controller itself, which `run` calls::

        stepper = RecedingController(robot, task, RecedingHorizon(knots=20), hold)
        run = stepper.run(q0)  # simulate(robot, task, stepper.scheme, q0, hold, controller=stepper)

    Its `finish` makes the run's origin method "RH" and adds the solves, their time and the
    loop's wall time per sample to its extra. A controller plans one run: `run`, or a call after
    `finish`, refuses a second (make a new one)."""

    robot: Robot
    task: Task
    controller: RecedingHorizon
    hold: float = 0.0
    problem: HorizonProblem = field(init=False)
    scheme: Scheme = field(init=False)
    k: int = field(default=0, init=False)
    plan: Array | None = field(default=None, init=False)
    solved_at: int = field(default=0, init=False)
    solves: int = field(default=0, init=False)
    solve_time: float = field(default=0.0, init=False)
    started: float | None = field(default=None, init=False)
    finished: bool = field(default=False, init=False)
    _qp: Any = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        self.problem = HorizonProblem(self.robot, self.task, self.controller, self.hold)
        self.scheme = self.controller.scheme()

    def _replan(self, q: Array, qd: Array) -> None:
        c = self.controller
        n, H = self.robot.n, c.knots
        t_s = self.k * c.ts
        if self.plan is None:
            U, iterations = np.zeros((H, n)), c.first_iterations
        else:
            shift = min(round((self.k - self.solved_at) * c.ts / c.spacing), H)
            U = np.vstack((self.plan[shift:], np.repeat(self.plan[-1:], shift, axis=0)))
            iterations = c.iterations
        started = time.perf_counter()
        self.plan, _ = self.problem.solve(U, q, qd, t_s, iterations, globalize=self.plan is None)
        self.solve_time += time.perf_counter() - started
        self.solved_at, self.solves = self.k, self.solves + 1

    def __call__(self, q: Array, qd: Array, ref: TaskReference) -> RecedingStep:
        c = self.controller
        if self.finished:
            raise RuntimeError(_ONE_RUN)
        if self.started is None:
            self.started = time.perf_counter()
        if self.plan is None or self.k - self.solved_at >= c.every:
            self._replan(q, qd)
        assert self.plan is not None
        j = min(int((self.k - self.solved_at) * c.ts / c.spacing + 1e-9), c.knots - 1)
        u = self.plan[j]
        self.k += 1
        robot = self.robot
        M, J = robot.M(q), robot.J(q)
        b = self.scheme.task_rhs(robot, q, qd, ref)
        MinvJT = np.linalg.solve(M, J.T)
        qdd = u + MinvJT @ np.linalg.solve(J @ MinvJT, b - J @ u)
        n_k = robot.n_vec(q, qd)
        tau = M @ qdd + n_k
        limits = self.problem.limits
        if limits is None or np.all(np.abs(tau) <= limits):
            return RecedingStep(qdd, tau)
        return self._bounded(M, J, b, n_k, u, limits)

    def run(
        self, q0: Array, progress: Callable[[int], None] | None = None, plant: Plant | None = None
    ) -> Run:
        """The closed loop of this controller on its robot and task from rest at q0, on `plant`
        (the ideal one by default): `mintorque.simulation.simulate` with samples k = 0 … N plus
        `hold`."""
        if self.started is not None or self.finished:
            raise RuntimeError(_ONE_RUN)
        return simulate(self.robot, self.task, self.scheme, q0, self.hold, progress, plant, self)

    def finish(self, run: Run) -> Run:
        """The loop's run as a receding horizon's: origin method "RH" (`receding_origin`), and in
        its extra the solves, their time [s] and the wall time per sample [s] from the first call
        on, in place of the instantaneous scheme's window statistics."""
        self.finished = True
        elapsed = time.perf_counter() - self.started if self.started is not None else 0.0
        extra = {
            **{k: v for k, v in run.extra.items() if not k.startswith("preview_")},
            "solves": self.solves,
            "solve_time": self.solve_time,
            "step_time": elapsed / max(run.samples, 1),
        }
        return replace(run, origin=receding_origin(self.controller, run.origin.plant), extra=extra)

    def _bounded(self, M: Array, J: Array, b: Array, n_k: Array, u: Array, limits: Array) -> RecedingStep:
        """min ½ (q̈ − u)ᵀ M (q̈ − u) s.t. J q̈ = b, |M q̈ + n| ≤ τmax; relaxed (½ ρ ‖J q̈ − b‖²
        instead of J q̈ = b) when infeasible."""
        problem = BoundedLQ(M, -M @ u, J, b, M, -limits - n_k, limits - n_k)
        solvers = QPSolvers()  # new solvers at each call, started from ProxSuite's own guess
        for relaxed, settings in ((False, TRACKING), (True, RELAXED)):
            solution = solvers.solve(problem.relaxed() if relaxed else problem, settings)
            if solution is not None:
                qdd = solution[0]
                return RecedingStep(qdd, M @ qdd + n_k, relaxed)
        raise np.linalg.LinAlgError("the torque limits cannot hold at this state")
