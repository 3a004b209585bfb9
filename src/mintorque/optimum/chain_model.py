"""The model of any chain of revolute and prismatic joints (a URDF arm) in CasADi symbols.

A second implementation of what :class:`~mintorque.robots.PinocchioArm` computes with Pinocchio,
written from the equations on the arrays of :func:`~mintorque.fast.chain.chain_record`, for a
position task (the rows `axes` of the task frame's position). Everything is in world coordinates.

Kinematics. Joint i, with parent λ = λ(i) (the base: R_λ = 1, o_λ = 0), placement (rot_i, pos_i)
in its parent's frame and unit axis e_i in its own frame, has the world axis a_i = R_λ rot_i e_i,
the frame

    revolute:   R_i = R_λ rot_i Rot(e_i, q_i),   o_i = o_λ + R_λ pos_i,
    prismatic:  R_i = R_λ rot_i,                 o_i = o_λ + R_λ pos_i + a_i q_i,

with Rot(e, θ) = cos θ 1 + sin θ [e]× + (1 − cos θ) e eᵀ (Rodrigues), and the task point
x = o_f + R_f p_f of the frame on joint f (p_f alone for the base). Then J = ∂x/∂q and
h = J̇ q̇ = ∂(J q̇)/∂q · q̇ by automatic differentiation.

Dynamics (:func:`chain_rnea`, the recursive Newton–Euler algorithm, O(n) in operations):

    forward  ω_i = ω_λ + a_i q̇_i,   α_i = α_λ + a_i q̈_i + ω_λ × a_i q̇_i            (revolute)
             ω_i = ω_λ,             α_i = α_λ                                      (prismatic)
             ä_i = ä_λ + α_λ × r_i + ω_λ × (ω_λ × r_i) [+ 2 ω_λ × a_i q̇_i + a_i q̈_i],
             r_i = o_i − o_λ,       c̈_i = ä_i + α_i × d_i + ω_i × (ω_i × d_i),    d_i = R_i c̄_i,

ä_i the acceleration of the joint origin (the bracket for a prismatic joint), c̈_i that of the
body's centre of mass c_i = o_i + d_i, the base's ä = −g₀ (so that every c̈_i is the com's
acceleration minus gravity);

    backward f_i = m_i c̈_i,   n_i = I_wi α_i + ω_i × (I_wi ω_i),   I_wi = R_i Ī_i R_iᵀ,
             F_i = f_i + Σ_children F_k,
             N_i = n_i + d_i × f_i + Σ_children (N_k + r_k × F_k)    (moment about o_i),
             τ_i = a_i · N_i (revolute),   τ_i = a_i · F_i (prismatic).

n_i is evaluated in the body frame, R_i (Ī ᾱ + ω̄ × Ī ω̄) with ω̄ = R_iᵀ ω_i and ᾱ = R_iᵀ α_i,
the same vector without forming I_wi. The com accelerations come from the recursion above rather
than from automatic differentiation (c̈_i = J_ci q̈ + ∂(J_ci q̇)/∂q · q̇): for the Panda the
recursion gives tau an expression graph almost four times smaller (see `symbolic_chain`).

From τ, as the optimum needs them: M = ∂τ(q, 0, q̈)/∂q̈ (exact, τ is affine in q̈; the lower
triangle, mirrored), g = τ(q, 0, 0), S q̇ = τ(q, q̇, 0) − g (evaluated as τ(q, q̇, 0) with g₀ = 0),
and the Christoffel factor S_ik = Σ_j Γ_ijk q̇_j, Γ_ijk = ½ (∂M_ik/∂q_j + ∂M_ij/∂q_k − ∂M_jk/∂q_i),
so that Ṁ = S + Sᵀ.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from mintorque.fast.chain import PRISMATIC, Chain, chain_record
from mintorque.optimum.model import SymbolicArm, symbolic_arm
from mintorque.robots.base import Robot
from mintorque.robots.pinocchio import PinocchioArm
from mintorque.robots.planar import PlanarArm

#: constants of the record below this magnitude are taken as exact zeros (a URDF's rpy gives
#: cos(π/2) ≈ 6e-17 for 0): the products they would enter drop out of the expression graphs
ZERO = 1e-14


@dataclass(frozen=True)
class ChainKinematics:
    """The frames of every joint at the symbolic q: rotation R_i, origin o_i and world axis a_i."""

    R: list[ca.SX]
    o: list[ca.SX]
    a: list[ca.SX]


def _constant(values: np.ndarray) -> ca.DM:
    """A constant of the record, entries below ZERO in magnitude made exact zeros."""
    values = np.array(values, dtype=float)
    values[np.abs(values) < ZERO] = 0.0
    return ca.DM(values)


def rodrigues(e: np.ndarray, theta: ca.SX) -> ca.SX:
    """Rot(e, θ) = cos θ 1 + sin θ [e]× + (1 − cos θ) e eᵀ, the rotation by θ about the unit e."""
    e = np.array(e, dtype=float)
    e[np.abs(e) < ZERO] = 0.0
    skew = np.array([[0.0, -e[2], e[1]], [e[2], 0.0, -e[0]], [-e[1], e[0], 0.0]])
    c, s = ca.cos(theta), ca.sin(theta)
    return c * ca.DM.eye(3) + s * ca.DM(skew) + (1 - c) * ca.DM(np.outer(e, e))


def chain_kinematics(record: Chain, q: ca.SX) -> ChainKinematics:
    """R_i, o_i and a_i of every joint (see the module): R_i = R_λ rot_i Rot(e_i, q_i) and
    o_i = o_λ + R_λ pos_i for a revolute joint, R_i = R_λ rot_i and o_i = o_λ + R_λ pos_i + a_i q_i
    for a prismatic one, a_i = R_λ rot_i e_i."""
    R: list[ca.SX] = []
    o: list[ca.SX] = []
    a: list[ca.SX] = []
    for i in range(len(record.parent)):
        p = int(record.parent[i])
        rot, pos, e = _constant(record.rot[i]), _constant(record.pos[i]), _constant(record.axis[i])
        if p < 0:
            R0, origin = ca.SX(rot), ca.SX(pos)
        else:
            R0, origin = R[p] @ rot, o[p] + R[p] @ pos
        axis = R0 @ e
        if record.kind[i] == PRISMATIC:
            R.append(R0)
            o.append(origin + axis * q[i])
        else:
            R.append(R0 @ rodrigues(record.axis[i], q[i]))
            o.append(origin)
        a.append(axis)
    return ChainKinematics(R, o, a)


def task_point(record: Chain, kin: ChainKinematics) -> ca.SX:
    """x = f(q): the rows `axes` of the task point o_f + R_f p_f (p_f for the base, f = −1)."""
    f = int(record.frame_joint)
    point = _constant(record.frame_pos)
    x = ca.SX(point) if f < 0 else kin.o[f] + kin.R[f] @ point
    return ca.vertcat(*[x[int(r)] for r in record.axes])


def chain_rnea(
    record: Chain, kin: ChainKinematics, qd: ca.SX, qdd: ca.SX, gravity: np.ndarray | None = None
) -> ca.SX:
    """τ = M(q) q̈ + S(q, q̇) q̇ + g(q) by the recursive Newton–Euler algorithm in world coordinates
    (the equations of the module docstring); `gravity` g₀ is the record's unless given (zeros: the
    torque without gravity)."""
    n = len(record.parent)
    g0 = _constant(record.grav if gravity is None else gravity)
    zero = ca.SX.zeros(3)
    omega: list[ca.SX] = []
    alpha: list[ca.SX] = []
    origin_acc: list[ca.SX] = []
    lever: list[ca.SX] = []  # r_i = o_i − o_λ
    force: list[ca.SX] = []  # f_i = m_i c̈_i, then the subtree's F_i
    moment: list[ca.SX] = []  # n_i + d_i × f_i, then the subtree's N_i about o_i
    for i in range(n):
        p = int(record.parent[i])
        a = kin.a[i]
        if p < 0:
            w_p, al_p, acc_p, r = zero, zero, ca.SX(-g0), kin.o[i]
        else:
            w_p, al_p, acc_p, r = omega[p], alpha[p], origin_acc[p], kin.o[i] - kin.o[p]
        acc = acc_p + ca.cross(al_p, r) + ca.cross(w_p, ca.cross(w_p, r))
        if record.kind[i] == PRISMATIC:
            w, al = w_p, al_p
            acc = acc + 2 * ca.cross(w_p, a) * qd[i] + a * qdd[i]
        else:
            w = w_p + a * qd[i]
            al = al_p + a * qdd[i] + ca.cross(w_p, a) * qd[i]
        R = kin.R[i]
        d = R @ _constant(record.com[i])
        com_acc = acc + ca.cross(al, d) + ca.cross(w, ca.cross(w, d))
        inertia = _constant(record.inertia[i])
        w_body, al_body = R.T @ w, R.T @ al
        n_i = R @ (inertia @ al_body + ca.cross(w_body, inertia @ w_body))
        f_i = float(record.mass[i]) * com_acc
        omega.append(w)
        alpha.append(al)
        origin_acc.append(acc)
        lever.append(r)
        force.append(f_i)
        moment.append(n_i + ca.cross(d, f_i))
    tau: list[ca.SX] = [ca.SX.zeros(1)] * n
    for i in reversed(range(n)):
        a = kin.a[i]
        tau[i] = ca.dot(a, force[i]) if record.kind[i] == PRISMATIC else ca.dot(a, moment[i])
        p = int(record.parent[i])
        if p >= 0:
            force[p] = force[p] + force[i]
            moment[p] = moment[p] + moment[i] + ca.cross(lever[i], force[i])
    return ca.vertcat(*tau)


def christoffel_factor(M: ca.SX, q: ca.SX, qd: ca.SX) -> ca.SX:
    """S_ik = Σ_j Γ_ijk q̇_j, Γ_ijk = ½ (∂M_ik/∂q_j + ∂M_ij/∂q_k − ∂M_jk/∂q_i)."""
    n = q.numel()
    dM = [ca.jacobian(M[:, k], q) for k in range(n)]  # dM[k][i, j] = ∂M_ik/∂q_j
    S = ca.SX.zeros(n, n)
    for i in range(n):
        for k in range(n):
            S[i, k] = sum(0.5 * (dM[k][i, j] + dM[j][i, k] - dM[k][j, i]) * qd[j] for j in range(n))
    return S


def symbolic_chain(robot: PinocchioArm) -> SymbolicArm:
    """The model of a URDF arm's position task as CasADi SX functions (see the module docstring).

    Raises TypeError for a pose task (the orientation's rows are not modelled) and for a joint
    that is neither revolute nor prismatic (from `chain_record`).

    For the Panda (7 joints), tau has about 1,500 SX nodes and evaluates in about 5 µs (mapped
    over many samples); with the com accelerations by automatic differentiation it would have
    about 5,700 nodes and take about 30 µs, and the Hessian of ‖τ‖² the NLP needs about three
    times as many nodes. M has about 2,500 nodes; S, the O(n³) Christoffel sum, about 60,000
    (the optimum does not use it).
    """
    if robot.pose:
        raise TypeError(
            f"symbolic_chain models position tasks only; {robot.describe()} has a pose task "
            f"(axes {tuple(robot.axes)})"
        )
    record = chain_record(robot)
    n = robot.n
    q, qd, qdd = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
    kin = chain_kinematics(record, q)
    x = task_point(record, kin)
    J = ca.jacobian(x, q)
    h = ca.jtimes(J @ qd, q, qd)
    zeros = ca.SX.zeros(n)
    tau = chain_rnea(record, kin, qd, qdd)
    M_full = ca.jacobian(chain_rnea(record, kin, zeros, qdd), qdd)
    M = ca.tril(M_full) + ca.tril(M_full, False).T
    g = chain_rnea(record, kin, zeros, zeros)
    Sqd = chain_rnea(record, kin, qd, zeros, np.zeros(3))
    S = christoffel_factor(M, q, qd)
    return SymbolicArm(
        n=n,
        M=ca.Function("M", [q], [M], ["q"], ["M"]),
        S=ca.Function("S", [q, qd], [S], ["q", "qd"], ["S"]),
        Sqd=ca.Function("Sqd", [q, qd], [Sqd], ["q", "qd"], ["Sqd"]),
        g=ca.Function("g", [q], [g], ["q"], ["g"]),
        f=ca.Function("f", [q], [x], ["q"], ["x"]),
        J=ca.Function("J", [q], [J], ["q"], ["J"]),
        h=ca.Function("h", [q, qd], [h], ["q", "qd"], ["h"]),
        tau=ca.Function("tau", [q, qd, qdd], [tau], ["q", "qd", "qdd"], ["tau"]),
    )


def symbolic_model(robot: Robot) -> SymbolicArm:
    """The CasADi model of `robot`: `symbolic_arm` for a PlanarArm, `symbolic_chain` for a
    PinocchioArm; TypeError for any other robot."""
    if isinstance(robot, PlanarArm):
        return symbolic_arm(robot)
    if isinstance(robot, PinocchioArm):
        return symbolic_chain(robot)
    raise TypeError(f"no symbolic model for {type(robot).__name__}")
