# Numba infers these kernels' types from their arguments; annotations would not be checked.
# mypy: disable-error-code="no-untyped-def"
"""A small dense strictly convex QP solver (Numba): the dual active-set method of Goldfarb and Idnani.

    minimise   ½ zᵀ Q z + rᵀ z
    subject to A z = b                   (me rows)
               lo ≤ C z ≤ hi             (mi two-sided rows, ±inf sides allowed, lo_i = hi_i allowed)

with Q symmetric positive definite. D. Goldfarb and A. Idnani, "A numerically stable dual method
for solving strictly convex quadratic programs", Mathematical Programming 27 (1983) 1–33.

Constraints. Each two-sided row is two one-sided constraints nᵀz ≥ β: (n, β) = (c_i, lo_i) and
(−c_i, −hi_i); an infinite side is never violated. The active set 𝒜 (N its normals as columns,
u ≥ 0 their multipliers) always holds the equality rows, whose multipliers are free in sign and
which are never dropped. The iterate is always the minimiser of the objective with the active
constraints held as equalities, i.e. Q z + r = N u, with u ≥ 0 on the inequalities: dual
feasible. The method moves from such a point to the next, each time raising the dual objective,
until it is also primal feasible, which is then the solution.

Linear algebra (G-I §4). Q = L Lᵀ (Cholesky of (Q + Qᵀ)/2, once per solve) and a QR factorisation
L⁻¹N = 𝒬 [R; 0] are kept as J = L⁻ᵀ𝒬 = [J₁ J₂] (J₁: the first q = |𝒜| columns) and the upper
triangular R (q × q), so that Jᵀ N = [R; 0] and J Jᵀ = Q⁻¹. For a normal n⁺, d = Jᵀ n⁺ = (d₁, d₂)
gives

    primal direction   s = H n⁺ = J₂ d₂            (H = Q⁻¹ − Q⁻¹N (NᵀQ⁻¹N)⁻¹ NᵀQ⁻¹, the reduced inverse)
    dual direction     ρ = N* n⁺ = R⁻¹ d₁          (N* = (NᵀQ⁻¹N)⁻¹ NᵀQ⁻¹)

with Q s = n⁺ − N ρ and sᵀn⁺ = ‖d₂‖²: a unit step along s raises n⁺ᵀz by ‖d₂‖², and keeps the
active constraints as they are if their multipliers move by −ρ. Adding n⁺ to 𝒜: a Householder
reflection of J₂'s columns turns d₂ into (ρ_q, 0, …, 0) with |ρ_q| = ‖d₂‖, and (d₁, ρ_q) becomes
R's last column. Dropping the k-th active constraint: its column leaves R, and Givens rotations of
rows (k, k+1), (k+1, k+2), … (the same ones of J's columns) make the Hessenberg rest triangular
again. Both cost O(nz²); nothing is re-factorised.

Start. J = L⁻ᵀ; the equality rows are added one by one as above. Their minimiser follows from the
factorisation: with z = J y, the KKT conditions Q z + r = N u, Nᵀz = b read y + Jᵀr = [R; 0] u,
Rᵀy₁ = b, so y₁ = R⁻ᵀ b, y₂ = −(Jᵀr)₂ and u = R⁻¹ (y₁ + (Jᵀr)₁): the closed form
z = Q⁻¹(Aᵀλ − r), (A Q⁻¹ Aᵀ) λ = b + A Q⁻¹ r, with no inequality active (the caller's
unconstrained solution).

Iteration.
1. Choose the most violated one-sided constraint p outside 𝒜: the largest distance
   (β_p − n_pᵀz)/‖n_p‖ among those with β_p − n_pᵀz > tol (|β_p| + ‖n_p‖ ζ) (ζ below). None:
   solved. Otherwise u⁺ = 0 (p's multiplier).
2. Compute s and ρ for n⁺ = n_p. Partial (dual) step: t₁ = min u_j / ρ_j over the active
   inequalities with ρ_j > 0 (attained at j = k), ∞ if there is none. Full (primal) step:
   t₂ = −(n_pᵀz − β_p) / sᵀn_p, ∞ if s = 0 (n_p depends on the active normals).
   - t₁ = t₂ = ∞: no step satisfies p without violating 𝒜's constraints: the QP is infeasible.
   - s = 0, t₁ < ∞: a step in the dual space only, u ← u − t₁ ρ, u⁺ ← u⁺ + t₁; drop k; repeat 2.
   - t₂ ≤ t₁: full step, z ← z + t₂ s, u ← u − t₂ ρ, u⁺ ← u⁺ + t₂; add p with u⁺; go to 1.
   - t₁ < t₂: partial step, z ← z + t₁ s, u ← u − t₁ ρ, u⁺ ← u⁺ + t₁; u_k reached 0: drop k;
     repeat 2 (p is still violated).
   Every pass of step 2 counts as an iteration; a solve stops with FAILED when it would need more
   than max_iter (a guard against cycling on degenerate problems; 10 (nz + mi) is ample).

Tolerances. tol is relative: a one-sided constraint is violated when β − nᵀz exceeds
tol (|β| + ‖n‖ ζ), with ζ = max(‖z‖, ‖Σ_j |g_j| |J_j|‖) and g the coefficients of the starting
point's pieces J₁y₁ and J Jᵀr — the size of the terms whose rounding error z carries (it stays
meaningful when they cancel to z ≈ 0). 1e-12 (TOL) is about 10⁴ rounding errors of nᵀz. Active
constraints hold to rounding error and are not tested again, so tol = 0 works too (but for
dependent equality rows, which must hold to tol). "s = 0" means ‖d₂‖ ≤ DEPENDENT ‖d‖: L⁻¹n⁺ lies
within an angle of 1e-10 of the span of L⁻¹N, above the rounding error of d (about nz ε cond(L))
for cond(Q) up to ~1e8; in that case only the ρ_j with ρ_j ‖L⁻¹n_j‖ > DEPENDENT ‖d‖ count in t₁
(the others are rounding error), so that an exactly dependent, violated constraint (the other
side of an active row with lo > hi, a violated zero row) is found infeasible. An equality row that
depends on the earlier ones is left out of 𝒜: the problem is infeasible if it does not hold to tol
at the minimiser of the others. So A need not have full row rank; FAILED means Q is not positive
definite, the iteration limit, or a non-finite z.

The solution's multipliers are left in the workspace: Q z + r − Aᵀλ − Cᵀμ = 0 with λ = work.lam,
μ = work.mu (μ_i ≥ 0 at the lower side, ≤ 0 at the upper side, 0 when inactive).
"""

from __future__ import annotations

import math
from collections import namedtuple

from mintorque.compiled import kernel
from mintorque.fast.layout import Layout

SOLVED, INFEASIBLE, FAILED = 0, 1, 2
#: the callers' violation tolerance (relative, see the module docstring)
TOL = 1e-12
#: a normal n⁺ depends on the active ones when ‖d₂‖ ≤ DEPENDENT ‖L⁻¹n⁺‖
DEPENDENT = 1e-10
#: the entries of QPWork.info: active inequality constraints, active equality rows, iterations
N_ACTIVE, N_EQUALITIES, ITERATIONS = 0, 1, 2

#: the scratch of one problem size, made once by `qp_workspace`; the multipliers and counts of the
#: last solve are read from lam, mu and info (the rest is internal):
#:   L, w           the Cholesky factor of Q (lower triangle), a scratch vector
#:   Jt (nz × nz)   J stored by columns (row j is J's j-th column)
#:   R (nz × nz)    the triangular factor of the active normals, leading q × q block
#:   d, step, dual  Jᵀn⁺, the primal direction s and the dual direction ρ
#:   u, normal      the active multipliers by position, the normal n⁺ of the added constraint
#:   wnorm, active  ‖L⁻¹n_j‖ and the identity of each active constraint (−1 − i: equality row i,
#:                  2i / 2i + 1: lower / upper side of row i)
#:   isactive       one flag for each one-sided constraint (2 mi)
#:   cnorm          ‖c_i‖
#:   lam, mu        the multipliers of the equality rows and of the two-sided rows
#:   info           N_ACTIVE, N_EQUALITIES, ITERATIONS of the last solve
QP_WORK = Layout(
    "QPWork",
    ("nz", "me", "mi"),
    L=("nz", "nz"),
    w=("nz",),
    Jt=("nz", "nz"),
    R=("nz", "nz"),
    d=("nz",),
    step=("nz",),
    dual=("nz",),
    u=("nz",),
    normal=("nz",),
    wnorm=("nz",),
    active=(("nz",), "int64"),
    isactive=(("2 * mi",), "bool_"),
    cnorm=("mi",),
    lam=("me",),
    mu=("mi",),
    info=((3,), "int64"),
)
QPWork = QP_WORK.record
#: the scratch of problems with nz ≤ nz_max variables, me ≤ me_max equality rows and mi ≤ mi_max
#: two-sided rows, a kernel (the only allocation: `solve_qp` allocates nothing)
qp_workspace = QP_WORK.allocate

#: a QP: ½ zᵀ Q z + rᵀ z subject to A z = b and lo ≤ C z ≤ hi (the leading blocks of these arrays)
QPProblem = namedtuple("QPProblem", ["Q", "r", "A", "b", "C", "lo", "hi"])

#: the package's kernel options; solve_qp is compiled without the runtime's reference counting
#: (`_nrt=False`, the option Numba gives its own allocation-free helpers): it cannot allocate, and
#: takes its two dozen arrays without counting references to them, which cost about 0.5 µs a call (a
#: third of a solve on 14 variables, most of one on 3). The steps of the method that read the
#: problem and the workspace records are inlined into it; the small array helpers (the factor and
#: its updates) are compiled once and called: as fast (4.1 µs a solve on 14 variables either way)
#: and 5 s less to compile, Numba's inlining of the same helper into each caller costing more than
#: typing it
INLINE: dict = {"inline": "always"}
NO_NRT: dict = {"_nrt": False}


@kernel(internal=True)
def _cholesky(Q, nz, L):
    """L Lᵀ = (Q + Qᵀ)/2 on the leading nz × nz block, L lower triangular (two rows at a time);
    False when not positive definite."""
    for j in range(nz):
        Lj = L[j]
        s = Q[j, j]
        for k in range(j):
            s -= Lj[k] * Lj[k]
        if not s > 0.0:  # also NaN
            return False
        ljj = math.sqrt(s)
        Lj[j] = ljj
        inv = 1.0 / ljj
        i = j + 1
        while i + 1 < nz:
            La, Lb = L[i], L[i + 1]
            s0 = 0.5 * (Q[i, j] + Q[j, i])
            s1 = 0.5 * (Q[i + 1, j] + Q[j, i + 1])
            for k in range(j):
                x = Lj[k]
                s0 -= La[k] * x
                s1 -= Lb[k] * x
            La[j] = s0 * inv
            Lb[j] = s1 * inv
            i += 2
        if i < nz:
            La = L[i]
            s0 = 0.5 * (Q[i, j] + Q[j, i])
            for k in range(j):
                s0 -= La[k] * Lj[k]
            La[j] = s0 * inv
    return True


@kernel(internal=True)
def _inverse(L, nz, Jt):
    """Jt = L⁻¹ (lower triangular, by rows from L Jt = I), i.e. J = L⁻ᵀ stored by columns."""
    for i in range(nz):
        Ji, Li = Jt[i], L[i]
        for j in range(nz):
            Ji[j] = 0.0
        Ji[i] = 1.0
        for k in range(i):
            f, Jk = Li[k], Jt[k]
            for j in range(k + 1):
                Ji[j] -= f * Jk[j]
        inv = 1.0 / Li[i]
        for j in range(i + 1):
            Ji[j] *= inv


@kernel(internal=True)
def _transpose_times(Jt, v, nz, out):
    """out = Jᵀ v (Jt holds J's columns as rows)."""
    for j in range(nz):
        Jj = Jt[j]
        s = 0.0
        for i in range(nz):
            s += Jj[i] * v[i]
        out[j] = s


@kernel(internal=True)
def _project(Jt, nv, nz, q, d):
    """d = Jᵀn⁺; returns ‖d‖² and ‖d₂‖² (d₂ = d[q:])."""
    _transpose_times(Jt, nv, nz, d)
    dd = 0.0
    d2 = 0.0
    for j in range(nz):
        dd += d[j] * d[j]
        if j >= q:
            d2 += d[j] * d[j]
    return dd, d2


@kernel(internal=True)
def _directions(Jt, R, nv, nz, q, d, step, dual):
    """d = Jᵀn⁺, the primal direction step = J₂ d₂, the dual direction dual = R⁻¹ d₁; returns
    ‖d‖² and ‖d₂‖²."""
    dd, d2 = _project(Jt, nv, nz, q, d)
    for i in range(nz):
        step[i] = 0.0
    for j in range(q, nz):
        f, Jj = d[j], Jt[j]
        for i in range(nz):
            step[i] += f * Jj[i]
    for i in range(q - 1, -1, -1):
        Ri = R[i]
        s = d[i]
        for k in range(i + 1, q):
            s -= Ri[k] * dual[k]
        dual[i] = s / Ri[i]
    return dd, d2


@kernel(internal=True)
def _add(Jt, R, d, nz, q, d2, w):
    """Append the constraint of d = Jᵀn⁺ (‖d₂‖² = d2 > 0) as the (q+1)-th active one: the
    Householder reflection H = I − τ v vᵀ with H d₂ = (ρ, 0, …, 0), applied to J₂ (w: scratch)."""
    sigma = math.sqrt(d2)
    dq = d[q]
    rho = -sigma if dq >= 0.0 else sigma
    if q + 1 < nz:
        d[q] = dq - rho  # v = d₂ − ρ e₁, vᵀv = 2σ(σ + |d_q|)
        tau = 1.0 / (sigma * (sigma + abs(dq)))
        for i in range(nz):
            w[i] = 0.0
        for a in range(q, nz):  # w = J₂ v
            f, Ja = d[a], Jt[a]
            for i in range(nz):
                w[i] += f * Ja[i]
        for a in range(q, nz):  # J₂ ← J₂ − τ (J₂ v) vᵀ
            f, Ja = tau * d[a], Jt[a]
            for i in range(nz):
                Ja[i] -= f * w[i]
    else:
        rho = dq
    for i in range(q):
        R[i, q] = d[i]
    R[q, q] = rho


@kernel(internal=True)
def _drop(Jt, R, nz, q, k, u, active, wnorm, isactive):
    """Remove the k-th of the q active constraints: R's column k out, Givens rotations of rows
    j, j + 1 (and of J's columns j, j + 1) bring the Hessenberg rest back to triangular form."""
    if active[k] >= 0:
        isactive[active[k]] = False
    for j in range(k, q - 1):
        for i in range(j + 2):
            R[i, j] = R[i, j + 1]
        u[j] = u[j + 1]
        active[j] = active[j + 1]
        wnorm[j] = wnorm[j + 1]
    for j in range(k, q - 1):
        Ra, Rb = R[j], R[j + 1]
        b = Rb[j]
        if b == 0.0:
            continue
        a = Ra[j]
        h = math.sqrt(a * a + b * b)
        c, s = a / h, b / h
        Ra[j] = h
        Rb[j] = 0.0
        for m in range(j + 1, q - 1):
            x, y = Ra[m], Rb[m]
            Ra[m] = c * x + s * y
            Rb[m] = c * y - s * x
        Ja, Jb = Jt[j], Jt[j + 1]
        for i in range(nz):
            x, y = Ja[i], Jb[i]
            Ja[i] = c * x + s * y
            Jb[i] = c * y - s * x


@kernel(**INLINE)
def _finish(work, me, mi, q, qe, iterations, status):
    """The multipliers λ, μ and the counts of the last solve into the workspace."""
    for i in range(me):
        work.lam[i] = 0.0
    for i in range(mi):
        work.mu[i] = 0.0
    for j in range(q):
        c = work.active[j]
        if c < 0:
            work.lam[-1 - c] = work.u[j]
        elif c & 1 == 0:
            work.mu[c >> 1] += work.u[j]
        else:
            work.mu[c >> 1] -= work.u[j]
    work.info[N_ACTIVE] = q - qe
    work.info[N_EQUALITIES] = qe
    work.info[ITERATIONS] = iterations
    return status


@kernel(**INLINE)
def _equality_start(problem, nz, me, work, z, tol):
    """The start of a solve (G-I §4): Q = L Lᵀ, J = L⁻ᵀ, the equality rows added one by one (those
    that depend on earlier ones skipped) and their minimiser z = J y, y₁ = R⁻ᵀ b, y₂ = −(Jᵀr)₂,
    with u = R⁻¹ (y₁ + (Jᵀr)₁). Returns (status, q, qe, zscale): status −1 to go on (else FAILED
    or INFEASIBLE), the active rows q = qe and the scale of the terms that cancel in z."""
    Q, r, A, b = problem.Q, problem.r, problem.A, problem.b
    L, Jt, R = work.L, work.Jt, work.R
    w, d, step, dual, u = work.w, work.d, work.step, work.dual, work.u
    wnorm, active = work.wnorm, work.active
    if not _cholesky(Q, nz, L):
        return FAILED, 0, 0, 0.0
    _inverse(L, nz, Jt)

    # the equality rows into the factorisation (those that depend on earlier ones are skipped)
    q = 0
    for e in range(me):
        dd, d2 = _project(Jt, A[e], nz, q, d)
        if d2 > DEPENDENT * DEPENDENT * dd:
            _add(Jt, R, d, nz, q, d2, w)
            active[q] = -1 - e
            wnorm[q] = math.sqrt(dd)
            q += 1
    qe = q
    # their minimiser: z = J y with y₁ = R⁻ᵀ b, y₂ = −(Jᵀr)₂, and u = R⁻¹ (y₁ + (Jᵀr)₁)
    _transpose_times(Jt, r, nz, w)
    for i in range(q):
        s = b[-1 - active[i]]
        for k in range(i):
            s -= R[k, i] * dual[k]
        dual[i] = s / R[i, i]
    for i in range(q - 1, -1, -1):
        s = dual[i] + w[i]
        for k in range(i + 1, q):
            s -= R[i, k] * u[k]
        u[i] = s / R[i, i]
    for i in range(nz):
        z[i] = 0.0
        step[i] = 0.0
    for j in range(nz):
        f = dual[j] if j < q else -w[j]
        g = abs(dual[j]) + abs(w[j]) if j < q else abs(w[j])
        Jj = Jt[j]
        for i in range(nz):
            z[i] += f * Jj[i]
            step[i] += g * abs(Jj[i])
    zz = 0.0
    for i in range(nz):
        zz += step[i] * step[i]
    # the size of the terms that cancel in z (also in −Q⁻¹r = −J Jᵀr): its rounding error's scale
    zscale = math.sqrt(zz)
    zn = zscale
    if qe < me:  # the skipped rows must hold
        for e in range(me):
            s = -b[e]
            nn = 0.0
            for i in range(nz):
                s += A[e, i] * z[i]
                nn += A[e, i] * A[e, i]
            if abs(s) > tol * (abs(b[e]) + math.sqrt(nn) * zn):
                return INFEASIBLE, q, qe, zscale

    return -1, q, qe, zscale


@kernel(**INLINE)
def _most_violated(problem, nz, mi, work, z, tol, zn):
    """Step 1: the one-sided constraint outside the active set of largest distance
    (β_p − n_pᵀz)/‖n_p‖ among those violated beyond tol (|β_p| + ‖n_p‖ ζ), ζ = zn; −1 if none
    (2i: the lower side of row i, 2i + 1: its upper side)."""
    C, lo, hi = problem.C, problem.lo, problem.hi
    isactive, cnorm = work.isactive, work.cnorm
    p = -1
    best = -1.0
    for i in range(mi):
        lo_i, hi_i = lo[i], hi[i]
        lower = lo_i > -math.inf and not isactive[2 * i]
        upper = hi_i < math.inf and not isactive[2 * i + 1]
        if not (lower or upper):
            continue
        Ci = C[i]
        cz = 0.0
        for k in range(nz):
            cz += Ci[k] * z[k]
        cn = cnorm[i]
        if lower:
            v = lo_i - cz
            if v > tol * (abs(lo_i) + cn * zn):
                score = v / cn if cn > 0.0 else math.inf
                if score > best:
                    best, p = score, 2 * i
        if upper:
            v = cz - hi_i
            if v > tol * (abs(hi_i) + cn * zn):
                score = v / cn if cn > 0.0 else math.inf
                if score > best:
                    best, p = score, 2 * i + 1
    return p


@kernel(**INLINE)
def _towards(problem, p, nz, q, qe, work, z, iterations, max_iter):
    """Step 2 for the violated constraint p: partial and full steps until it is active. Returns
    (status, q, iterations): status −1 when p was added, else INFEASIBLE or FAILED."""
    Jt, R, w, d, step, dual = work.Jt, work.R, work.w, work.d, work.step, work.dual
    u, nv, wnorm, active, isactive = work.u, work.normal, work.wnorm, work.active, work.isactive
    row = p >> 1
    if p & 1 == 0:
        beta = problem.lo[row]
        for k in range(nz):
            nv[k] = problem.C[row, k]
    else:
        beta = -problem.hi[row]
        for k in range(nz):
            nv[k] = -problem.C[row, k]
    uplus = 0.0
    while True:
        if iterations >= max_iter:
            return FAILED, q, iterations
        iterations += 1
        dd, d2 = _directions(Jt, R, nv, nz, q, d, step, dual)
        dependent = d2 <= DEPENDENT * DEPENDENT * dd
        floor = DEPENDENT * math.sqrt(dd)
        t1 = math.inf
        k = -1
        for j in range(qe, q):
            rho = dual[j]
            if rho > 0.0 and (not dependent or rho * wnorm[j] > floor):
                ratio = max(u[j], 0.0) / rho
                if ratio < t1:
                    t1, k = ratio, j
        if dependent:
            if k < 0:
                return INFEASIBLE, q, iterations
            for j in range(q):  # a step in the dual space only
                u[j] -= t1 * dual[j]
            uplus += t1
            _drop(Jt, R, nz, q, k, u, active, wnorm, isactive)
            q -= 1
            continue
        s = -beta
        for i in range(nz):
            s += nv[i] * z[i]
        t2 = max(-s / d2, 0.0)
        full = t2 <= t1
        t = t2 if full else t1
        for i in range(nz):
            z[i] += t * step[i]
        for j in range(q):
            u[j] -= t * dual[j]
        uplus += t
        if full:
            _add(Jt, R, d, nz, q, d2, w)
            u[q] = uplus
            active[q] = p
            wnorm[q] = math.sqrt(dd)
            isactive[p] = True
            return -1, q + 1, iterations
        _drop(Jt, R, nz, q, k, u, active, wnorm, isactive)
        q -= 1


@kernel(internal=True, **NO_NRT)
def solve_qp(problem, nz, me, mi, work, z, tol, max_iter):
    """z[:nz] ← the minimiser of ½ zᵀQz + rᵀz subject to A z = b, lo ≤ C z ≤ hi (a `QPProblem`), on
    the leading blocks Q[:nz, :nz], r[:nz], A[:me, :nz], b[:me], C[:mi, :nz], lo[:mi], hi[:mi] (the
    inputs are only read). Returns SOLVED, INFEASIBLE (z is then the last iterate) or FAILED (Q not positive
    definite, more than max_iter iterations, or a non-finite result). tol: the relative violation
    tolerance (TOL); work: a `qp_workspace` at least this large, which receives the multipliers
    (lam, mu) and the counts (info). Allocates nothing."""
    Q, r, A, b, C, lo, hi = problem
    isactive, cnorm = work.isactive, work.cnorm
    if nz > work.L.shape[0] or me > work.lam.shape[0] or mi > work.mu.shape[0]:
        raise ValueError("solve_qp: the problem is larger than the workspace")
    if Q.shape[0] < nz or Q.shape[1] < nz or r.shape[0] < nz or z.shape[0] < nz:
        raise ValueError("solve_qp: Q, r or z is smaller than nz")
    if me > 0 and (A.shape[0] < me or A.shape[1] < nz or b.shape[0] < me):
        raise ValueError("solve_qp: A or b is smaller than me × nz")
    if mi > 0 and (C.shape[0] < mi or C.shape[1] < nz or lo.shape[0] < mi or hi.shape[0] < mi):
        raise ValueError("solve_qp: C, lo or hi is smaller than mi × nz")

    status, q, qe, zscale = _equality_start(problem, nz, me, work, z, tol)
    if status >= 0:
        return _finish(work, me, mi, q, qe, 0, status)
    for i in range(2 * mi):
        isactive[i] = False
    for i in range(mi):
        s = 0.0
        for k in range(nz):
            s += C[i, k] * C[i, k]
        cnorm[i] = math.sqrt(s)
    zn = zscale
    iterations = 0
    while True:
        # step 1: the most violated one-sided constraint outside the active set
        if iterations > 0:
            zz = 0.0
            for i in range(nz):
                zz += z[i] * z[i]
            zn = max(zscale, math.sqrt(zz))
        p = _most_violated(problem, nz, mi, work, z, tol, zn)
        if p < 0:
            break
        # step 2: steps towards n_pᵀz ≥ β_p until it is active
        status, q, iterations = _towards(problem, p, nz, q, qe, work, z, iterations, max_iter)
        if status >= 0:
            return _finish(work, me, mi, q, qe, iterations, status)
    for i in range(nz):
        if not math.isfinite(z[i]):
            return _finish(work, me, mi, q, qe, iterations, FAILED)
    return _finish(work, me, mi, q, qe, iterations, SOLVED)
