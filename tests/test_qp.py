"""The dense QP solver (Goldfarb–Idnani): ProxSuite, the KKT conditions, the closed form, degenerate
and infeasible problems, the leading-block interface and a solve that allocates nothing."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit
from proxsuite import proxqp
from scipy.optimize import linprog

from mintorque.fast import qp
from mintorque.fast.qp import (
    FAILED,
    INFEASIBLE,
    ITERATIONS,
    N_ACTIVE,
    N_EQUALITIES,
    SOLVED,
    TOL,
    QPProblem,
)


# the kernels have no entry from Python: these are theirs
@njit
def solve_qp(problem, nz, me, mi, work, z, tol, max_iter):  # type: ignore[no-untyped-def]
    return qp.solve_qp(problem, nz, me, mi, work, z, tol, max_iter)


@njit
def qp_workspace(nz_max, me_max, mi_max):  # type: ignore[no-untyped-def]
    return qp.qp_workspace(nz_max, me_max, mi_max)


NZ_MAX, ME_MAX, MI_MAX = 32, 24, 64
PROX_SOLVED = proxqp.QPSolverOutput.PROXQP_SOLVED
PROX_INFEASIBLE = proxqp.QPSolverOutput.PROXQP_PRIMAL_INFEASIBLE
PROX_MAX_ITER = proxqp.QPSolverOutput.PROXQP_MAX_ITER_REACHED


class Problem(NamedTuple):
    Q: np.ndarray
    r: np.ndarray
    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    lo: np.ndarray
    hi: np.ndarray

    @property
    def sizes(self) -> tuple[int, int, int]:
        return self.Q.shape[0], self.A.shape[0], self.C.shape[0]


class Result(NamedTuple):
    status: int
    z: np.ndarray
    lam: np.ndarray
    mu: np.ndarray
    active: int
    equalities: int
    iterations: int


def problem(Q, r, A=None, b=None, C=None, lo=None, hi=None) -> Problem:
    """A Problem of C-ordered float arrays (one compiled signature for every test)."""
    nz = len(r)

    def arr(x, shape):
        return np.ascontiguousarray(np.zeros(shape) if x is None else x, dtype=np.float64).reshape(shape)

    me = 0 if A is None else np.shape(A)[0]
    mi = 0 if C is None else np.shape(C)[0]
    return Problem(
        arr(Q, (nz, nz)),
        arr(r, (nz,)),
        arr(A, (me, nz)),
        arr(b, (me,)),
        arr(C, (mi, nz)),
        arr(lo, (mi,)),
        arr(hi, (mi,)),
    )


@pytest.fixture(scope="module")
def work():
    return qp_workspace(NZ_MAX, ME_MAX, MI_MAX)


def solve(p: Problem, work=None, tol: float = TOL, max_iter: int | None = None) -> Result:
    nz, me, mi = p.sizes
    work = qp_workspace(nz, me, mi) if work is None else work
    z = np.full(nz, np.nan)
    limit = 10 * (nz + mi) if max_iter is None else max_iter
    status = solve_qp(QPProblem(*p), nz, me, mi, work, z, tol, limit)
    info = work.info
    return Result(
        status,
        z,
        work.lam[:me].copy(),
        work.mu[:mi].copy(),
        int(info[N_ACTIVE]),
        int(info[N_EQUALITIES]),
        int(info[ITERATIONS]),
    )


def proxsuite(p: Problem, detect_infeasibility: bool = False, max_iter: int = 10_000):
    """ProxSuite's status and x, to 1e-12 on the residuals and 1e-10 on the duality gap (without the
    gap test its x can sit 1e-8 inside an active bound); its primal infeasibility test is off unless
    asked for, as it reports some feasible problems with narrow boxes infeasible."""
    nz, me, mi = p.sizes
    qp = proxqp.dense.QP(nz, me, mi)
    qp.settings.eps_abs = 1e-12
    qp.settings.eps_rel = 0.0
    qp.settings.check_duality_gap = True
    qp.settings.eps_duality_gap_abs = 1e-10
    qp.settings.eps_duality_gap_rel = 0.0
    qp.settings.max_iter = max_iter
    qp.settings.verbose = False
    if not detect_infeasibility:
        qp.settings.eps_primal_inf = 0.0
    qp.init(*p)  # ProxSuite 0.8 takes ±inf bounds as they are
    qp.solve()
    return qp.results.info.status, np.array(qp.results.x)


def feasible_by_lp(p: Problem) -> bool:
    """An independent feasibility test (HiGHS, zero objective)."""
    nz, me, _ = p.sizes
    rows = np.vstack([p.C, -p.C])
    rhs = np.concatenate([p.hi, -p.lo])
    keep = np.isfinite(rhs)
    res = linprog(
        np.zeros(nz),
        A_ub=rows[keep] if keep.any() else None,
        b_ub=rhs[keep] if keep.any() else None,
        A_eq=p.A if me else None,
        b_eq=p.b if me else None,
        bounds=[(None, None)] * nz,
        method="highs",
    )
    assert res.status in (0, 2), res.message
    return bool(res.status == 0)


def random_spd(rng, n: int, cond: float) -> np.ndarray:
    U, _ = np.linalg.qr(rng.standard_normal((n, n)))
    half = 0.5 * np.log10(cond)
    return (U * np.logspace(half, -half, n)) @ U.T


def closed_form(Q, r, A, b) -> tuple[np.ndarray, np.ndarray]:
    """z = Q⁻¹(Aᵀy − r) with (A Q⁻¹ Aᵀ) y = b + A Q⁻¹ r."""
    if A.shape[0] == 0:
        return -np.linalg.solve(Q, r), np.zeros(0)
    QiAt = np.linalg.solve(Q, A.T)
    y = np.linalg.solve(A @ QiAt, b + A @ np.linalg.solve(Q, r))
    return np.linalg.solve(Q, A.T @ y - r), y


def random_problem(rng, nz: int, me: int, mi: int, cond: float, spread: float, inf_share: float = 0.2):
    """A feasible QP whose box holds a point z_f of the equality set: z_f is the equality-constrained
    minimiser moved by `spread` along A's null space, so that spread = 0 leaves every row inactive
    and larger spreads make more rows active."""
    Q = random_spd(rng, nz, cond)
    r = -Q @ rng.standard_normal(nz)
    A = rng.standard_normal((me, nz))
    b = rng.standard_normal(me)
    z_eq, _ = closed_form(Q, r, A, b)
    null = np.linalg.svd(A)[2][me:].T if me else np.eye(nz)
    zf = z_eq + spread * null @ rng.standard_normal(nz - me)
    C = rng.standard_normal((mi, nz))
    cz = C @ zf
    width = 10 ** rng.uniform(-2, 1, mi)
    lo = cz - width * rng.uniform(size=mi)
    hi = cz + width * rng.uniform(size=mi)
    lo[rng.uniform(size=mi) < inf_share] = -np.inf
    hi[rng.uniform(size=mi) < inf_share] = np.inf
    return problem(Q, r, A, b, C, lo, hi)


def assert_kkt(p: Problem, res: Result, rtol: float = 1e-9) -> None:
    """Optimality of a convex QP: feasibility, stationarity Qz + r − Aᵀλ − Cᵀμ = 0, μ ≥ 0 only at
    the lower bound, μ ≤ 0 only at the upper bound."""
    assert res.status == SOLVED
    z, lam, mu = res.z, res.lam, res.mu
    assert np.all(np.isfinite(z))
    az = np.abs(z)
    eq_scale = 1.0 + np.abs(p.A) @ az + np.abs(p.b)
    assert np.all(np.abs(p.A @ z - p.b) <= rtol * eq_scale)
    Cz = p.C @ z
    row_scale = 1.0 + np.abs(p.C) @ az
    with np.errstate(invalid="ignore"):
        below = np.where(np.isfinite(p.lo), Cz - p.lo, np.inf)
        above = np.where(np.isfinite(p.hi), p.hi - Cz, np.inf)
    slack_tol = rtol * (row_scale + np.abs(np.where(np.isfinite(p.lo), p.lo, 0)))
    slack_tol_hi = rtol * (row_scale + np.abs(np.where(np.isfinite(p.hi), p.hi, 0)))
    assert np.all(below >= -slack_tol)
    assert np.all(above >= -slack_tol_hi)
    grad = p.Q @ z + p.r
    resid = grad - p.A.T @ lam - p.C.T @ mu
    scale = 1.0 + np.abs(p.Q) @ az + np.abs(p.r) + np.abs(p.A.T) @ np.abs(lam) + np.abs(p.C.T) @ np.abs(mu)
    assert np.all(np.abs(resid) <= rtol * scale)
    mu_tol = rtol * (1.0 + np.abs(mu).max(initial=0.0))
    at_lo = below <= slack_tol
    at_hi = above <= slack_tol_hi
    assert np.all((mu <= mu_tol) | at_lo), "μ > 0 off the lower bound"
    assert np.all((mu >= -mu_tol) | at_hi), "μ < 0 off the upper bound"


def assert_close(z: np.ndarray, ref: np.ndarray, rtol: float) -> None:
    assert np.max(np.abs(z - ref), initial=0.0) <= rtol * max(1.0, np.max(np.abs(z), initial=0.0))


def assert_agrees(p: Problem, res: Result) -> bool:
    """z equals ProxSuite's x to 1e-8 relative to max(1, |z|); True when ProxSuite converged (a few
    ill-conditioned problems end at its iteration limit with x within its tolerance)."""
    status, x = proxsuite(p)
    assert status in (PROX_SOLVED, PROX_MAX_ITER)
    assert_close(res.z, x, 1e-8)
    return bool(status == PROX_SOLVED)


# --- against ProxSuite ---------------------------------------------------------------------------------


def test_random_problems_agree_with_proxsuite(work) -> None:
    rng = np.random.default_rng(20240611)
    actives, drops, unfinished = [], 0, 0
    for _ in range(400):
        nz = int(rng.integers(2, 15))
        me = int(rng.integers(0, min(nz - 1, 6) + 1))
        mi = int(rng.integers(0, 15))
        cond = 10 ** rng.uniform(0, 6)
        spread = float(rng.choice([0.0, 0.3, 1.0, 3.0]))
        p = random_problem(rng, nz, me, mi, cond, spread)
        res = solve(p, work)
        assert_kkt(p, res)
        unfinished += not assert_agrees(p, res)
        assert res.equalities == me
        actives.append(res.active)
        drops += res.iterations > res.active
    counts = np.bincount(actives)
    # the set covers no active row, a few and many, and solves that drop constraints on the way
    assert counts[0] >= 20 and counts[1:4].sum() >= 100 and counts[6:].sum() >= 20
    assert drops >= 5
    assert unfinished <= 4


def test_larger_problems_agree_with_proxsuite(work) -> None:
    rng = np.random.default_rng(7)
    for _ in range(40):
        nz = int(rng.integers(15, 31))
        me = int(rng.integers(0, 7))
        mi = int(rng.integers(nz, 2 * nz + 1))
        p = random_problem(rng, nz, me, mi, 10 ** rng.uniform(0, 5), float(rng.choice([0.3, 1.0, 3.0])))
        res = solve(p, work)
        assert_kkt(p, res)
        assert_agrees(p, res)


def test_equal_bounds_agree_with_proxsuite_and_act_as_equalities(work) -> None:
    rng = np.random.default_rng(3)
    feasible = 0
    for _ in range(60):
        nz = int(rng.integers(3, 15))
        me = int(rng.integers(0, min(nz - 2, 4) + 1))
        mi = int(rng.integers(2, 15))
        p = random_problem(rng, nz, me, mi, 10 ** rng.uniform(0, 4), 1.0)
        k = int(rng.integers(1, min(mi, nz - me - 1) + 1))
        fixed = rng.choice(mi, k, replace=False)
        lo, hi = p.lo.copy(), p.hi.copy()
        # a value inside the box where it is finite (the box holds a point of the equality set)
        finite_lo, finite_hi = np.isfinite(lo), np.isfinite(hi)
        mid = np.zeros(mi)
        mid[finite_lo] = lo[finite_lo]
        mid[finite_hi] = hi[finite_hi]
        both = finite_lo & finite_hi
        mid[both] = 0.5 * (lo[both] + hi[both])
        lo[fixed] = hi[fixed] = mid[fixed]
        q = p._replace(lo=lo, hi=hi)
        res = solve(q, work)
        if not feasible_by_lp(q):  # the fixed rows may leave the box and the equalities apart
            assert res.status == INFEASIBLE
            continue
        assert_kkt(q, res)
        assert_agrees(q, res)
        feasible += 1
        # the same rows as equalities
        rest = np.setdiff1d(np.arange(mi), fixed)
        as_eq = problem(
            q.Q, q.r, np.vstack([q.A, q.C[fixed]]), np.r_[q.b, mid[fixed]], q.C[rest], lo[rest], hi[rest]
        )
        assert_close(res.z, solve(as_eq, work).z, 1e-9)
    assert feasible >= 30


# --- KKT on random and degenerate problems -----------------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_kkt_conditions_hold_on_degenerate_problems(seed: int) -> None:
    """Duplicated and negated rows, equal bounds, zero rows, infinite sides, cond(Q) up to 1e8."""
    rng = np.random.default_rng(seed)
    nz = int(rng.integers(1, 15))
    me = int(rng.integers(0, min(nz - 1, 6) + 1))
    mi = int(rng.integers(0, 15))
    p = random_problem(rng, nz, me, mi, 10 ** rng.uniform(0, 8), float(rng.choice([0.0, 0.5, 2.0, 5.0])), 0.3)
    C, lo, hi = p.C, p.lo, p.hi
    if mi:
        n_dup = int(rng.integers(0, mi + 1))
        dup = rng.choice(mi, n_dup)
        sign = rng.choice([-1.0, 1.0], n_dup)
        C = np.vstack([C, sign[:, None] * C[dup]])
        dlo = np.where(sign > 0, lo[dup], -hi[dup])
        dhi = np.where(sign > 0, hi[dup], -lo[dup])
        lo, hi = np.r_[lo, dlo], np.r_[hi, dhi]
        value = np.where(np.isfinite(lo), lo, hi)
        fixed = (rng.uniform(size=len(lo)) < 0.1) & np.isfinite(value)
        lo[fixed] = hi[fixed] = value[fixed]
    zero = int(rng.integers(0, 3))
    C = np.vstack([C, np.zeros((zero, nz))])
    lo = np.r_[lo, -rng.uniform(0, 1, zero) * rng.choice([0.0, 1.0, np.inf], zero)]
    hi = np.r_[hi, rng.uniform(0, 1, zero) * rng.choice([0.0, 1.0, np.inf], zero)]
    q = problem(p.Q, p.r, p.A, p.b, C, lo, hi)
    res = solve(q, qp_workspace(NZ_MAX, ME_MAX, MI_MAX))
    if res.status == INFEASIBLE:  # equal bounds can make the set empty
        assert not feasible_by_lp(q)
    else:
        assert_kkt(q, res, rtol=1e-8)


def test_box_problem_counts_and_multipliers(work) -> None:
    """Q = I, r = −t, 0 ≤ z ≤ 1: z = clip(t), one iteration per clipped entry, μ = z − t."""
    rng = np.random.default_rng(0)
    for _ in range(20):
        n = int(rng.integers(1, 15))
        t = rng.uniform(-1, 2, n)
        p = problem(np.eye(n), -t, C=np.eye(n), lo=np.zeros(n), hi=np.ones(n))
        res = solve(p, work)
        assert res.status == SOLVED
        np.testing.assert_allclose(res.z, np.clip(t, 0, 1), rtol=0, atol=1e-15)
        clipped = int(np.sum((t < 0) | (t > 1)))
        assert res.active == clipped and res.iterations == clipped
        np.testing.assert_allclose(res.mu, np.clip(t, 0, 1) - t, rtol=0, atol=1e-15)


# --- the closed form and the degenerate cases ---------------------------------------------------------


@pytest.mark.parametrize("infinite", [False, True])
def test_inactive_box_is_the_closed_form(work, infinite: bool) -> None:
    rng = np.random.default_rng(11)
    for _ in range(100):
        nz = int(rng.integers(1, 15))
        me = int(rng.integers(0, min(nz - 1, 6) + 1))
        mi = int(rng.integers(0, 15))
        p = random_problem(rng, nz, me, mi, 10 ** rng.uniform(0, 3), 0.0, 0.3)
        if infinite:
            p = p._replace(lo=np.full(mi, -np.inf), hi=np.full(mi, np.inf))
        res = solve(p, work)
        z, y = closed_form(p.Q, p.r, p.A, p.b)
        assert res.status == SOLVED and res.active == 0 and res.iterations == 0
        assert_close(res.z, z, 1e-12)
        assert_close(res.lam, y, 1e-10)
        assert not res.mu.any()


def test_no_constraints(work) -> None:
    rng = np.random.default_rng(1)
    for nz in (1, 2, 5, 14, 30):
        p = problem(random_spd(rng, nz, 100.0), rng.standard_normal(nz))
        res = solve(p, work)
        assert res.status == SOLVED
        assert_close(res.z, -np.linalg.solve(p.Q, p.r), 1e-12)


def test_duplicated_and_negated_rows_change_nothing(work) -> None:
    rng = np.random.default_rng(5)
    for _ in range(50):
        nz = int(rng.integers(2, 12))
        me = int(rng.integers(0, min(nz - 1, 4) + 1))
        mi = int(rng.integers(1, 10))
        p = random_problem(rng, nz, me, mi, 10 ** rng.uniform(0, 4), 2.0)
        ref = solve(p, work)
        assert ref.status == SOLVED
        idx = rng.choice(mi, int(rng.integers(1, 2 * mi + 1)))
        same = problem(
            p.Q, p.r, p.A, p.b, np.vstack([p.C, p.C[idx]]), np.r_[p.lo, p.lo[idx]], np.r_[p.hi, p.hi[idx]]
        )
        negated = problem(
            p.Q, p.r, p.A, p.b, np.vstack([p.C, -p.C[idx]]), np.r_[p.lo, -p.hi[idx]], np.r_[p.hi, -p.lo[idx]]
        )
        # a looser copy of each row: the tighter one decides
        looser = problem(
            p.Q,
            p.r,
            p.A,
            p.b,
            np.vstack([p.C[idx], p.C]),
            np.r_[p.lo[idx] - 1, p.lo],
            np.r_[p.hi[idx] + 1, p.hi],
        )
        for q in (same, negated, looser):
            res = solve(q, work)
            assert_kkt(q, res)
            assert_close(res.z, ref.z, 1e-9)


def test_zero_rows_that_hold_change_nothing(work) -> None:
    rng = np.random.default_rng(6)
    for _ in range(30):
        p = random_problem(rng, 6, 2, 5, 100.0, 2.0)
        ref = solve(p, work)
        zlo = np.array([0.0, -1.0, -np.inf, 0.0, -1.0])
        zhi = np.array([0.0, 0.0, 1.0, np.inf, 1.0])
        q = problem(
            p.Q, p.r, p.A, p.b, np.vstack([np.zeros((5, 6)), p.C]), np.r_[zlo, p.lo], np.r_[zhi, p.hi]
        )
        res = solve(q, work)
        assert res.status == SOLVED and res.active == ref.active
        np.testing.assert_array_equal(res.z, ref.z)


def test_dependent_equality_rows(work) -> None:
    rng = np.random.default_rng(8)
    p = random_problem(rng, 5, 2, 4, 10.0, 1.0)
    ref = solve(p, work)
    # a consistent combination of the rows is skipped
    extra = problem(
        p.Q, p.r, np.vstack([p.A, 2 * p.A[0] - p.A[1]]), np.r_[p.b, 2 * p.b[0] - p.b[1]], p.C, p.lo, p.hi
    )
    res = solve(extra, work)
    assert res.status == SOLVED and res.equalities == 2
    assert_kkt(extra, res)
    assert_close(res.z, ref.z, 1e-10)
    # an inconsistent one makes the problem infeasible
    bad = extra._replace(b=np.r_[p.b, 2 * p.b[0] - p.b[1] + 1e-3])
    assert solve(bad, work).status == INFEASIBLE
    assert not feasible_by_lp(bad)


def test_rows_violated_within_tol_stay_inactive(work) -> None:
    p = problem(np.eye(2), [-1.0, 0.0], C=[[1.0, 0.0]], lo=[-np.inf], hi=[1.0 - 1e-14])
    res = solve(p, work)
    assert res.status == SOLVED and res.active == 0 and res.z[0] == 1.0
    p = p._replace(hi=np.array([1.0 - 1e-9]))
    res = solve(p, work)
    assert res.status == SOLVED and res.active == 1 and res.z[0] == 1.0 - 1e-9
    assert res.mu[0] == pytest.approx(-1e-9)


def test_tol_is_relative_to_the_row_and_the_solution(work) -> None:
    """A violation counts beyond 1e-12 (|bound| + ‖c‖ ‖z‖), 2e-3 here: 1e-5 is rounding error, 1e-2 not."""
    for violation, active in ((1e-5, 0), (1e-2, 1)):
        upper = problem(np.eye(2), [-1e3, 0.0], C=[[1e6, 0.0]], lo=[-np.inf], hi=[1e9 - violation])
        lower = problem(np.eye(2), [-1e3, 0.0], C=[[-1e6, 0.0]], lo=[-1e9 + violation], hi=[np.inf])
        for p in (upper, lower):
            res = solve(p, work)
            assert res.status == SOLVED and res.active == active
            assert res.z[0] == (1e3 if active == 0 else pytest.approx(1e3 - violation * 1e-6, abs=1e-12))


def test_cancelling_terms_set_the_scale_of_z(work) -> None:
    """z = 0 from an unconstrained minimiser of size 1 and its equality correction: the rounding
    residue of z (1e-16) does not activate the bounds at 0."""
    for n in range(2, 9):
        p = problem(
            np.eye(n), np.ones(n), A=np.ones((1, n)), b=[0.0], C=np.eye(n), lo=np.zeros(n), hi=np.ones(n)
        )
        res = solve(p, work)
        assert res.status == SOLVED and res.active == 0 and res.iterations == 0
        assert np.max(np.abs(res.z)) < 1e-15


def test_the_most_violated_row_enters_first(work) -> None:
    """By distance, the violation over ‖c_i‖: z₀ ≥ 2 enters before 10 z₀ ≥ 15 and z₀ ≥ 1, in one iteration."""
    p = problem(
        np.eye(2), np.zeros(2), C=[[10.0, 0.0], [1.0, 0.0], [1.0, 0.0]], lo=[15.0, 1.0, 2.0], hi=[np.inf] * 3
    )
    res = solve(p, work)
    assert res.status == SOLVED and res.active == 1 and res.iterations == 1
    np.testing.assert_array_equal(res.mu, [0.0, 0.0, 2.0])


def test_zero_tolerance_still_solves(work) -> None:
    """With tol = 0 every rounding residue counts as violated, but the active rows are never tested again."""
    rng = np.random.default_rng(17)
    for _ in range(100):
        nz = int(rng.integers(2, 15))
        me = int(rng.integers(0, min(nz - 1, 6) + 1))
        p = random_problem(rng, nz, me, int(rng.integers(0, 15)), 10 ** rng.uniform(0, 4), 3.0)
        res = solve(p, work, tol=0.0)
        assert_kkt(p, res)
        assert_close(res.z, solve(p, work).z, 1e-9)


# --- infeasible problems -----------------------------------------------------------------------------


def test_equalities_against_the_box_are_infeasible(work) -> None:
    """C's rows combine A's, and one of their boxes excludes the combination of b."""
    p = problem(np.eye(3), np.ones(3), A=[[1.0, 2.0, 3.0]], b=[5.0], C=[[1.0, 2.0, 3.0]], lo=[-1.0], hi=[1.0])
    assert solve(p, work).status == INFEASIBLE
    assert proxsuite(p, detect_infeasibility=True, max_iter=100)[0] == PROX_INFEASIBLE
    rng = np.random.default_rng(9)
    detected = 0
    for _ in range(30):
        nz = int(rng.integers(3, 12))
        me = int(rng.integers(1, min(nz, 5)))
        mi = int(rng.integers(1, 6))
        q = random_problem(rng, nz, me, mi + 2, 100.0, 1.0)
        W = rng.standard_normal((mi, me))
        C = np.vstack([W @ q.A, q.C[:2]])
        cb = W @ q.b
        lo, hi = np.r_[cb - 1, q.lo[:2]], np.r_[cb + 1, q.hi[:2]]
        k = int(rng.integers(mi))
        if rng.uniform() < 0.5:
            lo[k] = cb[k] + rng.uniform(1e-3, 2)
            hi[k] = lo[k] + 1
        else:
            hi[k] = cb[k] - rng.uniform(1e-3, 2)
            lo[k] = -np.inf
        q = q._replace(C=C, lo=lo, hi=hi)
        assert solve(q, work).status == INFEASIBLE
        assert not feasible_by_lp(q)
        status, _ = proxsuite(q, detect_infeasibility=True, max_iter=100)
        assert status != PROX_SOLVED
        detected += status == PROX_INFEASIBLE
    # ProxSuite 0.8 certifies about half of them; on the others it reaches its iteration limit
    assert detected >= 10


def test_contradicting_rows_are_infeasible(work) -> None:
    """lo > hi through rows that are negatives of each other, a single row with lo > hi, a violated zero
    row, and boxes that only a combination of rows contradicts (Farkas: Σ y_i c_i = 0, Σ y_i lo_i > 0)."""
    c = np.array([1.0, -2.0, 0.5])
    cases = [
        problem(np.eye(3), np.ones(3), C=[c, -c], lo=[1.0, 1.0], hi=[np.inf, np.inf]),
        problem(np.eye(3), np.ones(3), C=[c, -c], lo=[-np.inf, -np.inf], hi=[-1.0, -1.0]),
        problem(np.eye(3), np.ones(3), C=[c], lo=[1.0], hi=[0.0]),
        problem(np.eye(3), np.ones(3), C=[np.zeros(3)], lo=[1e-3], hi=[np.inf]),
        problem(np.eye(3), np.ones(3), A=[c], b=[0.0], C=[np.zeros(3), c], lo=[-1.0, -1.0], hi=[-1e-3, 1.0]),
    ]
    rng = np.random.default_rng(10)
    for _ in range(40):
        nz = int(rng.integers(2, 14))
        k = int(rng.integers(1, nz + 1))
        me = int(rng.integers(0, min(nz - 1, 4) + 1))
        rows = rng.standard_normal((k, nz))
        y = rng.uniform(0.1, 2, k)
        lo = rng.standard_normal(k + 1)
        lo[k] = -y @ lo[:k] + rng.uniform(1e-4, 1)  # Σ y_i lo_i + lo_k > 0
        C = np.vstack([rows, -y @ rows, rng.standard_normal((2, nz))])
        lo = np.r_[lo, -np.inf, -np.inf]
        hi = np.r_[np.full(k + 1, np.inf), np.inf, np.inf]
        perm = rng.permutation(len(lo))
        cases.append(
            problem(
                random_spd(rng, nz, 1e3),
                rng.standard_normal(nz),
                rng.standard_normal((me, nz)),
                rng.standard_normal(me),
                C[perm],
                lo[perm],
                hi[perm],
            )
        )
    for p in cases:
        assert solve(p, work).status == INFEASIBLE
        assert not feasible_by_lp(p)
    # ProxSuite 0.8 does not certify these (it reaches its iteration limit), nor does it solve them
    for p in cases[:3]:
        assert proxsuite(p, detect_infeasibility=True, max_iter=100)[0] != PROX_SOLVED


def test_the_feasible_side_of_the_farkas_boxes_is_solved(work) -> None:
    rng = np.random.default_rng(10)
    for _ in range(40):
        nz = int(rng.integers(2, 14))
        k = int(rng.integers(1, nz + 1))
        rows = rng.standard_normal((k, nz))
        y = rng.uniform(0.1, 2, k)
        lo = rng.standard_normal(k + 1)
        lo[k] = -y @ lo[:k] - rng.uniform(1e-4, 1)  # now a point satisfies all of them
        p = problem(
            random_spd(rng, nz, 1e3),
            rng.standard_normal(nz),
            C=np.vstack([rows, -y @ rows]),
            lo=lo,
            hi=np.full(k + 1, np.inf),
        )
        res = solve(p, work)
        assert_kkt(p, res)
        assert_agrees(p, res)


# --- failures ----------------------------------------------------------------------------------------


def test_failures(work) -> None:
    rng = np.random.default_rng(12)
    p = random_problem(rng, 5, 1, 6, 10.0, 3.0)
    assert solve(p, work).active >= 2
    for Q in (
        np.diag([1.0, 1.0, 0.0, 1.0, 1.0]),
        np.diag([1.0, -1.0, 1.0, 1.0, 1.0]),
        np.full((5, 5), np.nan),
    ):
        assert solve(p._replace(Q=Q), work).status == FAILED
    assert solve(p._replace(r=np.full(5, np.nan)), work).status == FAILED
    assert solve(p, work, max_iter=0).status == FAILED
    assert solve(p, work, max_iter=1).status == FAILED
    inactive = random_problem(rng, 5, 1, 6, 10.0, 0.0)
    assert solve(inactive, work, max_iter=0).status == SOLVED


def test_sizes_beyond_the_workspace_raise() -> None:
    p = problem(np.eye(3), np.ones(3), A=np.ones((1, 3)), b=[0.0], C=np.eye(3), lo=np.zeros(3), hi=np.ones(3))
    for sizes in ((2, 1, 3), (3, 0, 3), (3, 1, 2)):
        with pytest.raises(ValueError, match="larger than the workspace"):
            solve(p, qp_workspace(*sizes))
    z = np.zeros(3)
    with pytest.raises(ValueError, match="smaller than"):
        solve_qp(QPProblem(*p), 4, 1, 3, qp_workspace(4, 1, 3), np.zeros(4), TOL, 10)
    with pytest.raises(ValueError, match="smaller than"):
        solve_qp(QPProblem(*p), 3, 2, 3, qp_workspace(3, 2, 3), z, TOL, 10)
    with pytest.raises(ValueError, match="smaller than"):
        solve_qp(QPProblem(*p), 3, 1, 4, qp_workspace(3, 1, 4), z, TOL, 10)


# --- the interface -----------------------------------------------------------------------------------


def test_only_the_leading_blocks_are_read_and_nothing_is_written(work) -> None:
    rng = np.random.default_rng(13)
    for _ in range(20):
        nz, me, mi = int(rng.integers(2, 10)), int(rng.integers(0, 3)), int(rng.integers(0, 8))
        me = min(me, nz - 1)
        p = random_problem(rng, nz, me, mi, 100.0, 2.0)
        ref = solve(p, qp_workspace(nz, me, mi))
        big = []
        for x in p:
            shape = tuple(s + 3 for s in x.shape)
            y = np.full(shape, np.nan)
            y[tuple(slice(0, s) for s in x.shape)] = x
            big.append(y)
        copies = [x.copy() for x in big]
        z = np.full(nz + 3, 7.0)
        status = solve_qp(QPProblem(*big), nz, me, mi, work, z, TOL, 10 * (nz + mi))
        assert status == ref.status
        np.testing.assert_array_equal(z[:nz], ref.z)
        assert np.all(z[nz:] == 7.0)
        np.testing.assert_array_equal(work.mu[:mi], ref.mu)
        np.testing.assert_array_equal(work.lam[:me], ref.lam)
        for x, y in zip(big, copies, strict=True):
            np.testing.assert_array_equal(x, y)


def test_one_workspace_serves_problems_of_every_size(work) -> None:
    """No state of one solve leaks into the next: each result is the one of a fresh workspace."""
    rng = np.random.default_rng(14)
    for _ in range(60):
        nz = int(rng.integers(1, 20))
        me = int(rng.integers(0, min(nz - 1, 6) + 1))
        mi = int(rng.integers(0, 30))
        p = random_problem(rng, nz, me, mi, 10 ** rng.uniform(0, 4), float(rng.choice([0.0, 1.0, 3.0])))
        a, b = solve(p, work), solve(p, qp_workspace(nz, me, mi))
        assert a.status == b.status and a[4:] == b[4:]
        for x, y in zip(a[1:4], b[1:4], strict=True):
            np.testing.assert_array_equal(x, y)


def test_the_symmetric_part_of_q_is_used(work) -> None:
    rng = np.random.default_rng(15)
    p = random_problem(rng, 6, 2, 8, 100.0, 2.0)
    skew = rng.standard_normal((6, 6))
    res = solve(p._replace(Q=p.Q + skew - skew.T), work)
    np.testing.assert_allclose(res.z, solve(p, work).z, rtol=1e-12, atol=1e-12)


@njit
def _repeat(problem, nz, me, mi, work, z, times, limit):
    status = 0
    for _ in range(times):
        status += solve_qp(problem, nz, me, mi, work, z, 1e-12, limit)
    return status


@pytest.mark.slow  # a second or more
def test_a_solve_allocates_nothing(work) -> None:
    """The runtime's allocation count over compiled solves does not grow with their number."""
    nrt = pytest.importorskip("numba.core.runtime._nrt_python")
    from numba.core.runtime import rtsys

    rng = np.random.default_rng(16)
    p = random_problem(rng, 14, 6, 14, 1e3, 3.0)
    z = np.zeros(14)
    assert _repeat(QPProblem(*p), 14, 6, 14, work, z, 1, 200) == SOLVED
    assert work.info[N_ACTIVE] >= 2
    nrt.memsys_enable_stats()
    try:
        before = rtsys.get_allocation_stats()
        _repeat(QPProblem(*p), 14, 6, 14, work, z, 1, 200)
        once = rtsys.get_allocation_stats()
        _repeat(QPProblem(*p), 14, 6, 14, work, z, 100, 200)
        many = rtsys.get_allocation_stats()
    finally:
        nrt.memsys_disable_stats()
    assert many.alloc - once.alloc == once.alloc - before.alloc
