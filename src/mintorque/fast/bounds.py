# Numba infers these kernels' types from their arguments; annotations would not be checked.
# mypy: disable-error-code="no-untyped-def"
"""The bounded step, compiled: the four stages of `mintorque.schemes.bounded` on the kernels'
workspace, each QP solved by the dense dual active-set solver of `mintorque.fast.qp`.

A rollout keeps its arm's limits with this step when its limits record is `Bounds`
(`mintorque.fast.kept`). The QPs are a call of their own, made only at a step whose closed-form
answer breaks a bound.
"""

from __future__ import annotations

import math
from collections import namedtuple

from mintorque.compiled import kernel
from mintorque.fast.layout import Layout
from mintorque.fast.qp import QP_WORK, SOLVED, QPProblem, solve_qp
from mintorque.schemes.limits import acceleration_bounds
from mintorque.schemes.lq import SLACK_WEIGHT

#: the arm's limits kept each step (the fields of `mintorque.robots.limits.Limits`, ±inf where none)
Bounds = namedtuple("Bounds", ["lower", "upper", "velocity", "torque", "braking"])
#: the arrays of a bounded step, allocated once: the acceleration bounds lo ≤ q̈ ≤ hi, the
#: constraint rows C with their sides (cl, cu), the joints of the box rows, n_k, the relaxed
#: problem (H, g) and the QP's solution z and workspace
BOUND_WORK = Layout(
    "BoundWork",
    ("n", "m", "N"),
    lo=("n",),
    hi=("n",),
    nk=("n",),
    C=("3 * n", "(N + 2) * n"),  # nx = (N + 2) n: the decision of stage 4, z and one slack per joint
    cl=("3 * n",),
    cu=("3 * n",),
    box=(("n",), "int64"),
    H=("(N + 2) * n", "(N + 2) * n"),
    g=("(N + 2) * n",),
    z=("(N + 2) * n",),
    qp=QP_WORK.at("(N + 2) * n", "(N + 1) * m", "3 * n"),
)
BoundWork = BOUND_WORK.record
#: a `BoundWork` for an n-joint arm, an m-dimensional task and N previewed steps, a kernel
bound_workspace = BOUND_WORK.allocate


#: the stages of a bounded step (`mintorque.schemes.bounded.STAGES`); FAILED: no stage solved
CLOSED_FORM, QP, RELAXED, RELAXED_BOUNDS, FAILED = 0, 1, 2, 3, -1
#: what the QP calls violated, relative to a row's scale
QP_TOL = 1e-12


@kernel(fastmath=False, inline="always")
def bounded_step(limits, q, qd, ts, ws, bw, nz, mz, ntok):
    """Keep the `Bounds` at this step: ws holds the terms at k, the scheme's (Q, r, A, b) and its
    closed-form answer q̈, τ. Returns the stage that answered (`FAILED` if none did), q̈ and τ
    replaced by its answer.

    The test of the closed-form answer is inlined into the rollout (it runs every step); the QPs
    are a call of their own, made only when a bound is violated.
    """
    n = len(ntok)
    lo, hi, qdd, tau = bw.lo, bw.hi, ws.qdd, ws.tau
    tmax = limits.torque
    acceleration_bounds(q, qd, ts, limits.lower, limits.upper, limits.velocity, limits.braking, lo, hi)
    for i in range(n):
        if not (abs(tau[i]) <= tmax[i] and lo[i] <= qdd[i] and qdd[i] <= hi[i]):
            return _bounded_qp(limits, qd, ws, bw, nz, mz)
    return CLOSED_FORM


@kernel(internal=True, fastmath=False)
def _bounded_qp(limits, qd, ws, bw, nz, mz):
    """Stages 2–4 of a step whose closed-form answer violates a bound (`bounded_step`)."""
    M, S, g, Q, r, A, b = ws.now.M, ws.now.S, ws.now.g, ws.Q, ws.r, ws.A, ws.b
    lo, hi, nk, C, cl, cu, box, H, gv, z = bw.lo, bw.hi, bw.nk, bw.C, bw.cl, bw.cu, bw.box, bw.H, bw.g, bw.z
    qdd, tau, n = ws.qdd, ws.tau, qd.shape[0]
    tmax = limits.torque
    for i in range(n):
        s = g[i]
        for c in range(n):
            s += S[i, c] * qd[c]
        nk[i] = s
    # the rows: the torque of each joint with a limit, then a box row for each joint with a bound
    rows = 0
    for i in range(n):
        if math.isfinite(tmax[i]):
            for c in range(nz):
                C[rows, c] = M[i, c] if c < n else 0.0
            cl[rows], cu[rows] = -tmax[i] - nk[i], tmax[i] - nk[i]
            rows += 1
    nt, nb = rows, 0
    for i in range(n):
        if math.isfinite(lo[i]) or math.isfinite(hi[i]):
            for c in range(nz):
                C[rows, c] = 1.0 if c == i else 0.0
            cl[rows], cu[rows] = lo[i], hi[i]
            box[nb] = i
            rows += 1
            nb += 1
    stage = QP
    status = solve_qp(QPProblem(Q, r, A, b, C, cl, cu), nz, mz, rows, bw.qp, z, QP_TOL, 10 * (nz + rows))
    if status != SOLVED:
        # relaxed: ½ zᵀ (Q + ρ AᵀA) z + (r − ρ Aᵀ b)ᵀ z, the bounds kept
        scale = 1.0
        for a in range(nz):
            for c in range(nz):
                scale = max(scale, abs(Q[a, c]))
        rho = SLACK_WEIGHT * scale
        for a in range(nz):
            for c in range(nz):
                s = 0.0
                for i in range(mz):
                    s += A[i, a] * A[i, c]
                H[a, c] = Q[a, c] + rho * s
            s = 0.0
            for i in range(mz):
                s += A[i, a] * b[i]
            gv[a] = r[a] - rho * s
        stage = RELAXED
        status = solve_qp(QPProblem(H, gv, A, b, C, cl, cu), nz, 0, rows, bw.qp, z, QP_TOL, 10 * (nz + rows))
        if status != SOLVED:
            stage = RELAXED_BOUNDS
            status = _relax_bounds(bw, nz, nt, nb)
            if status != SOLVED:
                return FAILED
    for i in range(n):
        qdd[i] = z[i]
    for i in range(n):
        s = nk[i]
        for c in range(n):
            s += M[i, c] * qdd[c]
        tau[i] = s
    return stage


@kernel(internal=True, fastmath=False)
def _relax_bounds(bw, nz, nt, nb):
    """Stage 4 over (z, σ), on the bounded step's workspace: H gains ρ_σ I for the slacks σ, the nt
    torque rows are kept, and each of the nb box rows becomes q̈_b + σ_b ≥ lo_b and q̈_b − σ_b ≤ hi_b."""
    H, gv, C, cl, cu, box, lo, hi, z = bw.H, bw.g, bw.C, bw.cl, bw.cu, bw.box, bw.lo, bw.hi, bw.z
    scale = 1.0
    for a in range(nz):
        for c in range(nz):
            scale = max(scale, abs(H[a, c]))
    rho = SLACK_WEIGHT * scale
    nx = nz + nb
    for a in range(nx):
        for c in range(nz, nx):
            H[a, c] = 0.0
            H[c, a] = 0.0
    for j in range(nb):
        H[nz + j, nz + j] = rho
        gv[nz + j] = 0.0
    for i in range(nt):
        for c in range(nz, nx):
            C[i, c] = 0.0
    for j in range(nb):
        i = box[j]
        up, down = nt + j, nt + nb + j
        for c in range(nx):
            C[up, c] = 0.0
            C[down, c] = 0.0
        C[up, i], C[up, nz + j], cl[up], cu[up] = 1.0, 1.0, lo[i], math.inf
        C[down, i], C[down, nz + j], cl[down], cu[down] = 1.0, -1.0, -math.inf, hi[i]
    rows = nt + 2 * nb
    return solve_qp(QPProblem(H, gv, C, cl, C, cl, cu), nx, 0, rows, bw.qp, z, QP_TOL, 10 * (nx + rows))
