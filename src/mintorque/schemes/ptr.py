"""PTR, peak torque reduction (Li, Goldenberg & Zu 1997): one control step, the NumPy reference.

Unlike the other schemes the unknown is the torque applied now, τ = τ_k, chosen to make the *next*
sample's MTNB torque small. At sample k, with the state (q, q̇), the sample time T_s and the task's
reference at t_{k+1} = t_k + T_s, (x₁, ẋ₁, ẍ₁) = task.desired(t_{k+1}) (past the task's end its end
point at rest):

    limits       τmin = −τmax ≤ τ ≤ τmax,  τ_c = (τmax + τmin) / 2,  s = τmax − τmin,
                 W = W_B = diag(w_b²),  w_b,i = s_min / s_i   (SPEC's diag(1/s²) times s_min²: the
                 same minimiser)
    now          M = M(q),  n_k = n(q, q̇),  R = T_s M⁻¹
    prediction   q₁ = q + T_s q̇ (fixed),  v(τ) = q̇ + R (τ − n_k)   (q̇_{k+1}, affine in τ)
    at q₁        M₁ = M(q₁),  J₁ = J(q₁),  e₁ = e(q₁, x₁)   (x₁ − f(q₁) for a position task)
    MTNB there   K = J₁ M₁⁻¹ (m × n),  P = W⁻¹ Kᵀ (K W⁻¹ Kᵀ)⁻¹ (n × m)   (= SPEC's M A at q₁)
                 y(τ) = τ_{k+1}(τ) − τ_c = P (ẍ₁ − h(q₁, v) + K (n(q₁, v) − τ_c)),  v = v(τ)
    objective    φ(τ) = ½ yᵀ W y + ½ ε (τ − τ_c)ᵀ W (τ − τ_c),  ε = PTR_REGULARISATION
    task         J₁ v(τ) = ẋ₁ + K_V e₁   ⇔   A τ = b,  A = T_s J₁ M⁻¹,
                 b = ẋ₁ + K_V e₁ − J₁ (q̇ − T_s M⁻¹ n_k),  K_V = kv I (SEED_KV = K_P / K_D)

Why ε: y lies in the m-dimensional range of P, so where n > 2m (a 7-joint arm with a position task)
the torques that reach SPEC's minimum form a set, not a point; the small ε W term picks among the
near-minimisers the torque nearest mid-range.

The quadratic model (`PTRProblem.at`, once per sample). At the fixed q₁ both velocity terms are
quadratic forms of v: n(q₁, v) = g₁ + Σ_ij v_i v_j Bn_ij and h(q₁, v) = h₀ + Σ_ij v_i v_j Bh_ij
(h₀ = h(q₁, 0), zero up to rounding), the symmetric coefficients found by polarisation with the
unit vectors, 1 + n(n+1)/2 evaluations of each at q₁ (F = n(q₁, ·) or h(q₁, ·)):

    B_ii = F(e_i) − F(0),   B_ij = B_ji = (F(e_i + e_j) − F(e_i) − F(e_j) + F(0)) / 2   (i < j).

So y is exactly quadratic in v, y(v) = y₀ + Σ_ij v_i v_j G_ij with y₀ = P (ẍ₁ − h₀ + K (g₁ − τ_c))
and G_ij = P (−Bh_ij + K Bn_ij) (`PTRProblem.G`, n × n × n, G[i, j] = G_ij), and everything after
is algebra: Dv = ∂y/∂v (column j = 2 Σ_i v_i G_ij), D = ∂y/∂τ = Dv R, the gradient
g = Dᵀ W y + ε W (τ − τ_c) and the exact Hessian H = Dᵀ W D + Rᵀ S R + ε W with
S = 2 Σ_l (W y)_l G^(l), G^(l)_ij = (G_ij)_l. Along a step s, y changes exactly by
Δy = D s + Σ_ij (R s)_i (R s)_j G_ij, and φ by Δφ = Δyᵀ W (y + Δy/2) + ε sᵀ W (τ − τ_c + s/2)
(`PTRProblem.change`, with no cancellation of two near values).

Newton–SQP (`newton`, at most PTR_ITERATIONS iterations) from τ₀ = the guess, MTNB's torque at t_k
(`PeakTorqueReduction.guess`). Iteration i at τ_i:

1. H_i and g_i at τ_i. The QP's Hessian is augmented along the task's rows (`task_weight`),

       σ = 10 n max(max|H_i|, ε max w) / max(max|A|, tiny)²,   Q = H_i + σ AᵀA,

   the model ½ (τ − τ_i)ᵀ H_i (τ − τ_i) + g_iᵀ (τ − τ_i) + ½ σ ‖A τ − b‖² written in τ, whose
   minimiser on A τ = b is the same as without σ; r = g_i − H_i τ_i − σ Aᵀ b. If the Cholesky factor
   of Q fails, Q + μ W with μ = ε 10^j, j = 1, 2, … the first j (at most PTR_SHIFTS) whose factor
   succeeds, and r − μ W τ_i (the shift is centred at τ_i).
2. The QP min ½ τᵀ Q τ + rᵀ τ s.t. A τ = b, τmin ≤ τ ≤ τmax, for τ̂ (τ_i plus the Newton step).
3. d = τ̂ − τ_i. At i = 0 τ₁ = τ̂ (the guess need not be feasible). At i ≥ 1: if ‖d‖∞ ≤
   PTR_STEP_TOLERANCE (1 + ‖τ̂‖∞), τ = τ̂ and stop (converged). Else backtrack α = 1, ½, … (at most
   PTR_HALVINGS halvings) to the first with Δφ(τ_i, α d) ≤ 0; none: stop at τ_i, converged when
   ‖d‖∞ ≤ PTR_NOISE (1 + ‖τ_i‖∞) (the Newton step is at the rounding floor of φ's change), not
   converged otherwise. τ_{i+1} = τ_i + α d; stop (converged) once α ‖d‖∞ ≤ PTR_STEP_TOLERANCE
   (1 + ‖τ_{i+1}‖∞).
4. At PTR_ITERATIONS (50) the step ends not converged (still within the limits and on the task).

Relaxed: when the first QP (i = 0) has no solution (no τ within the limits meets A τ = b; the set
is the same at every iteration of the sample), the sample is relaxed from then on: the merit is
φ + ½ ρ ‖A τ − b‖² with ρ = SLACK_WEIGHT max(1, max|Q₀|) / max(max|A|, tiny)² (`relaxed_weight`;
Q₀ the first QP's Q as step 1 builds it, σ AᵀA included and shifted if it was; A's rows are of
order T_s, and the weight is relative to a unit-scaled task row), held for the sample; its
gradient and Hessian add ρ Aᵀ (A τ − b) and ρ AᵀA, its change ρ (A s)ᵀ (A τ − b + A s / 2), and
the QPs have no equality rows and no σ (ρ AᵀA is already in H). The step reports stage "qp" or
"relaxed" and the slack ‖b − A τ‖ (rounding-small at stage "qp").

Choices this module makes, beyond the equations:

- H is symmetrised, ½ (H + Hᵀ), before σ AᵀA is added and Q's Cholesky test (NumPy's, LAPACK
  potrf); μ = ε · 10.0**j. When no μ up to ε 10⁴⁰ gives a factor (only with non-finite terms), the
  step raises LinAlgError.
- The relaxed stage's first QP is built anew at τ₀ from H₀ + ρ AᵀA (and g₀ + ρ Aᵀ (A τ₀ − b)),
  without σ, whose Cholesky test and μ are then those of step 1 again; ρ itself uses the Q₀ of the
  QP that had no solution (H₀ + σ AᵀA, shifted if it was). "tiny" is the least positive normal
  double.
- Each QP is handed to ProxSuite (`QPSolvers`, absolute tolerance QP_EPS, relative 0) scaled: the
  cost by 1 / max|Q| (Q is of order T_s², far below ProxSuite's absolute tolerance; unrelaxed, its
  largest entries are σ AᵀA's, of order 10 n max|H|) and each row of A τ = b by 1 / max_j |A_ij|;
  the minimiser is the same. Every QP starts from ProxSuite's own
  guess (no warm start), so a step does not depend on the ones before it.
- ProxSuite's answer is then made exact (`polish`): the bounds it holds within ACTIVE_SHARE of
  their range are fixed, the equality-constrained problem in the other torques is solved by its
  KKT system, and bounds are fixed or freed (one at a time, the most violated first) until the
  point is within the limits and every fixed bound's multiplier has the sign of an active bound.
  If that takes more than 2n + 2 changes, or the KKT system is singular, ProxSuite's answer is kept.
- A QP ProxSuite does not solve (its iteration limit; the relaxed QPs, whose ρ AᵀA outweighs the
  rest of Q by up to ~1e11, are the ones that reach it) is handed to the same active-set
  iteration (`exact`) from τ_i clipped to the limits; its answer, when it finds one, is the QP's
  minimiser (it meets the KKT conditions). A first QP that neither solves is taken as infeasible
  (the relaxed stage); a relaxed one at i = 0 that neither solves raises LinAlgError.
- A later QP of the sample (i ≥ 1) that neither solves ends the iterations at τ_i, which meets the
  task and the limits (not converged; that QP is not counted in `PTRStep.iterations`). Otherwise
  `iterations` counts the iterations, i + 1 for a step that ends in iteration i.
- The answer is clipped to [τmin, τmax] (it moves by rounding only) and q̈_k = M⁻¹ (τ_k − n_k).
- With `gravity_compensation`, only the guess changes (MTNB measuring τ − g, as
  `Scheme(gravity_compensation=True)`); φ is PTR's own, the whole next torque.
- The loop adaptor (`PeakTorqueReduction.on`) counts its calls, k = 0, 1, …, and reads the task at
  t_{k+1} = (k + 1) T_s; the scheme given to the loop must have the same T_s.

How it behaves (measured on the tests' random states): where the answer is a vertex (n − m torques
at a limit, nearly every step of the seed's 3R) two QPs settle it (the second's d is zero). With the
σ AᵀA of step 1, Q is positive definite across the task's rows, and where φ restricted to A τ = b
is convex the shift is none or the first, μ = 10 ε: inside limits ten times the seed's the 3R's
steps end in 2–5 iterations. A step whose last Newton step is below φ's rounding floor stops on
the line search, converged when that step is within PTR_NOISE (its τ is then known to about that
much; of the 32 states at the wider limits one stops with ‖d‖∞ = 1.5e-8 (1 + ‖τ‖∞), not
converged, a KKT point within 2e-8 of SLSQP's answer). On the Panda φ restricted to the task has
negative curvatures (~ −4e-6 against ε W ~ 2e-8): Q is shifted (μ ~ 1e-3) and the steps crawl
towards the limits that settle the answer; 9 of 22 states stop at PTR_ITERATIONS (`converged`
false) off the KKT point, still within the limits, on the task and below the merit of τ₁.
With σ AᵀA in Q, ProxSuite (its own first guess, default infeasibility tolerance) sometimes calls a
feasible QP primal infeasible: a first QP so judged relaxes the sample (27 of the 1823 steps of
the seed's long path, slack ~2e-10), a later one ends the step at τ_i (one of 32 3R states at the
wider limits), where `exact` does not find the minimiser either.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mintorque.exceptions import ConfigError
from mintorque.robots.base import Array, Robot
from mintorque.schemes.bounded import BoundedStep
from mintorque.schemes.lq import QP_EPS, SLACK_WEIGHT, BoundedLQ, QPSettings, QPSolvers
from mintorque.schemes.objectives import range_span, range_weights
from mintorque.schemes.scheme import SEED_KD, SEED_KP, SEED_KV, SEED_TS, Scheme
from mintorque.tasks.base import Task
from mintorque.tasks.reference import TaskReference

#: ε of the objective's ½ ε (τ − τ_c)ᵀ W (τ − τ_c): the choice among near-minimisers
PTR_REGULARISATION = 1e-6
#: the most Newton iterations (QPs) of one step
PTR_ITERATIONS = 50
#: the most halvings of a line search
PTR_HALVINGS = 30
#: the iterations stop once a step ‖α d‖∞ is at most this times 1 + ‖τ‖∞
PTR_STEP_TOLERANCE = 1e-12
#: a step whose line search finds no decrease is converged when ‖d‖∞ is at most this times
#: 1 + ‖τ_i‖∞ (the Newton step at the rounding floor of φ's change)
PTR_NOISE = 1e-8
#: the most shifts μ = ε 10^j, j = 1, …, PTR_SHIFTS, that make a Hessian positive definite
PTR_SHIFTS = 40
#: a bound ProxSuite holds within this share of its range (s_i) is fixed first by `polish`
ACTIVE_SHARE = 1e-7

#: ProxSuite's infeasibility tolerance for PTR's QPs (its default 1e-4 calls some feasible ones
#: infeasible: the task rows' curvature σ AᵀA makes their scales far apart)
PTR_INFEASIBLE = 1e-12

#: the two kinds of QP: the task kept, and the task relaxed into the cost (large slack weight)
SETTINGS = {
    "qp": QPSettings("ptr qp", eps_rel=0.0, max_iter=1_000, eps_infeasible=PTR_INFEASIBLE),
    "relaxed": QPSettings("ptr relaxed", eps_rel=QP_EPS, max_iter=10_000, eps_infeasible=PTR_INFEASIBLE),
}

#: the message of an arm without a finite torque limit on every joint
NEEDS_LIMITS = (
    "control.method: PTR keeps the torque limits and needs robot.torque_limits "
    "(a finite limit for every joint)"
)


def torque_max(robot: Robot) -> Array:
    """τmax of every joint (the robot's symmetric `torque_limits`); ConfigError without a finite,
    positive limit on each, or with ranges more than MAX_RANGE_RATIO apart (W_B's conditioning)."""
    span = range_span(robot.torque_limits, robot.n, "PTR", NEEDS_LIMITS)
    return span / 2.0


def polarised(F: Array, n: int) -> Array:
    """The symmetric coefficients B (n × n × …) of the quadratic form F(v) − F(0) from its values
    at the rows of `unit_velocities(n)`: F(0), F(e_i), F(e_i + e_j) for i < j."""
    F0, Fi = F[0], F[1 : 1 + n]
    B = np.empty((n, n, *F0.shape))
    for i in range(n):
        B[i, i] = Fi[i] - F0
    k = 1 + n
    for i in range(n):
        for j in range(i + 1, n):
            B[i, j] = B[j, i] = (F[k] - Fi[i] - Fi[j] + F0) / 2
            k += 1
    return B


def unit_velocities(n: int) -> Array:
    """The 1 + n(n+1)/2 velocities of the polarisation, rows 0, e_i, then e_i + e_j (i < j)."""
    V = np.zeros((1 + n + n * (n - 1) // 2, n))
    V[1 + np.arange(n), np.arange(n)] = 1.0
    k = 1 + n
    for i in range(n):
        for j in range(i + 1, n):
            V[k, i] = V[k, j] = 1.0
            k += 1
    return V


def quadratic(G: Array, u: Array, v: Array) -> Array:
    """Σ_ij u_i v_j G[i, j]."""
    return np.asarray(np.einsum("i,j,ij...->...", u, v, G))


@dataclass(frozen=True)
class Point:
    """What the iterations use at one τ: v(τ), y, Dv = ∂y/∂v, D = ∂y/∂τ."""

    tau: Array
    v: Array
    y: Array
    Dv: Array
    D: Array


@dataclass(frozen=True, eq=False)
class PTRProblem:
    """The quantities of one sample (see the module): M, n_k, M⁻¹ and R = T_s M⁻¹ now; q₁, M₁, J₁ at
    the prediction; K, P of MTNB there; A τ = b; the limits lower ≤ τ ≤ upper, W = diag(w), τ_c; ẍ₁;
    and the quadratic model: g₁ = n(q₁, 0), h₀ = h(q₁, 0), Bn, Bh (n × n × n and n × n × m, Bn[i, j]
    = Bn_ij), y₀ and G (n × n × n, G[i, j] = G_ij)."""

    robot: Robot
    ts: float
    kv: float
    qd: Array
    M: Array
    Minv: Array
    n_k: Array
    q1: Array
    M1: Array
    J1: Array
    K: Array
    P: Array
    A: Array
    b: Array
    lower: Array
    upper: Array
    w: Array
    tau_c: Array
    xdd1: Array
    R: Array
    g1: Array
    h0: Array
    Bn: Array
    Bh: Array
    y0: Array
    G: Array

    @classmethod
    def at(
        cls,
        robot: Robot,
        q: Array,
        qd: Array,
        x1: Array,
        xd1: Array,
        xdd1: Array,
        kv: float,
        ts: float,
        torque_max: Array,
    ) -> PTRProblem:
        """The sample at the state (q, q̇) for the reference (x₁, ẋ₁, ẍ₁) at t_{k+1}, |τ| ≤ τmax:

        q₁ = q + T_s q̇, K = J₁ M₁⁻¹, P = W⁻¹ Kᵀ (K W⁻¹ Kᵀ)⁻¹, A = T_s J₁ M⁻¹,
        b = ẋ₁ + kv e(q₁, x₁) − J₁ (q̇ − T_s M⁻¹ n_k), W = diag((s_min / s)²), s = 2 τmax, R = T_s M⁻¹,
        and the quadratic model of y by polarisation (the module)."""
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        upper = np.asarray(torque_max, dtype=float)
        lower = -upper
        w = range_weights(upper - lower) ** 2
        M = np.asarray(robot.M(q))
        Minv = np.linalg.inv(M)
        n_k = np.asarray(robot.n_vec(q, qd))
        q1 = q + ts * qd
        M1, J1 = np.asarray(robot.M(q1)), np.asarray(robot.J(q1))
        K = np.linalg.solve(M1, J1.T).T
        WinvKt = K.T / w[:, None]
        P = np.linalg.solve(K @ WinvKt, WinvKt.T).T
        A = ts * J1 @ Minv
        e1 = robot.task_error(q1, np.asarray(x1, dtype=float))
        b = np.asarray(xd1, dtype=float) + kv * e1 - J1 @ (qd - ts * Minv @ n_k)
        tau_c = 0.5 * (upper + lower)
        xdd1 = np.asarray(xdd1, dtype=float)
        R = ts * Minv
        V = unit_velocities(len(qd))
        Q1 = np.broadcast_to(q1, V.shape).copy()
        N = np.asarray(robot.along(robot.n_vec, Q1, V))
        Hv = np.asarray(robot.along(robot.h, Q1, V))
        g1, h0 = N[0], Hv[0]
        Bn, Bh = polarised(N, len(qd)), polarised(Hv, len(qd))
        y0 = P @ (xdd1 - h0 + K @ (g1 - tau_c))
        G = (-Bh + Bn @ K.T) @ P.T
        return cls(
            robot,
            ts,
            kv,
            qd,
            M,
            Minv,
            n_k,
            q1,
            M1,
            J1,
            K,
            P,
            A,
            b,
            lower,
            upper,
            w,
            tau_c,
            xdd1,
            R,
            g1,
            h0,
            Bn,
            Bh,
            y0,
            G,
        )

    @property
    def n(self) -> int:
        return len(self.qd)

    def v(self, tau: Array) -> Array:
        """q̇_{k+1} = q̇ + R (τ − n_k), R = T_s M⁻¹."""
        return self.qd + self.R @ (np.asarray(tau, dtype=float) - self.n_k)

    def model(self, v: Array) -> tuple[Array, Array, Array]:
        """n(q₁, v), h(q₁, v) and y at the velocity v, from the quadratic model."""
        v = np.asarray(v, dtype=float)
        return (
            self.g1 + quadratic(self.Bn, v, v),
            self.h0 + quadratic(self.Bh, v, v),
            self.y0 + quadratic(self.G, v, v),
        )

    def point(self, tau: Array) -> Point:
        """v(τ), y(τ) = y₀ + Σ_ij v_i v_j G_ij, Dv (column j = 2 Σ_i v_i G_ij) and D = Dv R."""
        tau = np.asarray(tau, dtype=float)
        v = self.v(tau)
        y = self.y0 + quadratic(self.G, v, v)
        Dv = 2.0 * np.einsum("i,ijl->lj", v, self.G)
        return Point(tau, v, y, Dv, Dv @ self.R)

    def y(self, tau: Array) -> Array:
        """τ_{k+1} − τ_c = P (ẍ₁ − h(q₁, v) + K (n(q₁, v) − τ_c)), v = v(τ) (the quadratic model)."""
        return self.point(tau).y

    def jacobian(self, tau: Array) -> Array:
        """D = ∂y/∂τ = Dv R, column j of Dv = ∂y/∂v_j = 2 Σ_i v_i G_ij."""
        return self.point(tau).D

    def objective(self, tau: Array, rho: float = 0.0) -> float:
        """φ(τ) = ½ yᵀ W y + ½ ε (τ − τ_c)ᵀ W (τ − τ_c) (+ ½ ρ ‖A τ − b‖², the relaxed merit)."""
        y, u = self.y(tau), np.asarray(tau, dtype=float) - self.tau_c
        value = float(0.5 * y @ (self.w * y) + 0.5 * PTR_REGULARISATION * u @ (self.w * u))
        if rho:
            e = self.A @ tau - self.b
            value += 0.5 * rho * float(e @ e)
        return value

    def gradient(self, tau: Array, rho: float = 0.0) -> Array:
        """∇φ(τ) = Dᵀ W y + ε W (τ − τ_c) (+ ρ Aᵀ (A τ − b))."""
        return self._gradient(self.point(tau), rho)

    def _gradient(self, p: Point, rho: float) -> Array:
        g = p.D.T @ (self.w * p.y) + PTR_REGULARISATION * self.w * (p.tau - self.tau_c)
        if rho:
            g = g + rho * self.A.T @ (self.A @ p.tau - self.b)
        return np.asarray(g)

    def hessian(self, tau: Array, rho: float = 0.0) -> Array:
        """∇²φ(τ) = Dᵀ W D + Rᵀ S R + ε W, S = 2 Σ_l (W y)_l G^(l) (+ ρ AᵀA), symmetrised."""
        return self._hessian(self.point(tau), rho)

    def _hessian(self, p: Point, rho: float) -> Array:
        S = 2.0 * (self.G @ (self.w * p.y))
        H = p.D.T @ (self.w[:, None] * p.D) + self.R.T @ S @ self.R + PTR_REGULARISATION * np.diag(self.w)
        if rho:
            H = H + rho * self.A.T @ self.A
        return np.asarray(0.5 * (H + H.T))

    def change(self, tau: Array, s: Array, rho: float = 0.0) -> float:
        """φ(τ + s) − φ(τ) (+ the change of ½ ρ ‖A τ − b‖²), without the cancellation of two near
        values: Δy = D s + Σ_ij (R s)_i (R s)_j G_ij exactly, Δφ = Δyᵀ W (y + Δy/2) +
        ε sᵀ W (τ − τ_c + s/2) (+ ρ (A s)ᵀ (A τ − b + A s/2))."""
        return self._change(self.point(tau), np.asarray(s, dtype=float), rho)

    def _change(self, p: Point, s: Array, rho: float) -> float:
        Rs = self.R @ s
        dy = p.D @ s + quadratic(self.G, Rs, Rs)
        u = p.tau - self.tau_c
        value = float(dy @ (self.w * (p.y + 0.5 * dy)) + PTR_REGULARISATION * s @ (self.w * (u + 0.5 * s)))
        if rho:
            As = self.A @ s
            value += rho * float(As @ (self.A @ p.tau - self.b + 0.5 * As))
        return value

    def residual(self, tau: Array) -> float:
        """‖b − A τ‖: how far τ is from the task."""
        return float(np.linalg.norm(self.b - self.A @ tau))

    def qp(self, tau: Array, rho: float = 0.0) -> BoundedLQ:
        """The Newton QP at τ_i = tau: Q = H + σ AᵀA (`task_weight`) made positive definite (+ μ W,
        see the module), r = g − (H + μ W) τ_i − σ Aᵀ b, A τ = b, lower ≤ τ ≤ upper; with rho > 0
        the relaxed merit's, Q = H + ρ AᵀA (+ μ W), r = g − Q τ_i, no σ and no equality rows."""
        return self._qp(self.point(tau), rho)

    def _qp(self, p: Point, rho: float) -> BoundedLQ:
        H, g = self._hessian(p, rho), self._gradient(p, rho)
        W = np.diag(self.w)
        if rho:  # relaxed: ρ AᵀA is already in H
            base, r0 = H, g - H @ p.tau
        else:  # curvature along the task's rows: the same minimiser on A τ = b
            sigma = task_weight(H, self.w, self.A)
            base, r0 = H + sigma * self.A.T @ self.A, g - H @ p.tau - sigma * self.A.T @ self.b
        Q = base
        for j in range(PTR_SHIFTS + 1):
            if j:
                Q = base + (PTR_REGULARISATION * 10.0**j) * W
            try:
                np.linalg.cholesky(Q)
                break
            except np.linalg.LinAlgError:
                continue
        else:
            raise np.linalg.LinAlgError("the PTR Hessian was not made positive definite")
        r = r0 - (Q - base) @ p.tau  # the shift μ W is centred at τ_i
        A, b = (self.A, self.b) if not rho else (np.zeros((0, self.n)), np.zeros(0))
        return BoundedLQ(Q, r, A, b, np.eye(self.n), self.lower, self.upper)


@dataclass(frozen=True)
class PTRStep(BoundedStep):
    """A PTR step: q̈_k, τ_k, the stage ("qp" or "relaxed"), the slack ‖b − A τ_k‖, the Newton
    iterations (QPs) it took and whether they ended on the step test (`converged`): the Newton
    step d, or the step α d taken, within PTR_STEP_TOLERANCE (1 + ‖τ‖∞), or, when no α ≥ 2⁻³⁰
    decreased the merit (τ_k is then τ_i), d within PTR_NOISE (1 + ‖τ_i‖∞). False when no α
    decreased the merit and d is larger, a later QP was not solved, or PTR_ITERATIONS were
    reached."""

    iterations: int = 0
    converged: bool = False


def polish(problem: BoundedLQ, x: Array) -> Array:
    """The exact minimiser of `problem` (C = I: bounds l ≤ z ≤ u, strictly convex) near ProxSuite's
    answer x (`exact`), or x itself when that fails."""
    z = exact(problem, x)
    return x if z is None else z


def exact(problem: BoundedLQ, x: Array) -> Array | None:
    """The exact minimiser of `problem` (C = I: bounds l ≤ z ≤ u, strictly convex) from x by its
    active set: the bounds x holds within ACTIVE_SHARE of their range fixed, the KKT system of the
    rest solved, then the most violated bound fixed, or the fixed bound of the worst multiplier
    freed, until neither is left (a point within the bounds, on A z = b, whose multipliers have
    the signs of its active bounds); None after 2n + 2 changes or with a singular KKT system."""
    Q, r, A, b, l, u = problem.Q, problem.r, problem.A, problem.b, problem.l, problem.u
    nz, me = Q.shape[0], A.shape[0]
    span = np.where(np.isfinite(u - l), u - l, 1.0)
    at_l = x <= l + ACTIVE_SHARE * span
    at_u = ~at_l & (x >= u - ACTIVE_SHARE * span)
    ends = np.concatenate((l, u))
    scale = 1.0 + float(np.max(np.abs(ends[np.isfinite(ends)]), initial=0.0))
    for _ in range(2 * nz + 2):
        fixed = at_l | at_u
        free = ~fixed
        z = np.where(at_l, l, np.where(at_u, u, 0.0))
        nf = int(free.sum())
        kkt = np.zeros((nf + me, nf + me))
        kkt[:nf, :nf] = Q[np.ix_(free, free)]
        kkt[:nf, nf:] = A[:, free].T
        kkt[nf:, :nf] = A[:, free]
        rhs = np.concatenate((-r[free] - Q[np.ix_(free, fixed)] @ z[fixed], b - A[:, fixed] @ z[fixed]))
        try:
            sol = np.linalg.solve(kkt, rhs)
        except np.linalg.LinAlgError:
            return None
        if not np.all(np.isfinite(sol)):
            return None
        z[free] = sol[:nf]
        lam = sol[nf:]
        # Q z + r + Aᵀ λ + μ = 0: μ ≥ 0 at an upper bound, ≤ 0 at a lower one
        mu = -(Q @ z + r + A.T @ lam)
        grad = float(np.max(np.abs(Q @ z + r), initial=0.0)) + float(np.max(np.abs(A.T @ lam), initial=0.0))
        below = np.where(free, l - z, 0.0)
        above = np.where(free, z - u, 0.0)
        wrong = np.where(at_l, mu, 0.0) + np.where(at_u, -mu, 0.0)  # > 0: the bound pulls the wrong way
        violation = np.maximum(below, above)
        worst_v, worst_m = float(violation.max(initial=0.0)), float(wrong.max(initial=0.0))
        if worst_v <= 1e-12 * scale and worst_m <= 1e-12 * (1.0 + grad):
            return np.clip(z, l, u)
        if worst_v / scale >= worst_m / (1.0 + grad):
            j = int(np.argmax(violation))
            at_l[j], at_u[j] = below[j] > 0, above[j] > 0
        else:
            j = int(np.argmax(wrong))
            at_l[j] = at_u[j] = False
    return None


def _scaled(problem: BoundedLQ) -> BoundedLQ:
    """The same minimiser, the cost scaled by 1 / max|Q| and each row of A z = b by 1 / max|row|."""
    c = 1.0 / float(np.abs(problem.Q).max())
    rows = np.abs(problem.A).max(axis=1, initial=0.0)
    rows = np.where(rows > 0, 1.0 / np.where(rows > 0, rows, 1.0), 1.0)
    A, b = problem.A * rows[:, None], problem.b * rows
    return BoundedLQ(c * problem.Q, c * problem.r, A, b, problem.C, problem.l, problem.u)


def solve_qp(solvers: QPSolvers, kind: str, problem: BoundedLQ, start: Array) -> Array | None:
    """`problem`'s minimiser by ProxSuite (scaled, see the module) made exact by `polish`; when
    ProxSuite does not solve it, `exact` from `start` clipped to the bounds; None when neither does."""
    scaled = _scaled(problem)
    solution = solvers.solve(scaled, SETTINGS[kind])
    if solution is None:
        return exact(scaled, np.clip(start, scaled.l, scaled.u))
    return polish(scaled, solution[0])


def newton(problem: PTRProblem, guess: Array, solvers: QPSolvers | None = None) -> PTRStep:
    """τ_k by the Newton–SQP iterations of the module from τ₀ = guess, and q̈_k = M⁻¹ (τ_k − n_k)."""
    solvers = solvers or QPSolvers()
    tau = np.asarray(guess, dtype=float).copy()
    stage, rho, iterations, converged = "qp", 0.0, 0, False
    for i in range(PTR_ITERATIONS):
        point = problem.point(tau)
        qp = problem._qp(point, rho)
        x = solve_qp(solvers, stage, qp, tau)
        if x is None and i == 0:  # no τ within the limits meets the task: relaxed from now on
            stage, rho = "relaxed", relaxed_weight(qp.Q, problem.A)
            x = solve_qp(solvers, stage, problem._qp(point, rho), tau)
            if x is None:
                raise np.linalg.LinAlgError("the relaxed PTR problem was not solved")
        if x is None:  # a later QP not solved: τ_i meets the task and the limits
            break
        iterations = i + 1
        d = x - tau
        if i == 0:
            tau = x
            continue
        if np.max(np.abs(d)) <= PTR_STEP_TOLERANCE * (1.0 + np.max(np.abs(x))):
            tau, converged = x, True
            break
        alpha = 1.0
        for _ in range(PTR_HALVINGS + 1):
            if problem._change(point, alpha * d, rho) <= 0.0:
                break
            alpha *= 0.5
        else:  # no decrease along d: τ_i kept, converged when d is at φ's rounding floor
            converged = bool(np.max(np.abs(d)) <= PTR_NOISE * (1.0 + np.max(np.abs(tau))))
            break
        tau = tau + alpha * d
        if alpha * np.max(np.abs(d)) <= PTR_STEP_TOLERANCE * (1.0 + np.max(np.abs(tau))):
            converged = True
            break
    tau = np.clip(tau, problem.lower, problem.upper)
    qdd = np.linalg.solve(problem.M, tau - problem.n_k)
    return PTRStep(qdd, tau, stage, problem.residual(tau), iterations, converged)


def task_weight(H: Array, w: Array, A: Array) -> float:
    """σ of the unrelaxed QP's Q = H + σ AᵀA: 10 n max(max|H|, ε max w) / max(max|A|, tiny)²."""
    a = max(float(np.abs(A).max(initial=0.0)), float(np.finfo(float).tiny))
    big = max(float(np.abs(H).max()), PTR_REGULARISATION * float(np.max(w)))
    return 10.0 * len(w) * big / a**2


def relaxed_weight(Q: Array, A: Array) -> float:
    """ρ of the relaxed merit: SLACK_WEIGHT max(1, max|Q|) / max(max|A|, tiny)², Q the first QP's."""
    a = max(float(np.abs(A).max(initial=0.0)), float(np.finfo(float).tiny))
    return SLACK_WEIGHT * max(1.0, float(np.abs(Q).max())) / a**2


@dataclass
class PeakTorqueReduction:
    """PTR with the task feedback K_V = kv I and sample time T_s = ts; its guess is MTNB's torque
    with the gains K_P = kp I, K_D = kd I (measuring τ − g with `gravity_compensation`)."""

    kp: float = SEED_KP
    kd: float = SEED_KD
    kv: float = SEED_KV
    ts: float = SEED_TS
    gravity_compensation: bool = False
    _guess: Scheme = field(init=False, repr=False)
    _solvers: QPSolvers = field(default_factory=QPSolvers, init=False, repr=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.kv) and self.kv >= 0):
            raise ConfigError(f"control.kv: must be finite and non-negative, got {self.kv}")
        self._guess = Scheme(
            "MTNB", kp=self.kp, kd=self.kd, ts=self.ts, gravity_compensation=self.gravity_compensation
        )

    @classmethod
    def of(
        cls,
        robot: Robot,
        *,
        kp: float = SEED_KP,
        kd: float = SEED_KD,
        kv: float = SEED_KV,
        ts: float = SEED_TS,
        gravity_compensation: bool = False,
    ) -> PeakTorqueReduction:
        """PTR for `robot`: ConfigError unless it has a finite torque limit on every joint, or when
        kv (or kp, kd, ts) is not usable."""
        ptr = cls(kp, kd, kv, ts, gravity_compensation)
        torque_max(robot)
        return ptr

    @classmethod
    def of_scheme(cls, scheme: Scheme, robot: Robot) -> PeakTorqueReduction:
        """PTR for `robot` with a scheme's gains K_P, K_D, its K_V (kv, SEED_KV if it has none), T_s
        and gravity compensation (`of`'s checks)."""
        return cls.of(
            robot,
            kp=scheme.kp,
            kd=scheme.kd,
            kv=float(getattr(scheme, "kv", SEED_KV)),
            ts=scheme.ts,
            gravity_compensation=scheme.gravity_compensation,
        )

    def guess(self, robot: Robot, q: Array, qd: Array, ref_k: TaskReference) -> Array:
        """τ₀: MTNB's torque at the state (q, q̇) for the reference at t_k."""
        return np.asarray(self._guess.step(robot, q, qd, ref_k).tau, dtype=float)

    def problem(self, robot: Robot, q: Array, qd: Array, next_ref: tuple[Array, Array, Array]) -> PTRProblem:
        """The sample's `PTRProblem` for next_ref = (x₁, ẋ₁, ẍ₁) at t_{k+1}."""
        x1, xd1, xdd1 = next_ref
        return PTRProblem.at(robot, q, qd, x1, xd1, xdd1, self.kv, self.ts, torque_max(robot))

    def step(
        self,
        robot: Robot,
        q: Array,
        qd: Array,
        ref_k: TaskReference,
        next_ref: tuple[Array, Array, Array],
    ) -> PTRStep:
        """τ_k within the limits that minimises the next torque (see the module), from MTNB's guess
        at ref_k (t_k), for next_ref = (x₁, ẋ₁, ẍ₁) at t_{k+1}; q̈_k = M⁻¹ (τ_k − n_k)."""
        problem = self.problem(robot, q, qd, next_ref)
        return newton(problem, self.guess(robot, q, qd, ref_k), self._solvers)

    def on(self, robot: Robot, task: Task) -> PTRController:
        """The step as `mintorque.simulation.loop.simulate` calls its controller, (q, q̇, ref) → step,
        sample k = 0, 1, … reading the task at t_{k+1} = (k + 1) T_s."""
        torque_max(robot)
        return PTRController(self, robot, task)


@dataclass
class PTRController:
    """A closed loop's PTR controller: called once per sample, in order, from k = 0; it totals the
    Newton iterations and counts the relaxed steps."""

    ptr: PeakTorqueReduction
    robot: Robot
    task: Task
    k: int = 0
    iterations: int = 0
    relaxed: int = 0
    #: the iterations of each step, in order
    history: list[int] = field(default_factory=list)

    def __call__(self, q: Array, qd: Array, ref: TaskReference) -> PTRStep:
        next_ref = self.task.desired((self.k + 1) * self.ptr.ts)
        step = self.ptr.step(self.robot, q, qd, ref, next_ref)
        self.k += 1
        self.iterations += step.iterations
        self.relaxed += step.relaxed
        self.history.append(step.iterations)
        return step


__all__ = [
    "PTR_HALVINGS",
    "PTR_ITERATIONS",
    "PTR_NOISE",
    "PTR_REGULARISATION",
    "PTR_SHIFTS",
    "PTR_STEP_TOLERANCE",
    "SEED_KV",
    "PTRController",
    "PTRProblem",
    "PTRStep",
    "PeakTorqueReduction",
    "newton",
    "polish",
    "relaxed_weight",
    "task_weight",
    "torque_max",
]
