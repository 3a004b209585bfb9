"""The general solution against optimality conditions and a generic KKT solve."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from mintorque.schemes import LQProblem, solve


@st.composite
def problems(draw: st.DrawFn) -> LQProblem:
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    n = draw(st.integers(2, 8))
    m = draw(st.integers(1, n - 1))
    G = rng.normal(size=(n, n))
    Q = G @ G.T + 0.1 * np.eye(n)
    return LQProblem(Q, rng.normal(size=n), rng.normal(size=(m, n)), rng.normal(size=m))


@given(problems())
def test_constraint_holds(p: LQProblem) -> None:
    z = solve(p)
    np.testing.assert_allclose(p.A @ z, p.b, atol=1e-9)


@given(problems())
def test_matches_kkt_system(p: LQProblem) -> None:
    n, m = p.Q.shape[0], p.A.shape[0]
    K = np.block([[p.Q, p.A.T], [p.A, np.zeros((m, m))]])
    z_kkt = np.linalg.solve(K, np.concatenate((-p.r, p.b)))[:n]
    np.testing.assert_allclose(solve(p), z_kkt, rtol=1e-7, atol=1e-8)


@given(problems(), st.integers(0, 2**32 - 1))
def test_null_space_perturbation_raises_cost(p: LQProblem, seed: int) -> None:
    z = solve(p)
    _, _, Vt = np.linalg.svd(p.A)
    null = Vt[p.A.shape[0] :].T
    step = null @ np.random.default_rng(seed).normal(size=null.shape[1])
    step *= 1e-3 / np.linalg.norm(step)
    assert p.cost(z + step) > p.cost(z)
    assert p.cost(z - step) > p.cost(z)
    # stationarity: the gradient Q z + r lies in the row space of A
    np.testing.assert_allclose(null.T @ (p.Q @ z + p.r), 0, atol=1e-8)
