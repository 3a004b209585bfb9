# Numba infers these kernels' types from their arguments; annotations would not be checked.
# mypy: disable-error-code="no-untyped-def"
"""One control step of a scheme, compiled, on any arm whose model terms are compiled.

The same equations as the readable NumPy path (`mintorque.schemes`): each scheme is its
substitutions (W, the previewed steps, damping, gains) into one equality-constrained LQ problem,

    min_z Σ_j ω_j ‖Φ_j z + e_j‖²_W   s.t.  A z = b,   z = (q̈_k, q̈_k+1, …, q̈_k+N),

assembled stage by stage (`add_stage`) and solved in closed form (`solve_lq`). The model terms are
the arm's own (`terms`): the closed forms of a planar arm (`mintorque.fast.planar`) or the recursive
algorithms of any chain (`mintorque.fast.chain`). The arm's kind and its joint count n are the
only compile-time choices: n is read from `ntok`, a tuple of n values, so that every loop over
the joints has a known trip count and is unrolled.
"""

from __future__ import annotations

import math

from numba import types
from numba.extending import overload

from mintorque.compiled import kernel
from mintorque.fast.chain import POSE_ROWS, SCRATCH_COLUMNS, Chain, chain_terms
from mintorque.fast.chain import task_error as chain_error
from mintorque.fast.chain import unpack as unpack_chain
from mintorque.fast.layout import Layout
from mintorque.fast.linalg import (
    RANGE_WEIGHT,
    add_stage,
    back_substitute,
    cholesky,
    forward_substitute,
    solve_lq,
)
from mintorque.fast.planar import SCRATCH_ROWS, Planar, planar_terms
from mintorque.fast.planar import unpack as unpack_planar

#: a scheme: W = M⁻ʷ (weight 0, 1, 2) or W_B = diag(wb)² (weight 3), a previewed step or not,
#: damping d, weights ω_k and ω_k+1, task gains K_P, K_D, γ, the share of gravity in the
#: objective's torque (0 when compensated), N previewed steps (`steps`, 1 for the seed's preview)
#: and wb = s_min / s_i per joint, s = τmax − τmin (ones unless W_B)
GAINS = Layout(
    "Gains",
    ("n",),
    weight=((), "int64"),
    preview=((), "bool_"),
    d=(),
    wk=(),
    wk1=(),
    kp=(),
    kd=(),
    gobj=(),
    steps=((), "int64"),
    wb=("n",),
)
Gains = GAINS.record

#: the model terms of one evaluation at (q, q̇): M(q), S(q, q̇), g(q), J(q), h = J̇ q̇ and x = f(q)
TERMS = Layout("Terms", ("n", "m"), M=("n", "n"), S=("n", "n"), g=("n",), J=("m", "n"), h=("m",), x=("m",))
Terms = TERMS.record

#: the arrays of one control step, allocated once, for n joints, an m-row task and N previewed
#: steps (nz = (N + 1) n unknowns, mz = (N + 1) m rows, np = max(N, 1) previewed references):
#: the reference (x_d, ẋ_d, ẍ_d at t_k, ẍ_d at each previewed time), the answer (q̈_k, τ_k), the
#: `Terms` at k (`now`) and at a previewed state (`ahead`), the arm's scratch (sr × sc), the LQ problem
#: (Q, r, A, b), a stage (Φ, e) and its Gram factor H, the solver's factors, the previewed
#: configuration q_plus, J of the previous previewed state (`Jprev`), the task error and the
#: window policy's features (phi)
WORKSPACE = Layout(
    "Workspace",
    ("n", "m", "nz", "mz", "np", "sr", "sc"),
    xr=("m",),
    xdr=("m",),
    xddr=("m",),
    xdd_prev=("np", "m"),
    qdd=("n",),
    tau=("n",),
    now=TERMS,
    ahead=TERMS,
    scratch=("sr", "sc"),
    Q=("nz", "nz"),
    r=("nz",),
    A=("mz", "nz"),
    b=("mz",),
    Phi=("n", "nz"),
    e=("n",),
    H=("n", "nz + 1"),
    LM=("n", "n"),
    LQ=("nz", "nz"),
    Y=("nz", "mz + 1"),
    G=("mz", "mz + 1"),
    LG=("mz", "mz"),
    z=("nz",),
    q_plus=("n",),
    err=("m",),
    Jprev=("m", "n"),
    phi=(7,),
)
Workspace = WORKSPACE.record
# the kernels written from the layouts (a kernel reads module globals, not attributes)
allocate_workspace, workspace_views, gains_views = WORKSPACE.allocate, WORKSPACE.views, GAINS.views


def terms(q, qd, arm, out, scratch, ntok):
    """Fill the `Terms` out (M(q), S(q, q̇), g(q), J(q), h(q, q̇), x = f(q)) of an arm record
    (`Planar`, `Chain`)."""
    raise NotImplementedError("compiled only")


def task_size(arm):
    """m, the task's dimension: 2 for a planar arm (a constant the compiler sees), the chain's axes."""
    raise NotImplementedError("compiled only")


def scratch_shape(arm, n):
    """The shape of the scratch array of the arm's `terms`."""
    raise NotImplementedError("compiled only")


def task_error(arm, xr, x, err, scratch):
    """Fill err = e(q, x_d), the error the feedback acts on, after `terms` at q (see `Robot.task_error`)."""
    raise NotImplementedError("compiled only")


def _record(arm) -> type | None:
    return getattr(arm, "instance_class", None) if isinstance(arm, types.BaseNamedTuple) else None


@overload(terms)
def _terms(q, qd, arm, out, scratch, ntok):
    kind = _record(arm)
    if kind is Planar:
        return lambda q, qd, arm, out, scratch, ntok: planar_terms(q, qd, arm, out, scratch, ntok)
    if kind is Chain:
        return lambda q, qd, arm, out, scratch, ntok: chain_terms(q, qd, arm, out, scratch, ntok)
    return None


@overload(task_size, inline="always")
def _task_size(arm):
    kind = _record(arm)
    if kind is Planar:
        return lambda arm: 2
    if kind is Chain:
        return lambda arm: arm.axes.shape[0]
    return None


@kernel(inline="always")
def position_size(arm):
    """The task's rows that are a position: all of them but for a pose task's (its first 3)."""
    m = task_size(arm)
    return 3 if m == POSE_ROWS else m


@overload(task_error, inline="always")
def _task_error(arm, xr, x, err, scratch):
    kind = _record(arm)
    if kind is Planar:

        def planar_error(arm, xr, x, err, scratch):
            for i in range(xr.shape[0]):
                err[i] = xr[i] - x[i]

        return planar_error
    if kind is Chain:
        return lambda arm, xr, x, err, scratch: chain_error(arm, xr, x, err, scratch)
    return None


@overload(scratch_shape, inline="always")
def _scratch_shape(arm, n):
    kind = _record(arm)
    if kind is Planar:
        return lambda arm, n: (SCRATCH_ROWS, n)
    if kind is Chain:
        return lambda arm, n: (n, SCRATCH_COLUMNS)
    return None


@kernel(internal=True)
def make_workspace(arm, n, N):
    """A new `Workspace` of an n-joint arm record and N previewed steps, each field its own array."""
    m = task_size(arm)
    sr, sc = scratch_shape(arm, n)
    return allocate_workspace(n, m, (N + 1) * n, (N + 1) * m, max(N, 1), sr, sc)


@kernel(internal=True)
def workspace_in(buf, arm, n, N):
    """The `Workspace` of an n-joint arm record and N previewed steps as views of one zeroed float
    array of `workspace_size` floats (the call from Python: one argument instead of forty)."""
    m = task_size(arm)
    sr, sc = scratch_shape(arm, n)
    return workspace_views(buf, n, m, (N + 1) * n, (N + 1) * m, max(N, 1), sr, sc)


@kernel
def workspace_dims(arm, n, N):
    """(m, scratch rows, scratch columns) of an arm record: what its `Workspace` is sized by."""
    sr, sc = scratch_shape(arm, n)
    return task_size(arm), sr, sc


def workspace_sizes(arm: Planar | Chain, n: int, N: int) -> dict[str, int]:
    """The sizes of the `Workspace` of an n-joint arm record and N previewed steps (`WORKSPACE.size`,
    `WORKSPACE.offset`)."""
    m, sr, sc = (int(v) for v in workspace_dims(arm, n, N))
    return {"n": n, "m": m, "nz": (N + 1) * n, "mz": (N + 1) * m, "np": max(N, 1), "sr": sr, "sc": sc}


@kernel(internal=True)
def evaluate_terms(q, qd, arm, ws, ntok):
    """The terms at (q, q̇) into the workspace's `now`."""
    terms(q, qd, arm, ws.now, ws.scratch, ntok)


@kernel(internal=True, _nrt=False)
def control_step(q, qd, T, gains, arm, ws, ntok):
    """One step of a scheme (`Gains`) on an arm record: fill the workspace's q̈_k (qdd) and real τ_k
    (tau) from its reference; False if the solve failed.

    (xr, xdr, xddr) = (x_d, ẋ_d, ẍ_d) at t_k and row j − 1 of xdd_prev = ẍ_d(t_k + j T), j = 1 … N,
    T the preview time of one step.
    """
    now, ahead = ws.now, ws.ahead
    M, S, g, J, h, x = now.M, now.S, now.g, now.J, now.h, now.x
    Jp = ahead.J
    scratch, Q, r, A, b, Phi, e = ws.scratch, ws.Q, ws.r, ws.A, ws.b, ws.Phi, ws.e
    z, q_plus, err, Jprev, qdd, tau = ws.z, ws.q_plus, ws.err, ws.Jprev, ws.qdd, ws.tau
    xr, xdr, xddr, xdd_prev = ws.xr, ws.xdr, ws.xddr, ws.xdd_prev
    preview, d, wk, wk1 = gains.preview, gains.d, gains.wk, gains.wk1
    kp, kd, gobj = gains.kp, gains.kd, gains.gobj
    n = len(ntok)
    terms(q, qd, arm, now, scratch, ntok)
    m = task_size(arm)
    N = gains.steps if preview else 0
    nz, mz = (N + 1) * n, (N + 1) * m
    for a in range(nz):
        r[a] = 0.0
        for c in range(nz):
            Q[a, c] = 0.0
        for c in range(mz):
            A[c, a] = 0.0
    # b_k = ẍ_d + K_D (ẋ_d − J q̇) + K_P e − h, e = x_d − f(q) (log(R_d Rᵀ) for an orientation)
    task_error(arm, xr, x, err, scratch)
    for i in range(m):
        Jqd = 0.0
        for c in range(n):
            Jqd += J[i, c] * qd[c]
            A[i, c] = J[i, c]
            Jprev[i, c] = J[i, c]
        b[i] = xddr[i] + kd * (xdr[i] - Jqd) + kp * err[i] - h[i]
    # stage j at q_j = q + j T q̇ (j = 0: q_k, the terms above): Φ_j = [T (S_j + dM_j) (j blocks), M_j],
    # e_j = (S_j + dM_j) q̇ + γ g_j (γ = 0 when gravity is compensated outside the objective); one
    # loop for all stages, so that the stage's code is compiled once
    for j in range(N + 1):
        at = now if j == 0 else ahead
        if j > 0:
            for i in range(n):
                q_plus[i] = q[i] + qd[i] * (j * T)
            terms(q_plus, qd, arm, ahead, scratch, ntok)
        Mj, Sj, gj = at.M, at.S, at.g
        for i in range(n):
            s = gobj * gj[i]
            for c in range(n):
                Sd = Sj[i, c] + d * Mj[i, c]
                s += Sd * qd[c]
                for block in range(j):
                    Phi[i, block * n + c] = T * Sd
                Phi[i, j * n + c] = Mj[i, c]
            e[i] = s
        add_stage(ws, Mj, wk if j == 0 else wk1, gains, (j + 1) * n, nz, ntok)
        if j == 0:
            continue
        # row block j of A: [J_j − J_j−1 (j blocks), J_j], b_j = ẍ_d(t + j T) − (J_j − J_j−1) q̇ / T
        for i in range(m):
            s = 0.0
            for c in range(n):
                dJ = Jp[i, c] - Jprev[i, c]
                for block in range(j):
                    A[j * m + i, block * n + c] = dJ
                A[j * m + i, j * n + c] = Jp[i, c]
                s += dJ * qd[c]
                Jprev[i, c] = Jp[i, c]
            b[j * m + i] = xdd_prev[j - 1, i] - s / T
    if not solve_lq(ws, nz, mz):
        return False
    for i in range(n):
        qdd[i] = z[i]
    for i in range(n):  # the real torque τ = M q̈ + S q̇ + g
        s = g[i]
        for c in range(n):
            s += M[i, c] * qdd[c] + S[i, c] * qd[c]
        tau[i] = s
    return True


@kernel(internal=True)
def objective_torque(gains, ws, ntok):
    """‖τ − (1 − γ) g‖²_W at the state of the last `control_step` (its τ, M and g in the workspace):
    W = I, M⁻¹, M⁻² or W_B = diag(wb)², γ = `gains.gobj` (0 when gravity is compensated: τ − g); uses
    the workspace's LM and the first column of H as scratch."""
    n = len(ntok)
    weight, H, LM, tau = gains.weight, ws.H, ws.LM, ws.tau
    for i in range(n):
        H[i, 0] = tau[i] - (1.0 - gains.gobj) * ws.now.g[i]
    if weight == RANGE_WEIGHT:
        for i in range(n):
            H[i, 0] *= gains.wb[i]
    elif weight > 0:
        if not cholesky(ws.now.M, LM, n):
            return math.inf
        forward_substitute(LM, n, H, 0, 1)
        if weight == 2:
            back_substitute(LM, n, H, 0, 1)
    s = 0.0
    for i in range(n):
        s += H[i, 0] * H[i, 0]
    return s


@kernel(internal=True)
def packed_step(q, qd, refs, T, gains, arm, buf, ntok):
    """`control_step` with the gains packed in `gains` (`GAINS.pack`), the workspace in `buf`
    (`workspace_in`) and refs = (x_d, ẋ_d, ẍ_d, the previewed ẍ_d) copied into it."""
    n = len(ntok)
    g = gains_views(gains, n)
    ws = workspace_in(buf, arm, n, g.steps if g.preview else 0)
    xr, xdr, xddr, xdd_prev = refs
    ws.xr[:] = xr
    ws.xdr[:] = xdr
    ws.xddr[:] = xddr
    ws.xdd_prev[:, :] = xdd_prev
    return control_step(q, qd, T, g, arm, ws, ntok)


@kernel
def chain_step(q, qd, refs, T, gains, floats, ints, buf, ntok):
    """`control_step` on a packed `Chain` (`chain.pack`) with packed gains (`GAINS.pack`) and the
    workspace in `buf` (`workspace_in`, q̈ and τ read from it): the call from Python with the fewest
    arguments, as each costs time; refs = (x_d, ẋ_d, ẍ_d, the previewed ẍ_d)."""
    return packed_step(q, qd, refs, T, gains, unpack_chain(floats, ints, len(ntok)), buf, ntok)


@kernel
def planar_step(q, qd, refs, T, gains, floats, buf, ntok):
    """`chain_step` for a packed `Planar` (`planar.pack`)."""
    return packed_step(q, qd, refs, T, gains, unpack_planar(floats, len(ntok)), buf, ntok)
