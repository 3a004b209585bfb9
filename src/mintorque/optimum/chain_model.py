"""The model of any chain of revolute and prismatic joints (a URDF arm) in CasADi symbols.

A second implementation of what :class:`~mintorque.robots.PinocchioArm` computes with Pinocchio,
written from the equations on the arrays of :func:`~mintorque.fast.chain.chain_record`, for a
position task (the rows `axes` of the task frame's position) or a pose task (the frame's position
and orientation). Everything is in world coordinates.

Kinematics. Joint i, with parent λ = λ(i) (the base: R_λ = 1, o_λ = 0), placement (rot_i, pos_i)
in its parent's frame and unit axis e_i in its own frame, has the world axis a_i = R_λ rot_i e_i,
the frame

    revolute:   R_i = R_λ rot_i Rot(e_i, q_i),   o_i = o_λ + R_λ pos_i,
    prismatic:  R_i = R_λ rot_i,                 o_i = o_λ + R_λ pos_i + a_i q_i,

with Rot(e, θ) = cos θ 1 + sin θ [e]× + (1 − cos θ) e eᵀ (Rodrigues), and the task point
x = o_f + R_f p_f of the frame on joint f (p_f alone for the base). Then J = ∂x/∂q and
h = J̇ q̇ = ∂(J q̇)/∂q · q̇ by automatic differentiation.

Pose task (`robot.pose`, six rows). f is the frame's position p = o_f + R_f p_f (three rows) and
the frame's rotation is R = R_f R_l (R_l its placement on joint f; R_l alone on the base). J has
the rows ∂p/∂q and then J_ω, the angular velocity's: ω = J_ω q̇ = Σ_{i ∈ P} a_i q̇_i, column i the
world axis a_i of a revolute joint i on the path P from the base to joint f (joint f and its
ancestors through `parent`), zero for a prismatic joint and for a joint off the path; h stacks
∂(J_p q̇)/∂q · q̇ and ∂(J_ω q̇)/∂q · q̇ = Σ_{i ∈ P} ω_λ(i) × a_i q̇_i, the angular acceleration at
q̈ = 0 (ȧ_i = ω_λ × a_i). These are Pinocchio's LOCAL_WORLD_ALIGNED frame Jacobian and classical
acceleration. The task error (`SymbolicArm.error`) is

    e(q) = (p_d − p(q), log(R_d R(q)ᵀ)),

R_d given as numbers (:func:`error_parameters`: exp(r_d) in NumPy, not a symbolic exp of r_d), and
the log map written out (:func:`so3_log`): for E = R_d Rᵀ, the rotation by θ about the unit u,

    v = ½ (E₃₂ − E₂₃, E₁₃ − E₃₁, E₂₁ − E₁₂) = sin θ u,   c = ½ (tr E − 1) = cos θ,
    log E = θ u = k(c) v,   k(c) = θ / sin θ = acos(c) / √((1 − c)(1 + c)).

k is smooth on (−1, 1] but 0/0 at c = 1 (E = 1, the start of every task): near it, for
w = 1 − c < `LOG_SERIES_BELOW` (θ < 0.318 rad), k is its series in w,

    k = Σ_j j! / (2j + 1)!! · w^j = 1 + w/3 + 2w²/15 + 2w³/35 + 8w⁴/315 + …

(θ / sin θ = arcsin(s) / (s √(1 − s²)) with s = sin(θ/2) = √(w/2), which is ₂F₁(1, 1; 3/2; s²);
so a_0 = 1, a_{j+1} = a_j (j + 1)/(2j + 3)), `LOG_SERIES_TERMS` terms of it. At the threshold the
two forms agree to round-off, their first and second derivatives in c to about 10⁻¹⁴ relative.
The exact form is evaluated at min(c, 1 − `LOG_SERIES_BELOW`), so that neither branch (CasADi
evaluates both, and their derivatives) is infinite or NaN anywhere in the domain, E = 1 included.
The domain is θ < π: at θ = π the log is not unique (and k infinite), and close to π the relative
error of k v grows like 10⁻¹⁶/(π − θ)² (10⁻¹⁴ at θ = 3 rad), its derivatives' faster, as v and
1 + c vanish. The orientation errors of a task are milliradians.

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

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from mintorque.fast.chain import PRISMATIC, Chain, chain_record
from mintorque.optimum.model import SymbolicArm, christoffel_factor, symbolic_arm
from mintorque.robots.base import Array, Robot
from mintorque.robots.pinocchio import PinocchioArm
from mintorque.robots.planar import PlanarArm

#: constants of the record below this magnitude are taken as exact zeros (a URDF's rpy gives
#: cos(π/2) ≈ 6e-17 for 0): the products they would enter drop out of the expression graphs
ZERO = 1e-14
#: the log map uses the series of θ / sin θ in w = 1 − cos θ below this w (θ < 0.318 rad)
LOG_SERIES_BELOW = 0.05
#: terms of that series: the first one left out is below 10⁻²⁰ at the threshold
LOG_SERIES_TERMS = 14


def _log_series() -> tuple[float, ...]:
    """a_j = j! / (2j + 1)!!, j < LOG_SERIES_TERMS: θ / sin θ = Σ_j a_j (1 − cos θ)^j."""
    coefficients = [1.0]
    for j in range(LOG_SERIES_TERMS - 1):
        coefficients.append(coefficients[-1] * (j + 1) / (2 * j + 3))
    return tuple(coefficients)


#: the coefficients a_j of that series
LOG_SERIES = _log_series()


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
    """x = f(q): the rows `axes` of the task point o_f + R_f p_f (p_f for the base, f = −1); of a
    pose task's, the three of the position."""
    f = int(record.frame_joint)
    point = _constant(record.frame_pos)
    x = ca.SX(point) if f < 0 else kin.o[f] + kin.R[f] @ point
    return ca.vertcat(*[x[int(r)] for r in record.axes if r < 3])


def frame_rotation(record: Chain, kin: ChainKinematics) -> ca.SX:
    """R(q) = R_f R_l, the task frame's rotation in the world (R_l, its placement, for the base)."""
    f = int(record.frame_joint)
    placement = _constant(record.frame_rot)
    return ca.SX(placement) if f < 0 else kin.R[f] @ placement


def angular_jacobian(record: Chain, kin: ChainKinematics) -> ca.SX:
    """J_ω (3 × n): column i the world axis a_i of a revolute joint i on the path from the base to
    the frame's joint (that joint and its ancestors), zero for every other joint."""
    path: set[int] = set()
    joint = int(record.frame_joint)
    while joint >= 0:
        path.add(joint)
        joint = int(record.parent[joint])
    zero = ca.SX.zeros(3)
    return ca.horzcat(
        *[kin.a[i] if i in path and record.kind[i] != PRISMATIC else zero for i in range(len(record.parent))]
    )


def so3_log(E: ca.SX) -> ca.SX:
    """log E, the rotation vector θ u of a rotation matrix E, θ ∈ [0, π): k(c) v with
    v = ½ (E₃₂ − E₂₃, E₁₃ − E₃₁, E₂₁ − E₁₂) = sin θ u, c = ½ (tr E − 1) = cos θ and
    k(c) = θ / sin θ, its series in 1 − c below `LOG_SERIES_BELOW` and acos(c) / √((1 − c)(1 + c))
    above (see the module docstring; finite, and so are its derivatives, for every θ < π)."""
    v = 0.5 * ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1])
    c = 0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1)
    w = 1 - c
    series = ca.SX(LOG_SERIES[-1])
    for coefficient in reversed(LOG_SERIES[:-1]):  # Horner
        series = series * w + coefficient
    c_exact = ca.fmin(c, 1 - LOG_SERIES_BELOW)  # the exact form kept away from its 0/0 at c = 1
    exact = ca.acos(c_exact) / ca.sqrt((1 - c_exact) * (1 + c_exact))
    return ca.if_else(w < LOG_SERIES_BELOW, series, exact) * v


def error_parameters(robot: Robot, x_d: Array) -> Array:
    """The parameter of `SymbolicArm.error` at each sample, from x_d (K × m): x_d itself for a
    position task; for a pose task (p_d, vec R_d), K × 12, R_d = exp(r_d) of x_d's last three
    columns, its entries column by column (CasADi's order)."""
    x_d = np.atleast_2d(np.asarray(x_d, dtype=float))
    if not robot.pose:
        return x_d
    from scipy.spatial.transform import Rotation

    R_d = Rotation.from_rotvec(x_d[:, 3:6]).as_matrix()  # K × 3 × 3
    return np.hstack((x_d[:, :3], np.swapaxes(R_d, 1, 2).reshape(len(x_d), 9)))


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


def symbolic_chain(robot: PinocchioArm) -> SymbolicArm:
    """The model of a URDF arm's position or pose task as CasADi SX functions (see the module
    docstring); for a pose task f is the frame's position, J and h have six rows (the position's,
    then the angular velocity's) and `error` takes (p_d, vec R_d) (:func:`error_parameters`).

    Raises TypeError for a joint that is neither revolute nor prismatic (from `chain_record`).

    For the Panda (7 joints), tau has about 1,500 SX nodes and evaluates in about 5 µs (mapped
    over many samples); with the com accelerations by automatic differentiation it would have
    about 5,700 nodes and take about 30 µs, and the Hessian of ‖τ‖² the NLP needs about three
    times as many nodes. M has about 2,500 nodes; S, the O(n³) Christoffel sum, about 60,000
    (the optimum does not use it).
    """
    record = chain_record(robot)
    n = robot.n
    q, qd, qdd = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
    kin = chain_kinematics(record, q)
    x = task_point(record, kin)
    J = ca.jacobian(x, q)
    h = ca.jtimes(J @ qd, q, qd)
    if robot.pose:
        J_w = angular_jacobian(record, kin)
        J = ca.vertcat(J, J_w)
        h = ca.vertcat(h, ca.jtimes(J_w @ qd, q, qd))
        target = ca.SX.sym("x_d", 12)  # (p_d, vec R_d)
        R_d = ca.reshape(target[3:], 3, 3)
        error = ca.vertcat(target[:3] - x, so3_log(R_d @ frame_rotation(record, kin).T))
    else:
        target = ca.SX.sym("x_d", x.numel())
        error = target - x
    zeros = ca.SX.zeros(n)
    tau = chain_rnea(record, kin, qd, qdd)
    M_full = ca.jacobian(chain_rnea(record, kin, zeros, qdd), qdd)
    M = ca.tril(M_full) + ca.tril(M_full, False).T
    g = chain_rnea(record, kin, zeros, zeros)
    Sqd = chain_rnea(record, kin, qd, zeros, np.zeros(3))
    S = christoffel_factor(M, q, qd)
    terms = {"M": M, "S": S, "Sqd": Sqd, "g": g, "f": x, "J": J, "h": h, "tau": tau, "error": error}
    return SymbolicArm.of(q, qd, qdd, target, **terms)


@functools.singledispatch
def symbolic_model(robot: Robot) -> SymbolicArm:
    """The CasADi model of `robot`: `symbolic_arm` for a PlanarArm, `symbolic_chain` for a
    PinocchioArm (one adapter per kind of robot); TypeError for any other robot."""
    raise TypeError(f"no symbolic model for {type(robot).__name__}")


symbolic_model.register(PlanarArm, symbolic_arm)
symbolic_model.register(PinocchioArm, symbolic_chain)
