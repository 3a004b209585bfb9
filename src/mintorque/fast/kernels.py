# Numba infers these kernels' types from their arguments; annotations would not be checked.
# mypy: disable-error-code="no-untyped-def"
"""Compiled kernels (Numba): one control step and whole rollouts, for any arm with compiled terms.

The same equations as the readable NumPy path (`mintorque.schemes`, `mintorque.simulation`),
written as loops over preallocated workspaces so that a control step costs its arithmetic. The
model terms come from `terms`, which picks the arm's own: the closed forms of a planar arm
(`mintorque.fast.planar`) or the recursive algorithms of any chain (`mintorque.fast.chain`).

Compiled functions are cached on disk (`cache=True`): a second process loads them.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit, prange, types
from numba.extending import overload

from mintorque.fast.bounds import FAILED, RELAXED, bound_workspace, enforce
from mintorque.fast.chain import POSE_ROWS, SCRATCH_COLUMNS, Chain, chain_terms
from mintorque.fast.chain import task_error as chain_error
from mintorque.fast.chain import unpack as unpack_chain
from mintorque.fast.planar import SCRATCH_ROWS, Planar, planar_terms
from mintorque.fast.planar import unpack as unpack_planar
from mintorque.metrics import METRIC_NAMES
from mintorque.schemes.objectives import Weighting
from mintorque.schemes.window import NULL_DAMPING, network_window
from mintorque.simulation.loop import DIVERGENCE_SPEED
from mintorque.tasks.line import bang_bang

#: a scheme: W = M⁻ʷ (weight 0, 1, 2) or W_B = diag(wb)² (weight 3), a previewed step or not,
#: damping d, weights ω_k and ω_k+1, task gains K_P, K_D, γ, the share of gravity in the
#: objective's torque (0 when compensated), N previewed steps (`steps`, 1 for the seed's preview)
#: and wb = s_min / s_i per joint, s = τmax − τmin (ones unless W_B)
Gains = namedtuple("Gains", ["weight", "preview", "d", "wk", "wk1", "kp", "kd", "gobj", "steps", "wb"])
#: the weight code of the torque-range weighting W_B (`Weighting.B.value`)
RANGE_WEIGHT = Weighting.B.value
#: a fixed preview window p
Fixed = namedtuple("Fixed", ["p"])
#: a window that changes from step to step: the policy network (`params` and `dims`, `choices` of
#: a choice head or empty, p_min, p_max, chosen every `every` samples; `hidden` its scratch of
#: 2 max(dims) floats; `mintorque.schemes.window`); p is its value at rest
Window = namedtuple("Window", ["p", "params", "dims", "choices", "p_min", "p_max", "every", "hidden"])
#: a window chosen by look-ahead every `every` samples among the candidate `choices`, by running
#: the closed loop on for `horizon` samples (0: to the end of the run) with each one
#: (`lookahead_window`); p is its value at rest
Lookahead = namedtuple("Lookahead", ["p", "choices", "every", "horizon"])
#: the task: x_d = x0 + s(t) u, s the bang-bang profile of length L and peak acceleration A
Line = namedtuple("Line", ["x0", "u", "L", "A"])
#: any other task, sampled at t_k = k T_s: x_d, ẋ_d, ẍ_d (rows k, long enough for the previews,
#: zero past the table), its duration T_f and peak acceleration A (the window policies' features)
Sampled = namedtuple("Sampled", ["x", "xd", "xdd", "Tf", "A"])
#: what a rollout records at each sample (empty arrays when it records nothing); for a pose task
#: x and xd hold (p, r) and `orient` the orientation error ‖log(R_d Rᵀ)‖
Logs = namedtuple("Logs", ["t", "q", "qd", "qdd", "tau", "x", "xd", "stage", "orient"])
#: the arrays of one control step, allocated once: the terms at k and at k+ (a previewed
#: state), the planar scratch, the LQ problem (Q, r, A, b), the solver's factors, and J of the
#: previous previewed state (`Jprev`)
Workspace = namedtuple(
    "Workspace",
    [
        "M",
        "S",
        "g",
        "J",
        "h",
        "x",
        "Mp",
        "Sp",
        "gp",
        "Jp",
        "hp",
        "xp",
        "scratch",
        "Q",
        "r",
        "A",
        "b",
        "Phi",
        "e",
        "H",
        "LM",
        "LQ",
        "Y",
        "G",
        "LG",
        "z",
        "q_plus",
        "phi",
        "err",
        "Jprev",
    ],
)

#: the columns of a rollout's metrics row, before the n per-joint peaks: the metrics of
#: `mintorque.metrics`, in its order, then what the loop counts
COLUMNS = (*METRIC_NAMES, "diverged", "samples", "preview_sum", "preview_min", "preview_max", "relaxed_steps")
PEAK_TAU = COLUMNS.index("peak_torque_norm")
SUM_TAU2 = COLUMNS.index("torque_norm_sq_integral")
SUM_TAU = COLUMNS.index("impulse")
WORK = COLUMNS.index("work")
PEAK_SPEED = COLUMNS.index("peak_joint_speed")
FINAL_SPEED = COLUMNS.index("final_joint_speed")
PEAK_ERR = COLUMNS.index("peak_tracking_error")
ORIENT_ERR = COLUMNS.index("peak_orientation_error")
SPEED_RATIO = COLUMNS.index("peak_speed_ratio")
TORQUE_RATIO = COLUMNS.index("peak_torque_ratio")
MARGIN = COLUMNS.index("min_position_margin")
RELAXED_STEPS = COLUMNS.index("relaxed_steps")
DIVERGED = COLUMNS.index("diverged")
SAMPLES = COLUMNS.index("samples")
PREVIEW_SUM = COLUMNS.index("preview_sum")
PREVIEW_MIN = COLUMNS.index("preview_min")
PREVIEW_MAX = COLUMNS.index("preview_max")
N_SCALAR_METRICS = len(COLUMNS)


def terms(q, qd, arm, M, S, g, J, h, x, scratch, ntok):
    """Fill M(q), S(q, q̇), g(q), J(q), h(q, q̇) and x = f(q) of an arm record (`Planar`, `Chain`)."""
    raise NotImplementedError("compiled only")


def task_size(arm):
    """m, the task's dimension: 2 for a planar arm (a constant the compiler sees), the chain's axes."""
    raise NotImplementedError("compiled only")


def scratch_shape(arm, n):
    """The shape of the scratch array of the arm's `terms`."""
    raise NotImplementedError("compiled only")


def position_size(arm):
    """The task's rows that are a position: all of a planar arm's or a position chain's, 3 of a pose."""
    raise NotImplementedError("compiled only")


def task_error(arm, xr, x, err, scratch):
    """Fill err = e(q, x_d), the error the feedback acts on, after `terms` at q (see `Robot.task_error`)."""
    raise NotImplementedError("compiled only")


def _record(arm) -> type | None:
    return getattr(arm, "instance_class", None) if isinstance(arm, types.BaseNamedTuple) else None


@overload(terms)
def _terms(q, qd, arm, M, S, g, J, h, x, scratch, ntok):
    kind = _record(arm)
    if kind is Planar:
        return lambda q, qd, arm, M, S, g, J, h, x, scratch, ntok: planar_terms(
            q, qd, arm, M, S, g, J, h, x, scratch, ntok
        )
    if kind is Chain:
        return lambda q, qd, arm, M, S, g, J, h, x, scratch, ntok: chain_terms(
            q, qd, arm, M, S, g, J, h, x, scratch, ntok
        )
    return None


@overload(task_size, inline="always")
def _task_size(arm):
    kind = _record(arm)
    if kind is Planar:
        return lambda arm: 2
    if kind is Chain:
        return lambda arm: arm.axes.shape[0]
    return None


@overload(position_size, inline="always")
def _position_size(arm):
    kind = _record(arm)
    if kind is Planar:
        return lambda arm: 2
    if kind is Chain:
        return lambda arm: 3 if arm.axes.shape[0] == POSE_ROWS else arm.axes.shape[0]
    return None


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


def task_timing(task):
    """(T_f, A) of a task record: its duration and peak acceleration."""
    raise NotImplementedError("compiled only")


def task_reference(task, k, t, T, pk, xr, xdr, xddr, xdd_prev):
    """Fill x_d, ẋ_d, ẍ_d at t_k = t and row j − 1 of xdd_prev with ẍ_d at t_k + j T (= t_{k + j pk}),
    j = 1 … N (its rows), from a task record."""
    raise NotImplementedError("compiled only")


@overload(task_timing, inline="always")
def _task_timing(task):
    kind = _record(task)
    if kind is Line:
        return lambda task: (2.0 * math.sqrt(task.L / task.A), task.A)
    if kind is Sampled:
        return lambda task: (task.Tf, task.A)
    return None


@overload(task_reference, inline="always")
def _task_reference(task, k, t, T, pk, xr, xdr, xddr, xdd_prev):
    kind = _record(task)
    if kind is Line:

        def line(task, k, t, T, pk, xr, xdr, xddr, xdd_prev):
            s, sd, sdd = bang_bang(t, task.L, task.A)
            for i in range(xr.shape[0]):
                xr[i] = task.x0[i] + s * task.u[i]
                xdr[i] = sd * task.u[i]
                xddr[i] = sdd * task.u[i]
            for j in range(xdd_prev.shape[0]):
                sdd_prev = bang_bang(t + (j + 1) * T, task.L, task.A)[2]
                for i in range(xr.shape[0]):
                    xdd_prev[j, i] = sdd_prev * task.u[i]

        return line
    if kind is Sampled:

        def sampled(task, k, t, T, pk, xr, xdr, xddr, xdd_prev):
            last = task.x.shape[0] - 1
            row = min(k, last)
            for i in range(xr.shape[0]):
                xr[i] = task.x[row, i]
                xdr[i] = task.xd[row, i] if k <= last else 0.0
                xddr[i] = task.xdd[row, i] if k <= last else 0.0
            for j in range(xdd_prev.shape[0]):
                ahead = k + (j + 1) * pk
                for i in range(xr.shape[0]):
                    xdd_prev[j, i] = task.xdd[ahead, i] if ahead <= last else 0.0

        return sampled
    return None


def window_at(window, k, p, q, qd, t, Tf, accel, ts, arm, ws, ntok, task, samples, gains):
    """p_k: a `Fixed` window's p, or a `Window` policy's choice (`window_policy`) or a
    `Lookahead`'s (`lookahead_window`) at the samples k = 0, every, 2 every, … (p, the previous
    p_k, between them)."""
    raise NotImplementedError("compiled only")


def window_row(window, i):
    """The window of rollout i of a batch, whose `p` holds one value per rollout."""
    raise NotImplementedError("compiled only")


@overload(window_at)
def _window_at(window, k, p, q, qd, t, Tf, accel, ts, arm, ws, ntok, task, samples, gains):
    # a fixed window is its own type, so that a rollout with one never compiles the policy
    kind = _record(window)
    if kind is Fixed:
        return lambda window, k, p, q, qd, t, Tf, accel, ts, arm, ws, ntok, task, samples, gains: window.p
    if kind is Window:

        def choose(window, k, p, q, qd, t, Tf, accel, ts, arm, ws, ntok, task, samples, gains):
            if k % window.every != 0:
                return p
            return window_policy(q, qd, t, Tf, accel, ts, window, arm, ws, ntok)

        return choose
    if kind is Lookahead:

        def look(window, k, p, q, qd, t, Tf, accel, ts, arm, ws, ntok, task, samples, gains):
            if k % window.every != 0:
                return p
            return lookahead_window(window, k, p, q, qd, task, samples, ts, gains, arm, ntok)

        return look
    return None


@overload(window_row, inline="always")
def _window_row(window, i):
    kind = _record(window)
    if kind is Fixed:
        return lambda window, i: Fixed(window.p[i])
    if kind is Lookahead:
        return lambda window, i: Lookahead(window.p[i], window.choices, window.every, window.horizon)
    if kind is Window:
        return lambda window, i: Window(
            window.p[i],
            window.params,
            window.dims,
            window.choices,
            window.p_min,
            window.p_max,
            window.every,
            np.empty_like(window.hidden),  # each rollout its own scratch
        )
    return None


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract", "nsz"}, inline="always")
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


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract", "nsz"}, inline="always")
def forward_substitute(L, size, B, c0, c1):
    """B[:size, c0:c1] ← L⁻¹ B (L from `cholesky`)."""
    for c in range(c0, c1):
        for i in range(size):
            s = B[i, c]
            for k in range(i):
                s -= L[i, k] * B[k, c]
            B[i, c] = s * L[i, i]


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract", "nsz"}, inline="always")
def back_substitute(L, size, B, c0, c1):
    """B[:size, c0:c1] ← L⁻ᵀ B (L from `cholesky`)."""
    for c in range(c0, c1):
        for i in range(size - 1, -1, -1):
            s = B[i, c]
            for k in range(i + 1, size):
                s -= L[k, i] * B[k, c]
            B[i, c] = s * L[i, i]


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract", "nsz"}, inline="always")
def add_stage(Q, r, Phi, e, omega, weight, M, LM, H, n, c0, c1, ecol, wb):
    """Q += ω Φᵀ W Φ and r += ω Φᵀ W e, with W = M⁻ʷ (w = weight ∈ {0, 1, 2}) or W_B = diag(wb)²
    (w = 3), W = Gᵀ G.

    Written as Gram products of H = G Φ and G e: G = I, L⁻¹ (M = L Lᵀ), M⁻¹ or diag(wb). Only the
    columns c0 … c1−1 of Φ may be non-zero; H's column `ecol` holds G e.
    """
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


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract", "nsz"}, inline="always")
def solve_lq(Q, r, A, b, nz, mz, LQ, Y, G, LG, z):
    """z = A_Q# (b + A Q⁻¹ r) − Q⁻¹ r with A_Q# = Q⁻¹Aᵀ(AQ⁻¹Aᵀ)⁻¹; Q holds its upper triangle.

    With Q = L Lᵀ, Ā = A L⁻ᵀ and r̄ = L⁻¹ r: A Q⁻¹ Aᵀ = Ā Āᵀ, A Q⁻¹ r = Ā r̄ and
    z = L⁻ᵀ (Āᵀ y − r̄) where (Ā Āᵀ) y = b + Ā r̄. Returns False when Q or Ā Āᵀ is not
    positive definite (a failed step).
    """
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


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract", "nsz"})
def workspace_shapes(arm, n, N):
    """The shapes of the `Workspace` fields of an n-joint arm record (vectors as k × 1), sized
    for a preview of N steps: z = (q̈_k, q̈_k+1, …, q̈_k+N) and (N + 1) m rows of A."""
    m = task_size(arm)
    nz, mz = (N + 1) * n, (N + 1) * m
    return (
        (n, n),
        (n, n),
        (n, 1),
        (m, n),
        (m, 1),
        (m, 1),
        (n, n),
        (n, n),
        (n, 1),
        (m, n),
        (m, 1),
        (m, 1),
        scratch_shape(arm, n),
        (nz, nz),
        (nz, 1),
        (mz, nz),
        (mz, 1),
        (n, nz),
        (n, 1),
        (n, nz + 1),
        (n, n),
        (nz, nz),
        (nz, mz + 1),
        (mz, mz + 1),
        (mz, mz),
        (nz, 1),
        (n, 1),
        (7, 1),
        (m, 1),
        (m, n),
    )


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract", "nsz"})
def workspace_size(arm, n, N):
    """The floats of a `Workspace` (see `workspace_in`)."""
    size = 0
    for shape in workspace_shapes(arm, n, N):
        size += shape[0] * shape[1]
    return size


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract", "nsz"})
def workspace_in(buf, arm, n, N):
    """The `Workspace` of an n-joint arm record and N previewed steps as views of one zeroed float
    array of `workspace_size` floats: one allocation, or none when the caller keeps the array."""
    sh = workspace_shapes(arm, n, N)
    o = np.zeros(len(sh) + 1, dtype=np.int64)
    for i in range(len(sh)):
        o[i + 1] = o[i] + sh[i][0] * sh[i][1]
    return Workspace(
        buf[o[0] : o[1]].reshape(sh[0]),
        buf[o[1] : o[2]].reshape(sh[1]),
        buf[o[2] : o[3]],
        buf[o[3] : o[4]].reshape(sh[3]),
        buf[o[4] : o[5]],
        buf[o[5] : o[6]],
        buf[o[6] : o[7]].reshape(sh[6]),
        buf[o[7] : o[8]].reshape(sh[7]),
        buf[o[8] : o[9]],
        buf[o[9] : o[10]].reshape(sh[9]),
        buf[o[10] : o[11]],
        buf[o[11] : o[12]],
        buf[o[12] : o[13]].reshape(sh[12]),
        buf[o[13] : o[14]].reshape(sh[13]),
        buf[o[14] : o[15]],
        buf[o[15] : o[16]].reshape(sh[15]),
        buf[o[16] : o[17]],
        buf[o[17] : o[18]].reshape(sh[17]),
        buf[o[18] : o[19]],
        buf[o[19] : o[20]].reshape(sh[19]),
        buf[o[20] : o[21]].reshape(sh[20]),
        buf[o[21] : o[22]].reshape(sh[21]),
        buf[o[22] : o[23]].reshape(sh[22]),
        buf[o[23] : o[24]].reshape(sh[23]),
        buf[o[24] : o[25]].reshape(sh[24]),
        buf[o[25] : o[26]],
        buf[o[26] : o[27]],
        buf[o[27] : o[28]],
        buf[o[28] : o[29]],
        buf[o[29] : o[30]].reshape(sh[29]),
    )


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract", "nsz"})
def make_workspace(arm, n, N):
    """A new `Workspace` of an n-joint arm record and N previewed steps, each field its own array
    (which the compiler knows do not overlap, unlike the views of `workspace_in`)."""
    m = task_size(arm)
    nz, mz = (N + 1) * n, (N + 1) * m
    return Workspace(
        np.empty((n, n)),
        np.empty((n, n)),
        np.empty(n),
        np.empty((m, n)),
        np.empty(m),
        np.empty(m),
        np.empty((n, n)),
        np.empty((n, n)),
        np.empty(n),
        np.empty((m, n)),
        np.empty(m),
        np.empty(m),
        np.zeros(scratch_shape(arm, n)),
        np.zeros((nz, nz)),
        np.zeros(nz),
        np.zeros((mz, nz)),
        np.zeros(mz),
        np.zeros((n, nz)),
        np.zeros(n),
        np.zeros((n, nz + 1)),
        np.zeros((n, n)),
        np.zeros((nz, nz)),
        np.zeros((nz, mz + 1)),
        np.zeros((mz, mz + 1)),
        np.zeros((mz, mz)),
        np.zeros(nz),
        np.empty(n),
        np.empty(7),
        np.empty(m),
        np.empty((m, n)),
    )


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract", "nsz"})
def control_step(q, qd, xr, xdr, xddr, xdd_prev, T, gains, arm, ws, qdd, tau, ntok):
    """One step of a scheme (`Gains`) on an arm record: fill q̈_k and the real τ_k; False if the solve failed.

    (xr, xdr, xddr) = (x_d, ẋ_d, ẍ_d) at t_k and row j − 1 of xdd_prev = ẍ_d(t_k + j T), j = 1 … N,
    T the preview time of one step. ntok is a tuple of n values: its length is a compile-time
    constant, so every loop over the joints has a known trip count and is unrolled.
    """
    M, S, g, J, h, x = ws.M, ws.S, ws.g, ws.J, ws.h, ws.x
    Mp, Sp, gp, Jp, hp, xp = ws.Mp, ws.Sp, ws.gp, ws.Jp, ws.hp, ws.xp
    scratch, Q, r, A, b, Phi, e, H, LM = ws.scratch, ws.Q, ws.r, ws.A, ws.b, ws.Phi, ws.e, ws.H, ws.LM
    LQ, Y, G, LG, z, q_plus, err, Jprev = ws.LQ, ws.Y, ws.G, ws.LG, ws.z, ws.q_plus, ws.err, ws.Jprev
    weight, preview, d, wk, wk1 = gains.weight, gains.preview, gains.d, gains.wk, gains.wk1
    kp, kd, gobj = gains.kp, gains.kd, gains.gobj
    n = len(ntok)
    terms(q, qd, arm, M, S, g, J, h, x, scratch, ntok)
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
    # stage k: Φ₀ = [M, 0], e₀ = (S + dM) q̇ + γ g (γ = 0 when gravity is compensated outside the objective)
    for i in range(n):
        s = gobj * g[i]
        for c in range(n):
            s += (S[i, c] + d * M[i, c]) * qd[c]
            Phi[i, c] = M[i, c]
        e[i] = s
    add_stage(Q, r, Phi, e, wk, weight, M, LM, H, n, 0, n, nz, gains.wb)
    for j in range(1, N + 1):  # the previewed steps, at q_j = q + j T q̇
        for i in range(n):
            q_plus[i] = q[i] + qd[i] * (j * T)
        terms(q_plus, qd, arm, Mp, Sp, gp, Jp, hp, xp, scratch, ntok)
        # stage j: Φ_j = [T (S_j + dM_j) (j blocks), M_j], e_j = (S_j + dM_j) q̇ + γ g_j
        for i in range(n):
            s = gobj * gp[i]
            for c in range(n):
                Sd = Sp[i, c] + d * Mp[i, c]
                s += Sd * qd[c]
                for block in range(j):
                    Phi[i, block * n + c] = T * Sd
                Phi[i, j * n + c] = Mp[i, c]
            e[i] = s
        add_stage(Q, r, Phi, e, wk1, weight, Mp, LM, H, n, 0, (j + 1) * n, nz, gains.wb)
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
    if not solve_lq(Q, r, A, b, nz, mz, LQ, Y, G, LG, z):
        return False
    for i in range(n):
        qdd[i] = z[i]
    for i in range(n):  # the real torque τ = M q̈ + S q̇ + g
        s = g[i]
        for c in range(n):
            s += M[i, c] * qdd[c] + S[i, c] * qd[c]
        tau[i] = s
    return True


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract", "nsz"})
def packed_gains(v):
    """The `Gains` that `v` = (weight, preview, d, ω_k, ω_k+1, K_P, K_D, γ, N, wb_1 … wb_n) holds,
    as floats."""
    return Gains(np.int64(v[0]), v[1] != 0.0, v[2], v[3], v[4], v[5], v[6], v[7], np.int64(v[8]), v[9:])


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract", "nsz"})
def chain_step(q, qd, xr, xdr, xddr, xdd_prev, T, gains, floats, ints, buf, qdd, tau, ntok):
    """`control_step` on a packed `Chain` (`chain.pack`) with packed gains and the workspace in
    `buf` (`workspace_in`): the call from Python with the fewest arguments, as each costs time."""
    arm = unpack_chain(floats, ints, len(ntok))
    g = packed_gains(gains)
    ws = workspace_in(buf, arm, len(ntok), g.steps if g.preview else 0)
    return control_step(q, qd, xr, xdr, xddr, xdd_prev, T, g, arm, ws, qdd, tau, ntok)


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract", "nsz"})
def planar_step(q, qd, xr, xdr, xddr, xdd_prev, T, gains, floats, buf, qdd, tau, ntok):
    """`chain_step` for a packed `Planar` (`planar.pack`)."""
    arm = unpack_planar(floats, len(ntok))
    g = packed_gains(gains)
    ws = workspace_in(buf, arm, len(ntok), g.steps if g.preview else 0)
    return control_step(q, qd, xr, xdr, xddr, xdd_prev, T, g, arm, ws, qdd, tau, ntok)


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract", "nsz"})
def window_policy(q, qd, t, Tf, accel, ts, window, arm, ws, ntok):
    """p_k = `network_window`(φ_k), φ_k as in `mintorque.schemes.window`, at t_k = t:

    φ_k = (1, ‖q̇‖ T̄, ‖M(q + q̇ T̄) − M(q)‖_F / ‖M(q)‖_F, min(T_f − t, T̄)⁺ / T̄, A,
           ‖q̇ − Jᵀ (J Jᵀ + λ² I)⁻¹ J q̇‖ T̄, min(t / T_f, 1)),  T̄ = p_max T_s;

    uses the k and k+ parts and the Gram factors (G, LG) of the workspace as scratch (the
    control step refills them).
    """
    M, S, g, J, h, x = ws.M, ws.S, ws.g, ws.J, ws.h, ws.x
    Mp, Sp, gp, Jp, hp, xp = ws.Mp, ws.Sp, ws.gp, ws.Jp, ws.hp, ws.xp
    scratch, q_plus, G, LG = ws.scratch, ws.q_plus, ws.G, ws.LG
    n = len(ntok)
    m = J.shape[0]
    T = window.p_max * ts
    speed2 = 0.0
    for i in range(n):
        q_plus[i] = q[i] + qd[i] * T
        speed2 += qd[i] * qd[i]
    terms(q, qd, arm, M, S, g, J, h, x, scratch, ntok)
    terms(q_plus, qd, arm, Mp, Sp, gp, Jp, hp, xp, scratch, ntok)
    num, den = 0.0, 0.0
    for a in range(n):
        for c in range(n):
            dm = Mp[a, c] - M[a, c]
            num += dm * dm
            den += M[a, c] * M[a, c]
    # the self-motion: G[:, :m] = J Jᵀ + λ² I, G[:, m] = J q̇ ← (J Jᵀ + λ² I)⁻¹ J q̇
    for a in range(m):
        s = 0.0
        for i in range(n):
            s += J[a, i] * qd[i]
        G[a, m] = s
        for c in range(a + 1):
            s = NULL_DAMPING if a == c else 0.0
            for i in range(n):
                s += J[a, i] * J[c, i]
            G[a, c] = s
            G[c, a] = s
    null2 = 0.0
    if cholesky(G, LG, m):
        forward_substitute(LG, m, G, m, m + 1)
        back_substitute(LG, m, G, m, m + 1)
        for i in range(n):
            v = qd[i]
            for a in range(m):
                v -= J[a, i] * G[a, m]
            null2 += v * v
    else:
        null2 = math.inf
    phi = ws.phi
    phi[0], phi[1], phi[2] = 1.0, math.sqrt(speed2) * T, math.sqrt(num / den)
    phi[3], phi[4] = min(max(Tf - t, 0.0), T) / T, accel
    phi[5] = math.sqrt(null2) * T
    phi[6] = min(max(t, 0.0) / Tf, 1.0) if Tf > 0.0 else 1.0
    return network_window(
        window.params, window.dims, window.choices, phi, window.hidden, window.p_min, window.p_max
    )


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract", "nsz"})
def policy_loop(window, Q, QD, T, Tf, accel, ts, arm, ntok):
    """Σ p_k of `window_policy` at the states (Q[i], QD[i]) at t = T[i], each evaluated in turn:
    what the benchmark times to measure one evaluation of a policy (features and network)."""
    ws = make_workspace(arm, Q.shape[1], 1)
    total = 0
    for i in range(Q.shape[0]):
        total += window_policy(Q[i], QD[i], T[i], Tf, accel, ts, window, arm, ws, ntok)
    return total


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract", "nsz"}, inline="always")
def objective_torque(tau, gains, ws, n):
    """‖τ − (1 − γ) g‖²_W at the state of the last `control_step` (its M and g in the workspace):
    W = I, M⁻¹, M⁻² or W_B = diag(wb)², γ = `gains.gobj` (0 when gravity is compensated: τ − g); uses the
    workspace's LM and the first column of H as scratch."""
    weight, H, LM = gains.weight, ws.H, ws.LM
    for i in range(n):
        H[i, 0] = tau[i] - (1.0 - gains.gobj) * ws.g[i]
    if weight == RANGE_WEIGHT:
        for i in range(n):
            H[i, 0] *= gains.wb[i]
    elif weight > 0:
        if not cholesky(ws.M, LM, n):
            return math.inf
        forward_substitute(LM, n, H, 0, 1)
        if weight == 2:
            back_substitute(LM, n, H, 0, 1)
    s = 0.0
    for i in range(n):
        s += H[i, 0] * H[i, 0]
    return s


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract", "nsz"})
def lookahead_window(window, k, p, q, qd, task, samples, ts, gains, arm, ntok):
    """p_k by look-ahead: from (q_k, q̇_k), the closed loop on the model run on with each candidate
    fixed window c (the current p first, then `choices`) for the samples k … k + horizon − 1
    (to the end of the run when horizon = 0); returns the c of least Σ ‖τ_j − γ g_j‖²_W T_s, the
    scheme's own measure (W = M⁻ʷ or W_B, γ = 1 when gravity is compensated, else 0), a diverged or
    failed candidate costing inf (p if every candidate failed)."""
    n = q.shape[0]
    N = gains.steps
    m = task_size(arm)
    ws = make_workspace(arm, n, N)
    xr, xdr, xddr, xdd_prev = np.empty(m), np.empty(m), np.empty(m), np.empty((max(N, 1), m))
    q2, qd2, qdd, tau = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    end = samples if window.horizon <= 0 else min(samples, k + window.horizon)
    best, pick = math.inf, p
    for ci in range(-1, window.choices.shape[0]):
        c = p if ci < 0 else window.choices[ci]
        if ci >= 0 and c == p:
            continue
        for i in range(n):
            q2[i], qd2[i] = q[i], qd[i]
        cost = 0.0
        for j in range(k, end):
            speed2 = 0.0
            for i in range(n):
                speed2 += qd2[i] * qd2[i]
            if not speed2 <= DIVERGENCE_SPEED * DIVERGENCE_SPEED:  # nan included
                cost = math.inf
                break
            task_reference(task, j, j * ts, c * ts, c, xr, xdr, xddr, xdd_prev)
            if not control_step(q2, qd2, xr, xdr, xddr, xdd_prev, c * ts, gains, arm, ws, qdd, tau, ntok):
                cost = math.inf
                break
            cost += objective_torque(tau, gains, ws, n) * ts
            for i in range(n):
                q2[i] += qd2[i] * ts + 0.5 * qdd[i] * ts * ts
                qd2[i] += qdd[i] * ts
            if not cost < best:  # no better than the best so far: stop early
                break
        if cost < best:
            best, pick = cost, c
    return pick


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract", "nsz"})
def rollout(q0, task, samples, ts, gains, window, arm, limits, record, logs, metrics, ntok):
    """The closed loop of a scheme (`Gains`, `Window`) on an arm record from rest at q0 along a task
    (a `Line`, or any other `Sampled`; for a pose task x_d = (p_d, r_d)),
    for `samples` samples of T_s = ts, with the arm's limits measured (`Limits`) or kept (`Bounds`).

    Fills `metrics` (see the column constants) and, when `record`, the `Logs` (`stage`: the stage of
    each bounded step, `mintorque.fast.bounds`). Returns the number of samples kept (fewer than
    `samples` when the run diverged). With a `Window` (and a preview scheme) the window p_k comes
    from the policy every `window.every` samples, with a `Lookahead` from its candidates' rollouts
    every `window.every` samples (held between); with a `Fixed` one p_k = p.
    """
    preview = gains.preview
    N = gains.steps if preview else 0
    n = q0.shape[0]
    ws = make_workspace(arm, n, N)
    m = task_size(arm)
    npos = position_size(arm)
    bw = bound_workspace(n, m, N)
    nz, mz = (N + 1) * n, (N + 1) * m
    has_speed, has_torque, has_range = False, False, False
    for i in range(n):
        has_speed |= math.isfinite(limits.velocity[i])
        has_torque |= math.isfinite(limits.torque[i])
        has_range |= math.isfinite(limits.lower[i]) or math.isfinite(limits.upper[i])
    q = q0.copy()
    qd = np.zeros(n)
    qdd = np.zeros(n)
    tau = np.zeros(n)
    xr, xdr, xddr, xdd_prev = np.empty(m), np.empty(m), np.empty(m), np.empty((max(N, 1), m))
    Tf, Aacc = task_timing(task)
    pk = window.p
    for c in range(metrics.shape[0]):
        metrics[c] = 0.0
    metrics[PREVIEW_MIN] = math.inf
    metrics[MARGIN] = math.inf
    kept = 0
    diverged = False
    for k in range(samples):
        speed2 = 0.0
        finite = True
        for i in range(n):
            speed2 += qd[i] * qd[i]
            if not (math.isfinite(q[i]) and math.isfinite(qd[i])):
                finite = False
        speed = math.sqrt(speed2)
        if not finite or speed > DIVERGENCE_SPEED:
            diverged = True
            break
        t = k * ts
        if preview:
            pk = window_at(window, k, pk, q, qd, t, Tf, Aacc, ts, arm, ws, ntok, task, samples, gains)
        T = pk * ts if preview else 0.0
        task_reference(task, k, t, T, pk if preview else 0, xr, xdr, xddr, xdd_prev)
        ok = control_step(q, qd, xr, xdr, xddr, xdd_prev, T, gains, arm, ws, qdd, tau, ntok)
        stage = enforce(limits, q, qd, ts, ws, bw, nz, mz, qdd, tau, ntok) if ok else FAILED
        good = ok and stage != FAILED
        for i in range(n):
            if not (math.isfinite(qdd[i]) and math.isfinite(tau[i])):
                good = False
        if not good:
            diverged = True
            break
        x = ws.x
        tau2 = 0.0
        work = 0.0
        for i in range(n):
            tau2 += tau[i] * tau[i]
            work += abs(tau[i] * qd[i])
            if abs(tau[i]) > metrics[N_SCALAR_METRICS + i]:
                metrics[N_SCALAR_METRICS + i] = abs(tau[i])
            # the limit metrics; an undefined limit (inf) gives a ratio 0 and a margin inf
            metrics[SPEED_RATIO] = max(metrics[SPEED_RATIO], abs(qd[i]) / limits.velocity[i])
            metrics[TORQUE_RATIO] = max(metrics[TORQUE_RATIO], abs(tau[i]) / limits.torque[i])
            margin = min(q[i] - limits.lower[i], limits.upper[i] - q[i])
            metrics[MARGIN] = min(metrics[MARGIN], margin)
        if stage >= RELAXED:
            metrics[RELAXED_STEPS] += 1
        tau_norm = math.sqrt(tau2)
        err2 = 0.0
        for i in range(npos):
            err2 += (xr[i] - x[i]) ** 2
        err = math.sqrt(err2)
        orient2 = 0.0
        for i in range(npos, m):  # a pose task's orientation error, from the control step
            orient2 += ws.err[i] * ws.err[i]
        orient = math.sqrt(orient2)
        metrics[ORIENT_ERR] = max(metrics[ORIENT_ERR], orient)
        metrics[PEAK_TAU] = max(metrics[PEAK_TAU], tau_norm)
        metrics[SUM_TAU2] += tau2 * ts
        metrics[SUM_TAU] += tau_norm * ts
        metrics[WORK] += work * ts
        metrics[PEAK_SPEED] = max(metrics[PEAK_SPEED], speed)
        metrics[FINAL_SPEED] = speed
        metrics[PEAK_ERR] = max(metrics[PEAK_ERR], err)
        pw = pk if preview else 0
        metrics[PREVIEW_SUM] += pw
        metrics[PREVIEW_MIN] = min(metrics[PREVIEW_MIN], pw)
        metrics[PREVIEW_MAX] = max(metrics[PREVIEW_MAX], pw)
        if record:
            logs.t[k] = t
            for i in range(n):
                logs.q[k, i] = q[i]
                logs.qd[k, i] = qd[i]
                logs.qdd[k, i] = qdd[i]
                logs.tau[k, i] = tau[i]
            for i in range(m):
                logs.x[k, i] = x[i]
                logs.xd[k, i] = xr[i]
            logs.stage[k] = stage
            if npos < m:
                logs.orient[k] = orient
        for i in range(n):
            q[i] += qd[i] * ts + 0.5 * qdd[i] * ts * ts
            qd[i] += qdd[i] * ts
        kept = k + 1
    metrics[DIVERGED] = 1.0 if diverged else 0.0
    metrics[SAMPLES] = kept
    nan = math.nan
    if kept == 0 or not has_speed:
        metrics[SPEED_RATIO] = nan
    if kept == 0 or not has_torque:
        metrics[TORQUE_RATIO] = nan
    if kept == 0 or not has_range:
        metrics[MARGIN] = nan
    if kept == 0 or npos == m:  # a position task has no orientation error
        metrics[ORIENT_ERR] = nan
    return kept


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract", "nsz"})
def start_kinematics(Q0, arm, X, JJ, ntok):
    """X[b] = f(Q0[b]) and JJ[b] = J(Q0[b]) for the B start configurations of a batch."""
    B, n = Q0.shape
    ws = make_workspace(arm, n, 0)
    still = np.zeros(n)
    for bi in range(B):
        terms(Q0[bi], still, arm, ws.M, ws.S, ws.g, ws.J, ws.h, ws.x, ws.scratch, ntok)
        X[bi] = ws.x
        JJ[bi] = ws.J


@njit(cache=True, parallel=True, error_model="numpy", fastmath={"arcp", "contract", "nsz"})
def batch(Q0, lines, samples, ts, gains, window, arm, limits, out, ntok):
    """Rollouts b = 0 … B−1 in parallel, one row of `out` (metrics) each; logs are not kept.

    `lines` and `gains` hold one value per rollout in each field (arrays of B), as do `samples`
    and `ts`; one window for all rollouts (`Fixed`, a `Window` policy or a `Lookahead`) whose `p`
    holds one value per rollout (B), each rollout with its own scratch; one `Limits` or `Bounds`
    record for all.
    """
    B, n = Q0.shape
    m = task_size(arm)
    empty = Logs(
        np.empty(0),
        np.empty((0, n)),
        np.empty((0, n)),
        np.empty((0, n)),
        np.empty((0, n)),
        np.empty((0, m)),
        np.empty((0, m)),
        np.empty(0, dtype=np.int64),
        np.empty(0),
    )
    # a literal `False` would compile a rollout of its own: the single runs' `record` is a bool
    record = Q0.shape[0] < 0
    for bi in prange(B):
        line = Line(lines.x0[bi], lines.u[bi], lines.L[bi], lines.A[bi])
        g = Gains(
            gains.weight[bi],
            gains.preview[bi],
            gains.d[bi],
            gains.wk[bi],
            gains.wk1[bi],
            gains.kp[bi],
            gains.kd[bi],
            gains.gobj[bi],
            gains.steps[bi],
            gains.wb[bi],
        )
        w = window_row(window, bi)
        rollout(Q0[bi], line, samples[bi], ts[bi], g, w, arm, limits, record, empty, out[bi], ntok)
