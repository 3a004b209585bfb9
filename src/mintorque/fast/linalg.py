# Numba infers these kernels' types from their arguments; annotations would not be checked.
# mypy: disable-error-code="no-untyped-def"
"""The linear algebra of the schemes' general solution, compiled: small Cholesky factors and their
triangular solves, one affine torque stage added to the LQ objective, and the equality-constrained
LQ solution itself (the compiled `mintorque.schemes.lq.solve`).
"""

from __future__ import annotations

import math

from mintorque.compiled import kernel
from mintorque.schemes.objectives import Weighting

#: the weight code of the torque-range weighting W_B = diag(wb)²
RANGE_WEIGHT = Weighting.B.value


@kernel(inline="always")
def zero_dynamics(M, S, g, n):
    """M = S = 0 (n × n) and g = 0 (n): the sums a model's terms accumulate into."""
    for i in range(n):
        g[i] = 0.0
        for j in range(n):
            M[i, j] = 0.0
            S[i, j] = 0.0


@kernel(inline="always")
def cholesky(A, L, size):
    """A[:size, :size] = L Lᵀ, lower triangle of L filled, its diagonal holding 1 / L_jj.

    Storing the reciprocals turns every division of the triangular solves into a product
    (divisions are the latency chain of these small factorisations). Returns False if A is
    not positive definite.
    """
    for j in range(size):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        inv = 1.0 / math.sqrt(s)
        L[j, j] = inv
        for i in range(j + 1, size):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s * inv
    return True


@kernel(inline="always")
def forward_substitute(L, size, B, c0, c1):
    """B[:size, c0:c1] ← L⁻¹ B (L from `cholesky`)."""
    for c in range(c0, c1):
        for i in range(size):
            s = B[i, c]
            for k in range(i):
                s -= L[i, k] * B[k, c]
            B[i, c] = s * L[i, i]


@kernel(inline="always")
def back_substitute(L, size, B, c0, c1):
    """B[:size, c0:c1] ← L⁻ᵀ B (L from `cholesky`)."""
    for c in range(c0, c1):
        for i in range(size - 1, -1, -1):
            s = B[i, c]
            for k in range(i + 1, size):
                s -= L[k, i] * B[k, c]
            B[i, c] = s * L[i, i]


@kernel(inline="always")
def add_stage(ws, M, omega, gains, c1, ecol, ntok):
    """Q += ω Φᵀ W Φ and r += ω Φᵀ W e of the workspace's stage (Φ, e), with W = M⁻ʷ
    (w = gains.weight ∈ {0, 1, 2}) or W_B = diag(wb)² (w = 3), W = Gᵀ G.

    Written as Gram products of H = G Φ and G e: G = I, L⁻¹ (M = L Lᵀ), M⁻¹ or diag(wb). Only the
    columns 0 … c1−1 of Φ may be non-zero; H's column `ecol` holds G e; n = len(ntok).
    """
    Q, r, Phi, e, LM, H = ws.Q, ws.r, ws.Phi, ws.e, ws.LM, ws.H
    weight, wb = gains.weight, gains.wb
    n = len(ntok)
    c0 = 0
    for i in range(n):
        for c in range(c0, c1):
            H[i, c] = Phi[i, c]
        H[i, ecol] = e[i]
    if weight == RANGE_WEIGHT:
        for i in range(n):
            for c in range(c0, c1):
                H[i, c] *= wb[i]
            H[i, ecol] *= wb[i]
    elif weight > 0:
        cholesky(M, LM, n)
        forward_substitute(LM, n, H, c0, c1)
        forward_substitute(LM, n, H, ecol, ecol + 1)
        if weight == 2:
            back_substitute(LM, n, H, c0, c1)
            back_substitute(LM, n, H, ecol, ecol + 1)
    for a in range(c0, c1):
        for b in range(a, c1):
            s = 0.0
            for i in range(n):
                s += H[i, a] * H[i, b]
            Q[a, b] += omega * s
        s = 0.0
        for i in range(n):
            s += H[i, a] * H[i, ecol]
        r[a] += omega * s


@kernel(inline="always")
def solve_lq(ws, nz, mz):
    """z = A_Q# (b + A Q⁻¹ r) − Q⁻¹ r with A_Q# = Q⁻¹Aᵀ(AQ⁻¹Aᵀ)⁻¹ on the workspace's leading
    nz × nz block of Q (its upper triangle) and mz rows of A; z into ws.z.

    With Q = L Lᵀ, Ā = A L⁻ᵀ and r̄ = L⁻¹ r: A Q⁻¹ Aᵀ = Ā Āᵀ, A Q⁻¹ r = Ā r̄ and
    z = L⁻ᵀ (Āᵀ y − r̄) where (Ā Āᵀ) y = b + Ā r̄. Returns False when Q or Ā Āᵀ is not
    positive definite (a failed step).
    """
    Q, r, A, b, LQ, Y, G, LG, z = ws.Q, ws.r, ws.A, ws.b, ws.LQ, ws.Y, ws.G, ws.LG, ws.z
    for a in range(nz):
        for c in range(a):
            Q[a, c] = Q[c, a]
    if not cholesky(Q, LQ, nz):
        return False
    for i in range(nz):  # Y = L⁻¹ [Aᵀ | r] = [Āᵀ | r̄]
        for c in range(mz):
            Y[i, c] = A[c, i]
        Y[i, mz] = r[i]
    forward_substitute(LQ, nz, Y, 0, mz + 1)
    for a in range(mz):  # G = Ā Āᵀ, and its last column b + Ā r̄
        for c in range(a + 1):
            s = 0.0
            for i in range(nz):
                s += Y[i, a] * Y[i, c]
            G[a, c] = s
            G[c, a] = s
        s = b[a]
        for i in range(nz):
            s += Y[i, a] * Y[i, mz]
        G[a, mz] = s
    if not cholesky(G, LG, mz):
        return False
    forward_substitute(LG, mz, G, mz, mz + 1)
    back_substitute(LG, mz, G, mz, mz + 1)
    for i in range(nz):
        s = -Y[i, mz]
        for c in range(mz):
            s += Y[i, c] * G[c, mz]
        z[i] = s
    for i in range(nz - 1, -1, -1):  # z ← L⁻ᵀ z
        s = z[i]
        for k in range(i + 1, nz):
            s -= LQ[k, i] * z[k]
        z[i] = s * LQ[i, i]
    return True
