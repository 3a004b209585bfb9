# Numba infers these kernels' types from their arguments; annotations would not be checked.
# mypy: disable-error-code="no-untyped-def"
"""Compiled model terms of any chain of revolute and prismatic joints (a URDF arm's Pinocchio model).

Spatial algebra in world coordinates, every vector taken at the world origin, ordered
(angular; linear) as in Featherstone, *Rigid Body Dynamics Algorithms* (2008). Joint i has the
world motion axis S_i = (a_i, o_i × a_i) (revolute about the unit axis a_i through o_i) or
(0, a_i) (prismatic), the body velocity v_i = v_λ(i) + S_i q̇_i, Ṡ_i = v_i × S_i and, at q̈ = 0,
the acceleration a_i = a_λ(i) + Ṡ_i q̇_i. With I_i the body's spatial inertia and I^c_i, B^c_i the
sums over the subtree of joint i (composite rigid body), for j an ancestor of i or i itself:

    M_ij = M_ji = S_jᵀ I^c_i S_i                       (CRBA)
    C_ij = Ṡ_jᵀ I^c_i S_i + S_jᵀ B^cᵀ_i S_i,  C_ji = S_jᵀ (I^c_i Ṡ_i + B^c_i S_i)
    g_i = −S_iᵀ I^c_i (0, g₀)

with B_i = ½ ((v_i ×*) I_i − I_i (v_i ×) + (I_i v_i) ×̄*), the factorisation whose C is the one
of the Christoffel symbols (S of SPEC.md): S. Echeandia and P. M. Wensing, "Numerical methods to
compute the Coriolis matrix and Christoffel symbols for rigid-body systems", ASME J. Comput.
Nonlinear Dynam. 16(9), 2021. Written out, B_i = [[B_i¹¹, 0], [−[p_i]×, 0]] with p_i the body's
linear momentum, so a composite needs only the 3 × 3 block and the momentum. All of it is O(n²).
The task point x (a frame on joint f): J's columns S_j,lin + S_j,ang × x for the joints j up to f,
and h = J̇ q̇ = a_f,lin + α_f × x + ω_f × ẋ, the classical acceleration at q̈ = 0.

A pose task (axes 0 … 5, `POSE_ROWS`) adds the frame's orientation R: x = (p, log R), J's angular
rows are S_j,ang (ω = Σ S_j,ang q̇_j), h's the angular acceleration α_f at q̈ = 0, and the task
error of the orientation is log(R_d Rᵀ), R_d = exp(r_d) (`task_error`), with the log map of SO(3)
written out (`log3`: the series near θ = 0, the symmetric part of R near θ = π).
"""

from __future__ import annotations

import math
from collections import namedtuple
from typing import Any

import numpy as np

from mintorque.compiled import kernel
from mintorque.fast.linalg import zero_dynamics

#: a chain: joint i's parent (−1: the base), kind (0 revolute, 1 prismatic), unit axis and
#: placement (rotation, translation) in its parent's frame; its body's mass, centre of mass and
#: rotational inertia about the centre of mass in its frame; the gravity vector; the task
#: point's joint (−1: the base), placement, and the task's rows of the position (axes)
Chain = namedtuple(
    "Chain",
    [
        "parent",
        "kind",
        "axis",
        "rot",
        "pos",
        "mass",
        "com",
        "inertia",
        "grav",
        "frame_joint",
        "frame_rot",
        "frame_pos",
        "axes",
    ],
)

REVOLUTE, PRISMATIC = 0, 1
#: the rows of a pose task: the frame's position and its orientation
POSE_ROWS = 6
#: below this angle (rad) the log and exp maps use their series (the exact forms lose digits)
SMALL_ANGLE = 1e-3
#: within this of π the log map reads the axis from the symmetric part of R (sin θ is too small)
NEAR_PI = 1e-2

# the scratch of `chain_terms`: one row per joint, these columns
ROT, ORIGIN, MOTION, MOTION_DOT, VEL, ACC = 0, 9, 12, 18, 24, 30
MASS, MOMENT, INERTIA, B11, MOMENTUM = 36, 37, 40, 49, 58
SCRATCH_COLUMNS = 61


@kernel(internal=True)
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@kernel(internal=True)
def _mm(A, B):
    """The product of two 3 × 3 matrices held as row-major 9-tuples."""
    return (
        A[0] * B[0] + A[1] * B[3] + A[2] * B[6],
        A[0] * B[1] + A[1] * B[4] + A[2] * B[7],
        A[0] * B[2] + A[1] * B[5] + A[2] * B[8],
        A[3] * B[0] + A[4] * B[3] + A[5] * B[6],
        A[3] * B[1] + A[4] * B[4] + A[5] * B[7],
        A[3] * B[2] + A[4] * B[5] + A[5] * B[8],
        A[6] * B[0] + A[7] * B[3] + A[8] * B[6],
        A[6] * B[1] + A[7] * B[4] + A[8] * B[7],
        A[6] * B[2] + A[7] * B[5] + A[8] * B[8],
    )


@kernel(internal=True)
def _mv(A, v0, v1, v2):
    """A v, A a row-major 9-tuple."""
    return (
        A[0] * v0 + A[1] * v1 + A[2] * v2,
        A[3] * v0 + A[4] * v1 + A[5] * v2,
        A[6] * v0 + A[7] * v1 + A[8] * v2,
    )


@kernel(internal=True)
def _mat3(A):
    """A 3 × 3 array as a row-major 9-tuple."""
    return (A[0, 0], A[0, 1], A[0, 2], A[1, 0], A[1, 1], A[1, 2], A[2, 0], A[2, 1], A[2, 2])


@kernel(internal=True)
def _row9(W, k, c):
    """W[k, c : c + 9] as a 9-tuple (a 3 × 3 matrix, row-major)."""
    return (
        W[k, c],
        W[k, c + 1],
        W[k, c + 2],
        W[k, c + 3],
        W[k, c + 4],
        W[k, c + 5],
        W[k, c + 6],
        W[k, c + 7],
        W[k, c + 8],
    )


@kernel
def log3(R):
    """The rotation vector ω = θ a of a rotation matrix R (a row-major 9-tuple): log R, θ ∈ [0, π].

    θ = atan2(½ ‖v‖, (tr R − 1)/2) with v = (R₃₂ − R₂₃, R₁₃ − R₃₁, R₂₁ − R₁₂) = 2 sin θ a; then
    ω = θ / (2 sin θ) v (its series 1 + θ²/6 + 7θ⁴/360 for small θ), or near π, where v vanishes,
    a from the symmetric part, a aᵀ = (R + Rᵀ)/2 − cos θ I over (1 − cos θ), its sign that of v.
    """
    c = 0.5 * (R[0] + R[4] + R[8] - 1.0)
    c = min(1.0, max(-1.0, c))
    v0, v1, v2 = R[7] - R[5], R[2] - R[6], R[3] - R[1]
    s = 0.5 * math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    theta = math.atan2(s, c)
    if theta < SMALL_ANGLE:
        t2 = theta * theta
        k = 0.5 * (1.0 + t2 / 6.0 + 7.0 * t2 * t2 / 360.0)
        return k * v0, k * v1, k * v2
    if theta < math.pi - NEAR_PI:
        k = 0.5 * theta / s
        return k * v0, k * v1, k * v2
    # a_i a_j (1 − c) = (R_ij + R_ji)/2 − c δ_ij: the column of the largest diagonal
    d = 1.0 - c
    i = 0
    if R[4] > R[0]:
        i = 1
    if R[8] > R[3 * i + i]:
        i = 2
    ai = math.sqrt(max(0.0, (R[3 * i + i] - c) / d))
    scale = 1.0 / (2.0 * d * ai)
    # a_j = a_i for j = i, else (R_ij + R_ji) / (2 (1 − c) a_i)
    a0 = ai if i == 0 else (R[3 * i] + R[i]) * scale
    a1 = ai if i == 1 else (R[3 * i + 1] + R[3 + i]) * scale
    a2 = ai if i == 2 else (R[3 * i + 2] + R[6 + i]) * scale
    if a0 * v0 + a1 * v1 + a2 * v2 < 0.0:
        theta = -theta
    return theta * a0, theta * a1, theta * a2


@kernel
def exp3(w0, w1, w2):
    """The rotation matrix exp([ω]×) of a rotation vector ω (a row-major 9-tuple), Rodrigues:
    I + (sin θ / θ) [ω]× + ((1 − cos θ) / θ²) [ω]×² (their series for small θ)."""
    t2 = w0 * w0 + w1 * w1 + w2 * w2
    theta = math.sqrt(t2)
    if theta < SMALL_ANGLE:
        A = 1.0 - t2 / 6.0 + t2 * t2 / 120.0
        B = 0.5 - t2 / 24.0 + t2 * t2 / 720.0
    else:
        A = math.sin(theta) / theta
        B = (1.0 - math.cos(theta)) / t2
    return (
        1.0 - B * (w1 * w1 + w2 * w2),
        B * w0 * w1 - A * w2,
        B * w0 * w2 + A * w1,
        B * w0 * w1 + A * w2,
        1.0 - B * (w0 * w0 + w2 * w2),
        B * w1 * w2 - A * w0,
        B * w0 * w2 - A * w1,
        B * w1 * w2 + A * w0,
        1.0 - B * (w0 * w0 + w1 * w1),
    )


@kernel(internal=True)
def _frame_rotation(arm, W):
    """The task frame's rotation in the world, R_f R_l (R_f its joint's, from the scratch W)."""
    Rl = _mat3(arm.frame_rot)
    if arm.frame_joint < 0:
        return Rl
    return _mm(_row9(W, arm.frame_joint, ROT), Rl)


@kernel
def task_error(arm, xr, x, err, W):
    """e = x_d − f(q) on the position's rows and, for a pose task, log(R_d Rᵀ) on the orientation's,
    R_d = exp(r_d), R the frame's rotation at the q of the last `chain_terms` (from its scratch W)."""
    m = arm.axes.shape[0]
    for r in range(m):
        err[r] = xr[r] - x[r]
    if m == POSE_ROWS:
        R = _frame_rotation(arm, W)
        D = exp3(xr[3], xr[4], xr[5])
        Rt = (R[0], R[3], R[6], R[1], R[4], R[7], R[2], R[5], R[8])
        err[3], err[4], err[5] = log3(_mm(D, Rt))  # log(R_d Rᵀ)


@kernel(internal=True)
def chain_terms(q, qd, arm, out, scratch, ntok):
    """Fill the `Terms` out, M(q), S(q, q̇), g(q), J(q), h(q, q̇) and x = f(q), of a `Chain`.

    scratch is n × SCRATCH_COLUMNS; ntok is a tuple of n values (n, a compile-time constant).
    """
    n = len(ntok)
    M, S, g, J, h, x = out.M, out.S, out.g, out.J, out.h, out.x
    W, parent = scratch, arm.parent
    for k in range(n):
        _joint_motion(q, qd, arm, W, k)
        _body_inertia(arm, W, k)
    # composites: add each subtree to its parent's, leaves first
    for k in range(n - 1, -1, -1):
        p = parent[k]
        if p >= 0:
            for c in range(MASS, SCRATCH_COLUMNS):
                W[p, c] += W[k, c]
    _pairs(arm, M, S, g, W, n)
    _task_point(arm, J, h, x, W, n)


@kernel
def chain_terms_entry(q, qd, arm, out, scratch, ntok):
    """`chain_terms` called from Python (the kernels call `chain_terms`, which has no entry from Python)."""
    chain_terms(q, qd, arm, out, scratch, ntok)


@kernel(inline="always")  # part of the loop over the joints, unrolled with it
def _joint_motion(q, qd, arm, W, k):
    """Row k of the scratch W: joint k's frame (R, o), motion axis S, velocity v, Ṡ and the
    acceleration at q̈ = 0, from its parent's row (the rows of the ancestors are filled first)."""
    parent, kind, axis, rot, pos = arm.parent, arm.kind, arm.axis, arm.rot, arm.pos
    p = parent[k]
    # the joint frame before the motion: R0 = R_λ R_l, o = o_λ + R_λ p_l
    Rl = _mat3(rot[k])
    o0, o1, o2 = pos[k, 0], pos[k, 1], pos[k, 2]
    if p < 0:
        R0 = Rl
        w0, w1, w2, u0, u1, u2 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        al0, al1, al2, b0, b1, b2 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    else:
        Rp = _row9(W, p, ROT)
        R0 = _mm(Rp, Rl)
        l0, l1, l2 = _mv(Rp, o0, o1, o2)
        o0, o1, o2 = W[p, ORIGIN] + l0, W[p, ORIGIN + 1] + l1, W[p, ORIGIN + 2] + l2
        w0, w1, w2 = W[p, VEL], W[p, VEL + 1], W[p, VEL + 2]
        u0, u1, u2 = W[p, VEL + 3], W[p, VEL + 4], W[p, VEL + 5]
        al0, al1, al2 = W[p, ACC], W[p, ACC + 1], W[p, ACC + 2]
        b0, b1, b2 = W[p, ACC + 3], W[p, ACC + 4], W[p, ACC + 5]
    e0, e1, e2 = axis[k, 0], axis[k, 1], axis[k, 2]
    a0, a1, a2 = _mv(R0, e0, e1, e2)
    if kind[k] == REVOLUTE:
        # R = R0 Rot(e, q) = R0 (1 + sin q [e]× + (1 − cos q) [e]×²)
        cq, sq = math.cos(q[k]), math.sin(q[k])
        vq = 1.0 - cq
        E = (
            cq + vq * e0 * e0,
            vq * e0 * e1 - sq * e2,
            vq * e0 * e2 + sq * e1,
            vq * e1 * e0 + sq * e2,
            cq + vq * e1 * e1,
            vq * e1 * e2 - sq * e0,
            vq * e2 * e0 - sq * e1,
            vq * e2 * e1 + sq * e0,
            cq + vq * e2 * e2,
        )
        R = _mm(R0, E)
        s0, s1, s2 = a0, a1, a2
        t0, t1, t2 = _cross(o0, o1, o2, a0, a1, a2)
    else:
        R = R0
        o0, o1, o2 = o0 + a0 * q[k], o1 + a1 * q[k], o2 + a2 * q[k]
        s0, s1, s2 = 0.0, 0.0, 0.0
        t0, t1, t2 = a0, a1, a2
    for i in range(9):
        W[k, i] = R[i]
    W[k, ORIGIN], W[k, ORIGIN + 1], W[k, ORIGIN + 2] = o0, o1, o2
    W[k, MOTION], W[k, MOTION + 1], W[k, MOTION + 2] = s0, s1, s2
    W[k, MOTION + 3], W[k, MOTION + 4], W[k, MOTION + 5] = t0, t1, t2
    # v = v_λ + S q̇, Ṡ = v × S, a = a_λ + Ṡ q̇
    qdk = qd[k]
    w0, w1, w2 = w0 + s0 * qdk, w1 + s1 * qdk, w2 + s2 * qdk
    u0, u1, u2 = u0 + t0 * qdk, u1 + t1 * qdk, u2 + t2 * qdk
    d0, d1, d2 = _cross(w0, w1, w2, s0, s1, s2)
    f0, f1, f2 = _cross(w0, w1, w2, t0, t1, t2)
    c0, c1, c2 = _cross(u0, u1, u2, s0, s1, s2)
    f0, f1, f2 = f0 + c0, f1 + c1, f2 + c2
    W[k, VEL], W[k, VEL + 1], W[k, VEL + 2] = w0, w1, w2
    W[k, VEL + 3], W[k, VEL + 4], W[k, VEL + 5] = u0, u1, u2
    W[k, MOTION_DOT], W[k, MOTION_DOT + 1], W[k, MOTION_DOT + 2] = d0, d1, d2
    W[k, MOTION_DOT + 3], W[k, MOTION_DOT + 4], W[k, MOTION_DOT + 5] = f0, f1, f2
    W[k, ACC], W[k, ACC + 1], W[k, ACC + 2] = al0 + d0 * qdk, al1 + d1 * qdk, al2 + d2 * qdk
    W[k, ACC + 3], W[k, ACC + 4], W[k, ACC + 5] = b0 + f0 * qdk, b1 + f1 * qdk, b2 + f2 * qdk


@kernel(inline="always")  # part of the loop over the joints, unrolled with it
def _body_inertia(arm, W, k):
    """Row k of the scratch W: body k's spatial inertia in the world (m, h, I_O), its momentum
    and B¹¹, from the frame and the velocity `_joint_motion` wrote in the same row."""
    R = _row9(W, k, ROT)
    o0, o1, o2 = W[k, ORIGIN], W[k, ORIGIN + 1], W[k, ORIGIN + 2]
    w0, w1, w2 = W[k, VEL], W[k, VEL + 1], W[k, VEL + 2]
    u0, u1, u2 = W[k, VEL + 3], W[k, VEL + 4], W[k, VEL + 5]
    # the body's inertia in world: m, h = m c, I_O = R Ī Rᵀ + m (|c|² 1 − c cᵀ)
    m = arm.mass[k]
    lc0, lc1, lc2 = _mv(R, arm.com[k, 0], arm.com[k, 1], arm.com[k, 2])
    cx, cy, cz = o0 + lc0, o1 + lc1, o2 + lc2
    h0, h1, h2 = m * cx, m * cy, m * cz
    RI = _mm(R, _mat3(arm.inertia[k]))
    cc = cx * cx + cy * cy + cz * cz
    cv = (cx, cy, cz)
    for r in range(3):
        for c in range(3):
            v = RI[3 * r] * R[3 * c] + RI[3 * r + 1] * R[3 * c + 1] + RI[3 * r + 2] * R[3 * c + 2]
            v -= m * cv[r] * cv[c]
            if r == c:
                v += m * cc
            W[k, INERTIA + 3 * r + c] = v
    W[k, MASS] = m
    W[k, MOMENT], W[k, MOMENT + 1], W[k, MOMENT + 2] = h0, h1, h2
    I = _row9(W, k, INERTIA)
    # momentum I v = (n, p): n = I_O ω + h × u, p = m u + ω × h
    hu0, hu1, hu2 = _cross(h0, h1, h2, u0, u1, u2)
    n0 = I[0] * w0 + I[1] * w1 + I[2] * w2 + hu0
    n1 = I[3] * w0 + I[4] * w1 + I[5] * w2 + hu1
    n2 = I[6] * w0 + I[7] * w1 + I[8] * w2 + hu2
    wh0, wh1, wh2 = _cross(w0, w1, w2, h0, h1, h2)
    W[k, MOMENTUM], W[k, MOMENTUM + 1], W[k, MOMENTUM + 2] = m * u0 + wh0, m * u1 + wh1, m * u2 + wh2
    # B¹¹ = ½ ([ω]× I_O − I_O [ω]× − (h uᵀ + u hᵀ − 2 (u·h) 1) − [n]×)
    uv = (u0, u1, u2)
    hv = (h0, h1, h2)
    uh = u0 * h0 + u1 * h1 + u2 * h2
    skew_w = (0.0, -w2, w1, w2, 0.0, -w0, -w1, w0, 0.0)
    skew_n = (0.0, -n2, n1, n2, 0.0, -n0, -n1, n0, 0.0)
    for r in range(3):
        for c in range(3):
            v = 0.0
            for j in range(3):
                v += skew_w[3 * r + j] * I[3 * j + c] - I[3 * r + j] * skew_w[3 * j + c]
            v -= hv[r] * uv[c] + uv[r] * hv[c] + skew_n[3 * r + c]
            if r == c:
                v += 2.0 * uh
            W[k, B11 + 3 * r + c] = 0.5 * v


@kernel(internal=True)
def _pairs(arm, M, S, g, W, n):
    """M, S and g from the composites: each joint i with its ancestors j (see the module)."""
    parent, g0 = arm.parent, arm.grav
    zero_dynamics(M, S, g, n)
    for i in range(n):
        mc = W[i, MASS]
        hc0, hc1, hc2 = W[i, MOMENT], W[i, MOMENT + 1], W[i, MOMENT + 2]
        I, B = _row9(W, i, INERTIA), _row9(W, i, B11)
        p0, p1, p2 = W[i, MOMENTUM], W[i, MOMENTUM + 1], W[i, MOMENTUM + 2]
        s0, s1, s2 = W[i, MOTION], W[i, MOTION + 1], W[i, MOTION + 2]
        t0, t1, t2 = W[i, MOTION + 3], W[i, MOTION + 4], W[i, MOTION + 5]
        d0, d1, d2 = W[i, MOTION_DOT], W[i, MOTION_DOT + 1], W[i, MOTION_DOT + 2]
        e0, e1, e2 = W[i, MOTION_DOT + 3], W[i, MOTION_DOT + 4], W[i, MOTION_DOT + 5]
        # F = I^c S = (I_O s + h × t, m t − h × s)
        x0, x1, x2 = _cross(hc0, hc1, hc2, t0, t1, t2)
        y0, y1, y2 = _cross(hc0, hc1, hc2, s0, s1, s2)
        F0 = I[0] * s0 + I[1] * s1 + I[2] * s2 + x0
        F1 = I[3] * s0 + I[4] * s1 + I[5] * s2 + x1
        F2 = I[6] * s0 + I[7] * s1 + I[8] * s2 + x2
        F3, F4, F5 = mc * t0 - y0, mc * t1 - y1, mc * t2 - y2
        # G = B^cᵀ S = (B¹¹ᵀ s + p × t, 0)
        z0, z1, z2 = _cross(p0, p1, p2, t0, t1, t2)
        G0 = B[0] * s0 + B[3] * s1 + B[6] * s2 + z0
        G1 = B[1] * s0 + B[4] * s1 + B[7] * s2 + z1
        G2 = B[2] * s0 + B[5] * s1 + B[8] * s2 + z2
        # H = I^c Ṡ + B^c S = (I_O d + h × e + B¹¹ s, m e − h × d − p × s)
        x0, x1, x2 = _cross(hc0, hc1, hc2, e0, e1, e2)
        y0, y1, y2 = _cross(hc0, hc1, hc2, d0, d1, d2)
        z0, z1, z2 = _cross(p0, p1, p2, s0, s1, s2)
        H0 = I[0] * d0 + I[1] * d1 + I[2] * d2 + x0 + B[0] * s0 + B[1] * s1 + B[2] * s2
        H1 = I[3] * d0 + I[4] * d1 + I[5] * d2 + x1 + B[3] * s0 + B[4] * s1 + B[5] * s2
        H2 = I[6] * d0 + I[7] * d1 + I[8] * d2 + x2 + B[6] * s0 + B[7] * s1 + B[8] * s2
        H3, H4, H5 = mc * e0 - y0 - z0, mc * e1 - y1 - z1, mc * e2 - y2 - z2
        # g_i = −S_iᵀ (h × g₀, m g₀)
        q0, q1, q2 = _cross(hc0, hc1, hc2, g0[0], g0[1], g0[2])
        g[i] = -(s0 * q0 + s1 * q1 + s2 * q2 + mc * (t0 * g0[0] + t1 * g0[1] + t2 * g0[2]))
        j = i
        while j >= 0:
            sj0, sj1, sj2 = W[j, MOTION], W[j, MOTION + 1], W[j, MOTION + 2]
            tj0, tj1, tj2 = W[j, MOTION + 3], W[j, MOTION + 4], W[j, MOTION + 5]
            m_ij = sj0 * F0 + sj1 * F1 + sj2 * F2 + tj0 * F3 + tj1 * F4 + tj2 * F5
            M[i, j] = m_ij
            M[j, i] = m_ij
            S[i, j] = (
                W[j, MOTION_DOT] * F0
                + W[j, MOTION_DOT + 1] * F1
                + W[j, MOTION_DOT + 2] * F2
                + W[j, MOTION_DOT + 3] * F3
                + W[j, MOTION_DOT + 4] * F4
                + W[j, MOTION_DOT + 5] * F5
                + sj0 * G0
                + sj1 * G1
                + sj2 * G2
            )
            if j != i:
                S[j, i] = sj0 * H0 + sj1 * H1 + sj2 * H2 + tj0 * H3 + tj1 * H4 + tj2 * H5
            j = parent[j]


@kernel(internal=True)
def _task_point(arm, J, h, x, W, n):
    """x = f(q), J and h = J̇ q̇ of the task point, on the task's axes (of the 6-vectors
    (linear; angular): for a pose, x's angular rows are log R, J's ω, h's α)."""
    f, axes = arm.frame_joint, arm.axes
    fp, parent = arm.frame_pos, arm.parent
    if f >= 0:
        p0 = W[f, ORIGIN] + W[f, 0] * fp[0] + W[f, 1] * fp[1] + W[f, 2] * fp[2]
        p1 = W[f, ORIGIN + 1] + W[f, 3] * fp[0] + W[f, 4] * fp[1] + W[f, 5] * fp[2]
        p2 = W[f, ORIGIN + 2] + W[f, 6] * fp[0] + W[f, 7] * fp[1] + W[f, 8] * fp[2]
        w0, w1, w2 = W[f, VEL], W[f, VEL + 1], W[f, VEL + 2]
        c0, c1, c2 = _cross(w0, w1, w2, p0, p1, p2)
        v0, v1, v2 = W[f, VEL + 3] + c0, W[f, VEL + 4] + c1, W[f, VEL + 5] + c2
        c0, c1, c2 = _cross(W[f, ACC], W[f, ACC + 1], W[f, ACC + 2], p0, p1, p2)
        d0, d1, d2 = _cross(w0, w1, w2, v0, v1, v2)
        acc = (
            W[f, ACC + 3] + c0 + d0,
            W[f, ACC + 4] + c1 + d1,
            W[f, ACC + 5] + c2 + d2,
            W[f, ACC],
            W[f, ACC + 1],
            W[f, ACC + 2],
        )
    else:
        p0, p1, p2 = fp[0], fp[1], fp[2]
        acc = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    m = axes.shape[0]
    if m == POSE_ROWS:
        r0, r1, r2 = log3(_frame_rotation(arm, W))
    else:
        r0, r1, r2 = 0.0, 0.0, 0.0
    point = (p0, p1, p2, r0, r1, r2)
    for r in range(m):
        x[r] = point[axes[r]]
        h[r] = acc[axes[r]]
        for c in range(n):
            J[r, c] = 0.0
    j = f
    while j >= 0:
        c0, c1, c2 = _cross(W[j, MOTION], W[j, MOTION + 1], W[j, MOTION + 2], p0, p1, p2)
        col = (
            W[j, MOTION + 3] + c0,
            W[j, MOTION + 4] + c1,
            W[j, MOTION + 5] + c2,
            W[j, MOTION],
            W[j, MOTION + 1],
            W[j, MOTION + 2],
        )
        for r in range(m):
            J[r, j] = col[axes[r]]
        j = parent[j]


def chain_record(robot: Any) -> Chain:
    """The `Chain` of a `PinocchioArm`: its model's joints, placements, inertias and task frame.

    Raises TypeError for a model with a joint that is neither revolute nor prismatic (one degree
    of freedom, motion about or along one axis).
    """
    import pinocchio as pin

    model = robot.model
    n = int(model.nv)
    if model.nq != n or model.njoints != n + 1:
        raise TypeError("the compiled path needs joints of one degree of freedom each")
    data = model.createData()
    neutral = np.zeros(n)
    parent = np.empty(n, dtype=np.int64)
    kind = np.empty(n, dtype=np.int64)
    axis, pos, com = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    rot, inertia = np.empty((n, 3, 3)), np.empty((n, 3, 3))
    mass = np.empty(n)
    for k in range(n):
        joint = k + 1
        if model.joints[joint].idx_v != k:
            raise TypeError("the compiled path needs the joints in the order of their velocities")
        # the joint's motion axis in its own frame: (linear; angular) as Pinocchio orders it
        column = np.reshape(pin.computeJointJacobian(model, data, neutral, joint), (6, n))
        local = pin.SE3(data.oMi[joint]).actInv(pin.Motion(column[:, k]))
        linear, angular = np.array(local.linear), np.array(local.angular)
        if np.linalg.norm(angular) > 1e-12 and np.linalg.norm(linear) < 1e-12:
            kind[k], axis[k] = REVOLUTE, angular / np.linalg.norm(angular)
        elif np.linalg.norm(angular) < 1e-12 and np.linalg.norm(linear) > 1e-12:
            kind[k], axis[k] = PRISMATIC, linear / np.linalg.norm(linear)
        else:
            raise TypeError(f"joint {model.names[joint]!r} is neither revolute nor prismatic")
        parent[k] = model.parents[joint] - 1
        placement = model.jointPlacements[joint]
        rot[k], pos[k] = placement.rotation, placement.translation
        body = model.inertias[joint]
        mass[k], com[k], inertia[k] = body.mass, body.lever, body.inertia
    frame = model.frames[robot.frame]
    return Chain(
        parent,
        kind,
        axis,
        rot,
        pos,
        mass,
        com,
        inertia,
        np.array(model.gravity.linear, dtype=float),
        int(frame.parentJoint) - 1,
        np.ascontiguousarray(frame.placement.rotation, dtype=float),
        np.array(frame.placement.translation, dtype=float),
        np.asarray(robot.axes, dtype=np.int64),
    )


def pack(record: Chain) -> tuple[np.ndarray, np.ndarray]:
    """A `Chain` as one float array and one integer array (see `unpack`): two arguments instead
    of thirteen for a call from Python, whose cost is per argument."""
    floats = [record.axis, record.rot, record.pos, record.mass, record.com, record.inertia]
    floats += [record.grav, record.frame_rot, record.frame_pos]
    ints = [record.parent, record.kind, np.array([record.frame_joint]), record.axes]
    return (
        np.concatenate([np.ravel(a).astype(float) for a in floats]),
        np.concatenate([np.ravel(a).astype(np.int64) for a in ints]),
    )


@kernel
def unpack(floats, ints, n):
    """The `Chain` of n joints that `pack` wrote, as views of its two arrays."""
    a = 3 * n
    b = a + 9 * n
    c = b + 3 * n
    d = c + n
    e = d + 3 * n
    f = e + 9 * n
    return Chain(
        ints[:n],
        ints[n : 2 * n],
        floats[:a].reshape((n, 3)),
        floats[a:b].reshape((n, 3, 3)),
        floats[b:c].reshape((n, 3)),
        floats[c:d],
        floats[d:e].reshape((n, 3)),
        floats[e:f].reshape((n, 3, 3)),
        floats[f : f + 3],
        ints[2 * n],
        floats[f + 3 : f + 12].reshape((3, 3)),
        floats[f + 12 : f + 15],
        ints[2 * n + 1 :],
    )
