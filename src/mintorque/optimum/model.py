"""The planar arm's model in CasADi symbols, derived by automatic differentiation.

Only the positions are written by hand: with absolute angles θ_i = q_1 + … + q_i and
e(θ) = (cos θ, sin θ), the centre of mass of link i and the end effector are

    p_i = Σ_{j<i} l_j e(θ_j) + c_i e(θ_i),     x = f(q) = Σ_j l_j e(θ_j).

Everything else is differentiated from them, a second derivation of what
:class:`~mintorque.robots.PlanarArm` writes in closed form:

    J = ∂f/∂q,   h = J̇ q̇ = ∂(J q̇)/∂q · q̇,
    M = Σ_i m_i J_ciᵀ J_ci + I_i 1_iᵀ 1_i,   J_ci = ∂p_i/∂q,
    S_ik = Σ_j Γ_ijk q̇_j,   Γ_ijk = ½ (∂M_ik/∂q_j + ∂M_ij/∂q_k − ∂M_jk/∂q_i),
    g = ∂V/∂q,   V = −Σ_i m_i g₀ · p_i.

The torque the NLP uses, τ = M q̈ + S q̇ + g, comes from the recursive Newton–Euler algorithm
instead (:func:`rnea`, O(n) operations rather than the O(n³) of the Christoffel sum, which keeps
the NLP's exact Hessian cheap); S q̇ is the same vector for every factorisation of the Coriolis
terms, so the two must agree, and the tests check both against PlanarArm.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from mintorque.robots.planar import PlanarArm
from mintorque.schemes.objectives import Weighting, range_weights


@dataclass(frozen=True)
class SymbolicArm:
    """CasADi functions of an arm: M(q), S(q, q̇), Sqd(q, q̇) = S q̇, g(q), f(q), J(q), h(q, q̇),
    tau(q, q̇, q̈) and the task error error(q, x_d); all SX, so they can be expanded and mapped (a
    planar arm's from `symbolic_arm`, a URDF arm's from
    :func:`~mintorque.optimum.chain_model.symbolic_chain`).

    For a position task error(q, x_d) = x_d − f(q), x_d the m desired coordinates. For a pose
    task f is the frame's position p (three rows), J and h have six rows (the position's, then the
    angular velocity's) and error(q, (p_d, vec R_d)) = (p_d − p, log(R_d R(q)ᵀ)): its parameter is
    12 numbers, the desired position and the desired rotation's entries column by column
    (:func:`~mintorque.optimum.chain_model.error_parameters` makes it from x_d = (p_d, r_d)).
    """

    n: int
    M: ca.Function
    S: ca.Function
    Sqd: ca.Function
    g: ca.Function
    f: ca.Function
    J: ca.Function
    h: ca.Function
    tau: ca.Function
    error: ca.Function

    @classmethod
    def of(cls, q: ca.SX, qd: ca.SX, qdd: ca.SX, target: ca.SX, **terms: ca.SX) -> SymbolicArm:
        """The functions of the SX expressions `terms` (M, S, Sqd, g, f, J, h, tau, error) of the
        symbols q, q̇, q̈ and the error's parameter `target`, each taking the symbols it needs."""
        symbols = {"q": q, "qd": qd, "qdd": qdd, "x_d": target}
        inputs = {
            **dict.fromkeys(("M", "g", "f", "J"), ("q",)),
            **dict.fromkeys(("S", "Sqd", "h"), ("q", "qd")),
            "tau": ("q", "qd", "qdd"),
            "error": ("q", "x_d"),
        }
        functions = {
            name: ca.Function(name, [symbols[a] for a in args], [terms[name]], list(args), [name])
            for name, args in inputs.items()
        }
        return cls(n=q.numel(), **functions)


def christoffel_factor(M: ca.SX, q: ca.SX, qd: ca.SX) -> ca.SX:
    """S_ik = Σ_j Γ_ijk q̇_j, Γ_ijk = ½ (∂M_ik/∂q_j + ∂M_ij/∂q_k − ∂M_jk/∂q_i)."""
    n = q.numel()
    dM = [ca.jacobian(M[:, k], q) for k in range(n)]  # dM[k][i, j] = ∂M_ik/∂q_j
    S = ca.SX.zeros(n, n)
    for i in range(n):
        for k in range(n):
            S[i, k] = sum(0.5 * (dM[k][i, j] + dM[j][i, k] - dM[k][j, i]) * qd[j] for j in range(n))
    return S


def symbolic_arm(robot: PlanarArm) -> SymbolicArm:
    """The model of `robot` as CasADi SX functions (see the module docstring)."""
    n = robot.n
    q, qd, qdd = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
    theta = ca.cumsum(q)
    e = [ca.vertcat(ca.cos(theta[j]), ca.sin(theta[j])) for j in range(n)]
    x = sum((robot.lengths[j] * e[j] for j in range(n)), ca.SX.zeros(2))
    J = ca.jacobian(x, q)
    h = ca.jtimes(J @ qd, q, qd)
    M = ca.SX.zeros(n, n)
    V = ca.SX.zeros(1)
    g0 = ca.DM(robot.gravity_vector)
    for i in range(n):
        p = sum((robot.lengths[j] * e[j] for j in range(i)), ca.SX.zeros(2)) + robot.com[i] * e[i]
        Jc = ca.jacobian(p, q)
        ones = ca.DM([1.0] * (i + 1) + [0.0] * (n - i - 1))
        M += robot.masses[i] * (Jc.T @ Jc) + robot.inertias[i] * (ones @ ones.T)
        V -= robot.masses[i] * ca.dot(g0, p)
    g = ca.gradient(V, q)
    Sqd = rnea(robot, q, qd, ca.SX.zeros(n)) - rnea(robot, q, ca.SX.zeros(n), ca.SX.zeros(n))
    x_d = ca.SX.sym("x_d", 2)
    S = christoffel_factor(M, q, qd)
    tau = rnea(robot, q, qd, qdd)
    return SymbolicArm.of(q, qd, qdd, x_d, M=M, S=S, Sqd=Sqd, g=g, f=x, J=J, h=h, tau=tau, error=x_d - x)


def _cross(a: ca.SX, b: ca.SX) -> ca.SX:
    """a × b of two planar vectors, the z component: a_x b_y − a_y b_x."""
    return a[0] * b[1] - a[1] * b[0]


def rnea(robot: PlanarArm, q: ca.SX, qd: ca.SX, qdd: ca.SX) -> ca.SX:
    """τ = M(q) q̈ + S(q, q̇) q̇ + g(q) by the recursive Newton–Euler algorithm of a planar arm.

    Forward, with ω_i = Σ_{j≤i} q̇_j, α_i = Σ_{j≤i} q̈_j and a_i the acceleration of joint i:
        a_ci = a_i + c_i (α_i e⊥_i − ω_i² e_i),   a_{i+1} = a_i + l_i (α_i e⊥_i − ω_i² e_i);
    backward, with the force f_i and moment n_i that link i−1 exerts on link i:
        f_i = m_i (a_ci − g₀) + f_{i+1},
        n_i = n_{i+1} + I_i α_i + c_i e_i × m_i (a_ci − g₀) + l_i e_i × f_{i+1},   τ_i = n_i.
    """
    n = robot.n
    theta, omega, alpha = ca.cumsum(q), ca.cumsum(qd), ca.cumsum(qdd)
    g0 = ca.DM(robot.gravity_vector)
    a = ca.SX.zeros(2)
    inertial = []  # m_i (a_ci − g₀) and the unit vector e_i of every link
    for i in range(n):
        e = ca.vertcat(ca.cos(theta[i]), ca.sin(theta[i]))
        e_perp = ca.vertcat(-e[1], e[0])
        rate = alpha[i] * e_perp - omega[i] ** 2 * e
        inertial.append((robot.masses[i] * (a + robot.com[i] * rate - g0), e))
        a = a + robot.lengths[i] * rate
    f, moment = ca.SX.zeros(2), ca.SX.zeros(1)
    tau = [ca.SX.zeros(1)] * n
    for i in reversed(range(n)):
        F, e = inertial[i]
        moment = (
            moment
            + robot.inertias[i] * alpha[i]
            + robot.com[i] * _cross(e, F)
            + robot.lengths[i] * _cross(e, f)
        )
        f = F + f
        tau[i] = moment
    return ca.vertcat(*tau)


def weighted_norm_sq(
    weighting: Weighting, M: ca.SX, tau: ca.SX, span: Sequence[float] | np.ndarray | None = None
) -> ca.SX:
    """‖τ‖²_W = τᵀ W τ with W = I, M⁻¹ or M⁻² (M⁻¹ τ by a symbolic solve, never an inverse), or
    W_B = diag((s_min / s_i)²), s = span: Σ_i (τ_i s_min / s_i)²."""
    if weighting is Weighting.B:
        if span is None:
            raise ValueError("the torque-range weighting W_B needs the torque ranges")
        scaled = tau * ca.DM([float(v) for v in range_weights(span)])
        return ca.dot(scaled, scaled)
    if weighting is Weighting.I:
        return ca.dot(tau, tau)
    Minv_tau = ca.solve(M, tau)
    if weighting is Weighting.Minv:
        return ca.dot(tau, Minv_tau)
    return ca.dot(Minv_tau, Minv_tau)
