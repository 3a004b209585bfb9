# Numba infers these kernels' types from their arguments; annotations would not be checked.
# mypy: disable-error-code="no-untyped-def"
"""PTR, peak torque reduction, compiled: the step of `mintorque.schemes.ptr` on the kernels' workspace.

The unknown is the torque applied now, τ_k; it is chosen so that the next sample's MTNB torque is
least (SPEC, "PTR"). With q₁ = q + T_s q̇, v(τ) = q̇ + R (τ − n_k), R = T_s M⁻¹, K = J₁ M₁⁻¹,
P = W⁻¹Kᵀ(K W⁻¹ Kᵀ)⁻¹ (W = W_B = diag(wb)²) and y(τ) = P (ẍ₁ − h(q₁, v) + K (n(q₁, v) − τ_c)):

    min_τ  φ(τ) = ½ yᵀ W y + ½ ε (τ − τ_c)ᵀ W (τ − τ_c)
    s.t.   A τ = b:  T_s J₁ M⁻¹ τ = ẋ₁ + K_V e(q₁, x₁) − J₁ (q̇ − T_s M⁻¹ n_k),   −τmax ≤ τ ≤ τmax.

n(q₁, ·) − g(q₁) and h(q₁, ·) are quadratic forms of v, found once per sample by polarisation
(`_model`: 1 + n(n+1)/2 evaluations of the arm's terms at q₁), so that y(v) = y₀ + Σ_ij v_i v_j G_ij
exactly and φ, its gradient and its Hessian are algebra. Each iteration is a Newton step: the
bounded QP (`mintorque.fast.qp`) of φ's second-order model (its Hessian made positive definite
where it is not), from MTNB's torque at this sample, with a backtracking step on the exact change
of φ. Where no torque within the limits meets the constraint, the constraint is moved into the cost
(½ ρ ‖A τ − b‖², ρ fixed at the sample's first QP) and the step is relaxed. The same steps as the
reference, `mintorque.schemes.ptr`, whose docstring states each choice.

The limits record of a PTR rollout is `PTRLimits`: a type of its own (`mintorque.fast.kept`), so
that only a PTR rollout compiles this code.
"""

from __future__ import annotations

from collections import namedtuple

from numba.extending import overload

from mintorque.compiled import kernel
from mintorque.fast.chain import unpack as unpack_chain
from mintorque.fast.layout import Layout
from mintorque.fast.linalg import back_substitute, cholesky, forward_substitute
from mintorque.fast.planar import unpack as unpack_planar
from mintorque.fast.qp import QP_WORK, SOLVED, QPProblem, solve_qp
from mintorque.fast.reference import reference_at
from mintorque.fast.step import packed_step, task_error, task_size, terms, workspace_in
from mintorque.schemes.lq import SLACK_WEIGHT
from mintorque.schemes.ptr import (
    PTR_HALVINGS,
    PTR_ITERATIONS,
    PTR_REGULARISATION,
    PTR_SHIFTS,
    PTR_STEP_TOLERANCE,
)

#: the limits of a PTR rollout: the arm's (`mintorque.robots.limits.Limits`, measured; the torque
#: limits kept), the torque-range weights wb = s_min / s (W = diag(wb)²) and the gain K_V
PTRLimits = namedtuple("PTRLimits", ["lower", "upper", "velocity", "torque", "braking", "wb", "kv"])
#: the arrays of a PTR step, allocated once (n joints, m task rows)
PTR_WORK = Layout(
    "PTRWork",
    ("n", "m"),
    Minv=("n", "n"),  # M(q)⁻¹, R = T_s M⁻¹
    R=("n", "n"),
    nk=("n",),  # n(q, q̇)
    q1=("n",),  # q + T_s q̇
    x1=("m",),  # x_d, ẋ_d, ẍ_d at t_k+1
    xd1=("m",),
    xdd1=("m",),
    e1=("m",),  # e(q₁, x₁)
    M1=("n", "n"),  # M(q₁), J(q₁), K = J₁ M₁⁻¹, P (n × m), the Gram factor of K W⁻¹ Kᵀ, a factor
    J1=("m", "n"),
    K=("m", "n"),
    P=("n", "m"),
    G=("m", "m"),
    LG=("m", "m"),
    L1=("n", "n"),
    vp=("n",),  # a velocity the terms are evaluated at
    n0=("n",),  # n(q₁, 0), h(q₁, 0), n(q₁, e_i), h(q₁, e_i) (rows i)
    h0=("m",),
    ni=("n", "n"),
    hi=("n", "m"),
    bn=("n",),  # one pair's quadratic form of n and of h
    bh=("m",),
    y0=("n",),  # y(v) = y₀ + Σ_ij v_i v_j T_ij: T[i, j] the n-vector
    T=("n", "n", "n"),
    v=("n",),  # at the iterate: v, y, ∂y/∂v, D = ∂y/∂τ, the gradient, S = 2 Σ_l (W y)_l T^(l)
    y=("n",),
    Dv=("n", "n"),
    D=("n", "n"),
    grad=("n",),
    S=("n", "n"),
    SR=("n", "n"),
    s=("n",),  # a step, R s, Δy
    Rs=("n",),
    dy=("n",),
    tau=("n",),  # the iterate
    Q=("n", "n"),  # the QP: Q (the Hessian, made positive definite), r, A τ = b, C = I, the limits
    LQ=("n", "n"),
    r=("n",),
    A=("m", "n"),
    b=("m",),
    res=("m",),  # A τ − b at the iterate
    C=("n", "n"),
    lo=("n",),
    hi_=("n",),
    z=("n",),
    qp=QP_WORK.at("n", "m", "n"),
)
PTRWork = PTR_WORK.record
_allocate_ptr_work = PTR_WORK.allocate
# The step's kernels allocate nothing, and are compiled without the runtime's reference counting
# (`_nrt=False`, as the control step and the QP solver are): with it, a call counted references to
# the hundred arrays of the two workspaces it is given (the step took 32 µs instead of 18).

#: the stages (`mintorque.fast.bounds`): the constraint held, relaxed, no answer
QP, RELAXED, FAILED = 1, 2, -1
#: the QP's relative violation tolerance (`mintorque.fast.bounds.QP_TOL`)
QP_TOL = 1e-12


@kernel(internal=True, fastmath=False)
def ptr_workspace(n, m):
    """A `PTRWork` for an n-joint arm and an m-row task (C = I: the bounds are on τ itself)."""
    pw = _allocate_ptr_work(n, m)
    for i in range(n):
        pw.C[i, i] = 1.0
    return pw


@kernel(internal=True, fastmath=False, _nrt=False)
def _velocity_terms(pw, arm, ws, ntok, nout, hout):
    """n(q₁, v) and h(q₁, v) at v = pw.vp."""
    n = len(ntok)
    at = ws.ahead
    terms(pw.q1, pw.vp, arm, at, ws.scratch, ntok)
    for i in range(n):
        s = at.g[i]
        for c in range(n):
            s += at.S[i, c] * pw.vp[c]
        nout[i] = s
    for a in range(hout.shape[0]):
        hout[a] = at.h[a]


@kernel(internal=True, fastmath=False, _nrt=False)
def _through_P(pw, bn, bh, out, n, m):
    """out = P (−bh + K bn): what a quadratic form of n and h is in y."""
    for i in range(n):
        s = 0.0
        for a in range(m):
            w = -bh[a]
            for c in range(n):
                w += pw.K[a, c] * bn[c]
            s += pw.P[i, a] * w
        out[i] = s


@kernel(internal=True, fastmath=False, _nrt=False)
def _model(pw, arm, ws, ntok):
    """y(v) = y₀ + Σ_ij v_i v_j T_ij at q₁ by polarisation: B_ii = F(e_i) − F(0) and
    B_ij = (F(e_i + e_j) − F(e_i) − F(e_j) + F(0)) / 2 of F = n(q₁, ·), h(q₁, ·);
    T_ij = P (−Bh_ij + K Bn_ij), y₀ = P (ẍ₁ − h(q₁, 0) + K n(q₁, 0)) (τ_c = 0: symmetric limits)."""
    n, m = len(ntok), pw.x1.shape[0]
    for c in range(n):
        pw.vp[c] = 0.0
    _velocity_terms(pw, arm, ws, ntok, pw.n0, pw.h0)
    for i in range(n):
        pw.vp[i] = 1.0
        _velocity_terms(pw, arm, ws, ntok, pw.ni[i], pw.hi[i])
        pw.vp[i] = 0.0
    for a in range(m):  # y₀ = P (−bh + K bn) with bh = h₀ − ẍ₁, bn = n₀
        pw.bh[a] = pw.h0[a] - pw.xdd1[a]
    for c in range(n):
        pw.bn[c] = pw.n0[c]
    _through_P(pw, pw.bn, pw.bh, pw.y0, n, m)
    for i in range(n):
        for c in range(n):
            pw.bn[c] = pw.ni[i, c] - pw.n0[c]
        for a in range(m):
            pw.bh[a] = pw.hi[i, a] - pw.h0[a]
        _through_P(pw, pw.bn, pw.bh, pw.T[i, i], n, m)
        for j in range(i + 1, n):
            pw.vp[i], pw.vp[j] = 1.0, 1.0
            _velocity_terms(pw, arm, ws, ntok, pw.bn, pw.bh)
            pw.vp[i], pw.vp[j] = 0.0, 0.0
            for c in range(n):
                pw.bn[c] = 0.5 * (pw.bn[c] - pw.ni[i, c] - pw.ni[j, c] + pw.n0[c])
            for a in range(m):
                pw.bh[a] = 0.5 * (pw.bh[a] - pw.hi[i, a] - pw.hi[j, a] + pw.h0[a])
            _through_P(pw, pw.bn, pw.bh, pw.T[i, j], n, m)
            for c in range(n):
                pw.T[j, i, c] = pw.T[i, j, c]


@kernel(internal=True, fastmath=False, _nrt=False)
def _evaluate(pw, qd, n):
    """At the iterate pw.tau: v = q̇ + R (τ − n_k), y = y₀ + Σ_ij v_i v_j T_ij, ∂y/∂v (column j:
    2 Σ_i v_i T_ij) and D = ∂y/∂τ = (∂y/∂v) R."""
    for i in range(n):
        s = qd[i]
        for c in range(n):
            s += pw.R[i, c] * (pw.tau[c] - pw.nk[c])
        pw.v[i] = s
    for c in range(n):
        pw.y[c] = pw.y0[c]
    for j in range(n):
        for c in range(n):
            pw.Dv[c, j] = 0.0
    for i in range(n):
        for j in range(n):
            vv = pw.v[i] * pw.v[j]
            for c in range(n):
                pw.y[c] += vv * pw.T[i, j, c]
                pw.Dv[c, j] += 2.0 * pw.v[i] * pw.T[i, j, c]
    for c in range(n):
        for j in range(n):
            s = 0.0
            for i in range(n):
                s += pw.Dv[c, i] * pw.R[i, j]
            pw.D[c, j] = s


@kernel(internal=True, fastmath=False, _nrt=False)
def _merit_derivatives(pw, wb, rho, n, m):
    """The merit's gradient g = Dᵀ W y + ε W τ (+ ρ Aᵀ (A τ − b)) into pw.grad and its exact Hessian
    H = Dᵀ W D + Rᵀ S R + ε W (+ ρ AᵀA), S = 2 Σ_l (W y)_l T^(l), into pw.Q (pw.res = A τ − b)."""
    eps = PTR_REGULARISATION
    for i in range(n):
        for j in range(n):
            s = 0.0
            for c in range(n):
                s += wb[c] * wb[c] * pw.y[c] * pw.T[i, j, c]
            pw.S[i, j] = 2.0 * s
    for i in range(n):  # SR = S R
        for j in range(n):
            s = 0.0
            for c in range(n):
                s += pw.S[i, c] * pw.R[c, j]
            pw.SR[i, j] = s
    for a in range(n):
        w2 = wb[a] * wb[a]
        s = 0.0
        for i in range(n):
            s += pw.D[i, a] * wb[i] * wb[i] * pw.y[i]
        s += eps * w2 * pw.tau[a]
        if rho > 0.0:
            for e in range(m):
                s += rho * pw.A[e, a] * pw.res[e]
        pw.grad[a] = s
        for c in range(n):
            h = 0.0
            for i in range(n):
                h += pw.D[i, a] * wb[i] * wb[i] * pw.D[i, c] + pw.R[i, a] * pw.SR[i, c]
            if rho > 0.0:
                for e in range(m):
                    h += rho * pw.A[e, a] * pw.A[e, c]
            pw.Q[a, c] = h + (eps * w2 if a == c else 0.0)
    for a in range(n):  # the exact Hessian is symmetric up to rounding: make it so
        for c in range(a):
            h = 0.5 * (pw.Q[a, c] + pw.Q[c, a])
            pw.Q[a, c], pw.Q[c, a] = h, h


@kernel(internal=True, fastmath=False, _nrt=False)
def _newton_qp(pw, wb, rho, n, m):
    """The Newton QP at the iterate: H = Dᵀ W D + Rᵀ S R + ε W (+ ρ AᵀA), S = 2 Σ_l (W y)_l T^(l),
    the exact Hessian of the merit, and g = Dᵀ W y + ε W τ (+ ρ Aᵀ (A τ − b)); unrelaxed, Q = H + σ AᵀA
    (σ = 10 n max(max|H|, ε max w) / max|A|²: curvature along the task's rows, the same minimiser on
    A τ = b), r = g − H τ − σ Aᵀ b; Q then shifted by 10^j ε W until positive definite. False when no
    shift makes it so."""
    eps = PTR_REGULARISATION
    for e in range(m):
        s = -pw.b[e]
        for c in range(n):
            s += pw.A[e, c] * pw.tau[c]
        pw.res[e] = s
    _merit_derivatives(pw, wb, rho, n, m)
    sigma = 0.0
    if rho == 0.0:  # curvature along the task's rows, which changes nothing on A τ = b
        big, wmax, amax = 0.0, 0.0, 0.0
        for a in range(n):
            wmax = max(wmax, wb[a] * wb[a])
            for c in range(n):
                big = max(big, abs(pw.Q[a, c]))
        for e in range(m):
            for c in range(n):
                amax = max(amax, abs(pw.A[e, c]))
        sigma = 10.0 * n * max(big, eps * wmax) / max(amax, 2.2250738585072014e-308) ** 2
        for a in range(n):
            for c in range(n):
                s = 0.0
                for e in range(m):
                    s += pw.A[e, a] * pw.A[e, c]
                pw.Q[a, c] += sigma * s
    shift = 0.0
    for j in range(PTR_SHIFTS + 1):
        if cholesky(pw.Q, pw.LQ, n):
            break
        if j == PTR_SHIFTS:
            return False
        new = eps * 10.0 ** (j + 1)
        for a in range(n):
            pw.Q[a, a] += (new - shift) * wb[a] * wb[a]
        shift = new
    for a in range(n):  # r = g − Q τ_i + σ Aᵀ (A τ_i − b): the model's linear term, in τ
        s = pw.grad[a]
        for c in range(n):
            s -= pw.Q[a, c] * pw.tau[c]
        if sigma > 0.0:
            for e in range(m):
                s += sigma * pw.A[e, a] * pw.res[e]
        pw.r[a] = s
    return True


@kernel(internal=True, fastmath=False, _nrt=False)
def _change(pw, alpha, wb, rho, n, m):
    """φ(τ + α s) − φ(τ) (the merit's, relaxed or not) along s = pw.s at the iterate, exactly:
    Δy = D s' + Σ_ij (R s')_i (R s')_j T_ij, s' = α s, Δφ = Δyᵀ W (y + Δy / 2) + ε s'ᵀ W (τ + s' / 2)
    (+ ρ (A s')ᵀ (A τ − b + A s' / 2))."""
    for i in range(n):
        s = 0.0
        for c in range(n):
            s += pw.R[i, c] * pw.s[c]
        pw.Rs[i] = alpha * s
    for c in range(n):
        s = 0.0
        for j in range(n):
            s += pw.D[c, j] * pw.s[j]
        pw.dy[c] = alpha * s
    for i in range(n):
        for j in range(n):
            rr = pw.Rs[i] * pw.Rs[j]
            for c in range(n):
                pw.dy[c] += rr * pw.T[i, j, c]
    change = 0.0
    for c in range(n):
        w2 = wb[c] * wb[c]
        step = alpha * pw.s[c]
        change += w2 * pw.dy[c] * (pw.y[c] + 0.5 * pw.dy[c])
        change += PTR_REGULARISATION * w2 * step * (pw.tau[c] + 0.5 * step)
    if rho > 0.0:  # pw.res = A τ − b at this iterate (`_newton_qp`)
        for e in range(m):
            As = 0.0
            for c in range(n):
                As += pw.A[e, c] * alpha * pw.s[c]
            change += rho * As * (pw.res[e] + 0.5 * As)
    return change


@kernel(internal=True, fastmath=False, _nrt=False)
def _projector(pw, wb, n, m):
    """K = J₁ M₁⁻¹ and P = W⁻¹ Kᵀ (K W⁻¹ Kᵀ)⁻¹ from pw.M1, pw.J1 (W = diag(wb)²; pw.L1, pw.G, pw.LG
    and pw.A as scratch). False if M₁ or K W⁻¹ Kᵀ is singular."""
    # K = J₁ M₁⁻¹: Kᵀ = M₁⁻¹ J₁ᵀ, column by column (K's rows)
    if not cholesky(pw.M1, pw.L1, n):
        return False
    for i in range(n):
        for a in range(m):
            pw.P[i, a] = pw.J1[a, i]
    forward_substitute(pw.L1, n, pw.P, 0, m)
    back_substitute(pw.L1, n, pw.P, 0, m)
    for a in range(m):
        for c in range(n):
            pw.K[a, c] = pw.P[c, a]
    # P = W⁻¹ Kᵀ G⁻¹, G = K W⁻¹ Kᵀ (m × m): Pᵀ = G⁻¹ K W⁻¹
    for a in range(m):
        for e in range(m):
            s = 0.0
            for c in range(n):
                s += pw.K[a, c] * pw.K[e, c] / (wb[c] * wb[c])
            pw.G[a, e] = s
    if not cholesky(pw.G, pw.LG, m):
        return False
    for a in range(m):
        for c in range(n):
            pw.A[a, c] = pw.K[a, c] / (wb[c] * wb[c])  # scratch: K W⁻¹, then G⁻¹ K W⁻¹ = Pᵀ
    for c in range(n):  # each column of K W⁻¹ through G⁻¹ (A holds Pᵀ row by row)
        for a in range(m):
            s = pw.A[a, c]
            for e in range(a):
                s -= pw.LG[a, e] * pw.A[e, c]
            pw.A[a, c] = s * pw.LG[a, a]
        for a in range(m - 1, -1, -1):
            s = pw.A[a, c]
            for e in range(a + 1, m):
                s -= pw.LG[e, a] * pw.A[e, c]
            pw.A[a, c] = s * pw.LG[a, a]
    for i in range(n):
        for a in range(m):
            pw.P[i, a] = pw.A[a, i]
    return True


@kernel(internal=True, fastmath=False, _nrt=False)
def _setup(limits, q, qd, ts, ws, pw, arm, ntok):
    """The sample's fixed quantities: M⁻¹, n_k, q₁, M₁, J₁, e₁, K, P, and the constraint A τ = b
    with its bounds, for the reference at t_k+1 in pw (x1, xd1, xdd1). False if a factor fails
    (M, M₁ or K W⁻¹ Kᵀ singular)."""
    n, m = len(ntok), task_size(arm)
    M, S, g = ws.now.M, ws.now.S, ws.now.g
    for i in range(n):
        s = g[i]
        for c in range(n):
            s += S[i, c] * qd[c]
        pw.nk[i] = s
    # M⁻¹ from M = L Lᵀ: the columns of L⁻ᵀ L⁻¹ I
    if not cholesky(M, pw.L1, n):
        return False
    for i in range(n):
        for c in range(n):
            pw.Minv[i, c] = 1.0 if i == c else 0.0
    forward_substitute(pw.L1, n, pw.Minv, 0, n)
    back_substitute(pw.L1, n, pw.Minv, 0, n)
    for i in range(n):
        for c in range(n):
            pw.R[i, c] = ts * pw.Minv[i, c]
    for i in range(n):
        pw.q1[i] = q[i] + ts * qd[i]
    at = ws.ahead
    terms(pw.q1, qd, arm, at, ws.scratch, ntok)  # M₁, J₁ and f(q₁) do not depend on the velocity
    task_error(arm, pw.x1, at.x, pw.e1, ws.scratch)
    for i in range(n):
        for c in range(n):
            pw.M1[i, c] = at.M[i, c]
    for a in range(m):
        for c in range(n):
            pw.J1[a, c] = at.J[a, c]
    if not _projector(pw, limits.wb, n, m):
        return False
    # A = T_s J₁ M⁻¹, b = ẋ₁ + K_V e₁ − J₁ (q̇ − T_s M⁻¹ n_k)
    for a in range(m):
        for c in range(n):
            s = 0.0
            for j in range(n):
                s += pw.J1[a, j] * pw.Minv[j, c]
            pw.A[a, c] = ts * s
    for i in range(n):
        s = 0.0
        for c in range(n):
            s += pw.Minv[i, c] * pw.nk[c]
        pw.v[i] = qd[i] - ts * s  # scratch: q̇ − T_s M⁻¹ n_k
    for a in range(m):
        s = pw.xd1[a] + limits.kv * pw.e1[a]
        for c in range(n):
            s -= pw.J1[a, c] * pw.v[c]
        pw.b[a] = s
    for i in range(n):
        pw.lo[i], pw.hi_[i] = -limits.torque[i], limits.torque[i]
    return True


@kernel(inline="always")
def ptr_step(limits, q, qd, ts, ws, pw, task, k, arm, ntok):
    """The PTR step at sample k of `task` (`ptr_answer` for its reference at t_k+1)."""
    reference_at(task, k + 1, pw.x1, pw.xd1, pw.xdd1)
    return ptr_answer(limits, q, qd, ts, ws, pw, arm, ntok)


@kernel(internal=True, fastmath=False, _nrt=False)
def ptr_answer(limits, q, qd, ts, ws, pw, arm, ntok):
    """The PTR step: ws holds the terms at q_k and MTNB's answer (the guess), pw the reference at
    t_k+1 (x1, xd1, xdd1). Returns the stage (`QP`, `RELAXED`, `FAILED`), q̈ and τ of the workspace
    replaced by PTR's answer."""
    n, m = len(ntok), task_size(arm)
    wb = limits.wb
    if not _setup(limits, q, qd, ts, ws, pw, arm, ntok):
        return FAILED
    _model(pw, arm, ws, ntok)
    for i in range(n):
        pw.tau[i] = ws.tau[i]
    rho, stage = 0.0, QP
    max_iter = 10 * (2 * n + m)
    problem = QPProblem(pw.Q, pw.r, pw.A, pw.b, pw.C, pw.lo, pw.hi_)
    for it in range(PTR_ITERATIONS):
        _evaluate(pw, qd, n)
        if not _newton_qp(pw, wb, rho, n, m):
            return FAILED
        status = solve_qp(problem, n, 0 if rho > 0.0 else m, n, pw.qp, pw.z, QP_TOL, max_iter)
        if status != SOLVED and it == 0 and rho == 0.0:  # no torque within the limits meets the task
            scale, size = 1.0, 0.0
            for a in range(n):
                for c in range(n):
                    scale = max(scale, abs(pw.Q[a, c]))
            for e in range(m):
                for c in range(n):
                    size = max(size, abs(pw.A[e, c]))
            rho = SLACK_WEIGHT * scale / max(size, 1e-300) ** 2
            stage = RELAXED
            if not _newton_qp(pw, wb, rho, n, m):
                return FAILED
            status = solve_qp(problem, n, 0, n, pw.qp, pw.z, QP_TOL, max_iter)
        if status != SOLVED:
            return FAILED
        change, size = 0.0, 0.0
        for i in range(n):
            pw.s[i] = pw.z[i] - pw.tau[i]
            change = max(change, abs(pw.s[i]))
            size = max(size, abs(pw.z[i]))
        if it == 0 or change <= PTR_STEP_TOLERANCE * (1.0 + size):
            # from the guess (which need not be within the limits), or a step below the tolerance
            for i in range(n):
                pw.tau[i] = pw.z[i]
            if it == 0:
                continue
            break
        alpha = 1.0
        for _ in range(PTR_HALVINGS + 1):
            if _change(pw, alpha, wb, rho, n, m) <= 0.0:
                break
            alpha *= 0.5
        else:
            break  # no decrease: τ_i is the answer
        size = 0.0
        for i in range(n):
            pw.tau[i] += alpha * pw.s[i]
            size = max(size, abs(pw.tau[i]))
        if alpha * change <= PTR_STEP_TOLERANCE * (1.0 + size):
            break
    for i in range(n):  # within the limits (a move of rounding size)
        ws.tau[i] = min(max(pw.tau[i], pw.lo[i]), pw.hi_[i])
    for i in range(n):
        s = 0.0
        for c in range(n):
            s += pw.Minv[i, c] * (ws.tau[c] - pw.nk[c])
        ws.qdd[i] = s
    return stage


def unpack_arm(arrays, n):
    """The arm record packed in `arrays`: (floats,) of a planar arm (`planar.pack`), (floats, ints)
    of a chain (`chain.pack`)."""
    raise NotImplementedError("compiled only")


@overload(unpack_arm, inline="always")
def _unpack_arm(arrays, n):
    count = getattr(arrays, "count", None)
    if count == 1:
        return lambda arrays, n: unpack_planar(arrays[0], n)
    if count == 2:
        return lambda arrays, n: unpack_chain(arrays[0], arrays[1], n)
    return None


@kernel
def new_ptr_workspace(n, m):
    """A `PTRWork` for a call from Python (`CompiledStep`)."""
    return ptr_workspace(n, m)


@kernel
def packed_ptr_step(q, qd, refs, ahead, gains, arm_arrays, buf, limits, pw, ntok):
    """PTR's step called from Python (`CompiledStep`): MTNB's closed-form step, its guess, at
    refs = (x_d, ẋ_d, ẍ_d, the previewed ẍ_d) of t_k, then `ptr_answer` for ahead = (x_d, ẋ_d, ẍ_d
    at t_k+1, T_s); the arm packed in `arm_arrays` (`unpack_arm`), the gains (`GAINS.pack`) and the
    workspace in `buf` (`workspace_in`). Returns the stage."""
    n = len(ntok)
    arm = unpack_arm(arm_arrays, n)
    if not packed_step(q, qd, refs, 0.0, gains, arm, buf, ntok):  # MTNB previews nothing: N = 0
        return FAILED
    ws = workspace_in(buf, arm, n, 0)
    x1, xd1, xdd1, ts = ahead
    pw.x1[:] = x1
    pw.xd1[:] = xd1
    pw.xdd1[:] = xdd1
    return ptr_answer(limits, q, qd, ts, ws, pw, arm, ntok)
