# Numba infers these kernels' types from their arguments; annotations would not be checked.
# mypy: disable-error-code="no-untyped-def"
"""Compiled model terms of a planar arm, the closed forms of `mintorque.robots.planar`:

J_ci[:, k] = Σ_{j=k..i} a_ij e⊥(θ_j),   J̇_ci[:, k] = −Σ_{j=k..i} a_ij e(θ_j) θ̇_j,
M = Σ_i m_i J_ciᵀ J_ci + I_i 1_iᵀ1_i,   S = Σ_i m_i J_ciᵀ J̇_ci   (the Christoffel S of a planar
chain: its links' angular Jacobians are constant),   g = −Σ_i m_i J_ciᵀ g₀,
h = −Σ_j l_j e(θ_j) θ̇_j².
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from mintorque.compiled import kernel
from mintorque.fast.linalg import zero_dynamics

#: a planar arm: masses, lengths, centres of mass, inertias (n each) and the gravity vector (2)
Planar = namedtuple("Planar", ["mass", "length", "com", "inertia", "grav"])

#: rows of `planar_terms`'s scratch (its columns: the n joints)
SCRATCH_ROWS = 7


@kernel(inline="always")
def planar_terms(q, qd, arm, out, scratch, ntok):
    """Fill the `Terms` out, M(q), S(q, q̇), g(q), J(q), h(q, q̇) and x = f(q), of a planar arm.

    scratch is 7 × n: J_ci columns (x, y), J̇_ci columns (x, y), cos θ, sin θ, θ̇; ntok is a
    tuple of n values whose length, a compile-time constant, fixes the loops' trip counts.
    """
    n = len(ntok)
    M, S, g, J, h, x = out.M, out.S, out.g, out.J, out.h, out.x
    mass, length, com, inertia, grav = arm.mass, arm.length, arm.com, arm.inertia, arm.grav
    jx, jy, dx, dy = scratch[0], scratch[1], scratch[2], scratch[3]
    ct, st, td = scratch[4], scratch[5], scratch[6]
    theta = 0.0
    theta_dot = 0.0
    for j in range(n):
        theta += q[j]
        theta_dot += qd[j]
        ct[j] = math.cos(theta)
        st[j] = math.sin(theta)
        td[j] = theta_dot
    zero_dynamics(M, S, g, n)
    for i in range(n):
        # centre of mass of link i: columns k ≤ i by a backward running sum
        ax, ay, bx, by = 0.0, 0.0, 0.0, 0.0
        for k in range(i, -1, -1):
            lever = com[i] if k == i else length[k]
            ax -= lever * st[k]
            ay += lever * ct[k]
            bx -= lever * ct[k] * td[k]
            by -= lever * st[k] * td[k]
            jx[k], jy[k], dx[k], dy[k] = ax, ay, bx, by
        mi, Ii = mass[i], inertia[i]
        for a in range(i + 1):
            g[a] -= mi * (jx[a] * grav[0] + jy[a] * grav[1])
            for b in range(i + 1):
                M[a, b] += mi * (jx[a] * jx[b] + jy[a] * jy[b]) + Ii
                S[a, b] += mi * (jx[a] * dx[b] + jy[a] * dy[b])
    ax, ay = 0.0, 0.0
    hx, hy = 0.0, 0.0
    for k in range(n - 1, -1, -1):
        ax -= length[k] * st[k]
        ay += length[k] * ct[k]
        J[0, k], J[1, k] = ax, ay
        hx -= length[k] * ct[k] * td[k] * td[k]
        hy -= length[k] * st[k] * td[k] * td[k]
    h[0], h[1] = hx, hy
    px, py = 0.0, 0.0
    for k in range(n):
        px += length[k] * ct[k]
        py += length[k] * st[k]
    x[0], x[1] = px, py


def pack(record: Planar) -> np.ndarray:
    """A `Planar` as one float array (see `unpack`)."""
    return np.concatenate([np.asarray(a, dtype=float) for a in record])


@kernel(error_model="python", fastmath=False)
def unpack(floats, n):
    """The `Planar` of n links that `pack` wrote, as views of its array."""
    return Planar(
        floats[:n], floats[n : 2 * n], floats[2 * n : 3 * n], floats[3 * n : 4 * n], floats[4 * n :]
    )
