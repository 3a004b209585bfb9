"""PTR, peak torque reduction: the sample's problem against SPEC's formulas written out, its
quadratic model against the arm's own terms, the Jacobian, Hessian and exact change of the
objective, the KKT conditions of the step's answer, an independent solver, the relaxed step, the
closed loop and the refusals."""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given

from mintorque import LineTask, PlanarArm, Scheme, simulate
from mintorque.exceptions import ConfigError
from mintorque.robots.base import Robot
from mintorque.robots.planar import PAPER_TORQUE_LIMITS
from mintorque.schemes.lq import SLACK_WEIGHT, QPSolvers
from mintorque.schemes.ptr import (
    PTR_ITERATIONS,
    PTR_REGULARISATION,
    SEED_KV,
    PeakTorqueReduction,
    PTRController,
    PTRProblem,
    PTRStep,
    relaxed_weight,
    solve_qp,
)
from mintorque.simulation import Run
from mintorque.tasks.reference import TaskReference
from strategies import regular_angles, speeds

Q0 = np.radians([-45.0, 135.0, -135.0])
TS = 1e-3
NEEDS_LIMITS = (
    "control.method: PTR keeps the torque limits and needs robot.torque_limits "
    "(a finite limit for every joint)"
)


@pytest.fixture(scope="module")
def panda() -> Robot:
    from mintorque.robots.urdf import panda as load

    return load()


def seed_of(a: np.ndarray) -> int:
    """A seed that follows the drawn example (the same on every run)."""
    return int(np.sum(np.abs(a)) * 1e6) % 2**32


def planar(scale: float = 1.0) -> PlanarArm:
    """The seed's 3R with its torque limits times `scale`."""
    return PlanarArm.uniform(3, 10.0, 1.0, torque_limits=tuple(scale * np.asarray(PAPER_TORQUE_LIMITS)))


def panda_state(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    from mintorque.robots.urdf import PANDA_Q0_DEG

    return np.radians(PANDA_Q0_DEG) + rng.uniform(-0.5, 0.5, 7), rng.uniform(-1.0, 1.0, 7)


def on_panda_states(
    check: Callable[[Robot, np.ndarray, np.ndarray, np.random.Generator], None],
    panda: Robot,
    seed: int,
    count: int,
) -> None:
    """`check(panda, q, q̇, rng)` at `count` random Panda states (`panda_state`) of one seeded stream."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q, qd = panda_state(rng)
        check(panda, q, qd, rng)


def references(
    robot: Robot, q: np.ndarray, qd: np.ndarray, rng: np.random.Generator
) -> tuple[TaskReference, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """A reference at t_k and one at t_{k+1} near the arm's own motion (so that the task can hold
    within the limits): positions within 0.1 mm, speeds within 1 mm/s, accelerations ~ 1 m/s²."""
    m = robot.m
    x, J = robot.f(q), robot.J(q)
    ref = TaskReference(
        x + 1e-3 * rng.normal(size=m), J @ qd + 1e-2 * rng.normal(size=m), rng.normal(size=m), np.zeros(m)
    )
    q1 = q + TS * qd
    x1 = robot.f(q1) + 1e-4 * rng.normal(size=m)
    xd1 = robot.J(q1) @ qd + 1e-3 * rng.normal(size=m)
    return ref, (x1, xd1, rng.normal(size=m))


def spec_terms(
    robot: Robot, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, nxt: tuple, tau_max: np.ndarray, kv: float
) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    """SPEC's PTR written out: the next torque τ_{k+1}(τ_k), its cost ½ (τ_{k+1} − τ_c)ᵀ W_B (·) with
    W_B = diag(1/s²), the task's residual J q̇_{k+1} − ẋ_d − K_V (x_d − f) and M A at q_{k+1}."""
    x1, xd1, xdd1 = nxt
    tau_min = -tau_max
    tau_c, s = (tau_max + tau_min) / 2, tau_max - tau_min
    W_B = np.diag(1.0 / s**2)
    qdd = np.linalg.inv(robot.M(q)) @ (tau - robot.n_vec(q, qd))
    q_next, qd_next = q + qd * TS, qd + qdd * TS
    M, J = robot.M(q_next), robot.J(q_next)
    n, h = robot.n_vec(q_next, qd_next), robot.h(q_next, qd_next)
    MWM = np.linalg.inv(M.T @ W_B @ M)
    A = MWM @ J.T @ np.linalg.inv(J @ MWM @ J.T)
    b = xdd1 - h
    tau_next = M @ A @ (b + J @ np.linalg.inv(M) @ (n - tau_c)) + tau_c
    cost = 0.5 * (tau_next - tau_c) @ W_B @ (tau_next - tau_c)
    residual = J @ qd_next - (xd1 + kv * (x1 - robot.f(q_next)))
    return tau_next, float(cost), residual, M @ A


def check_against_spec(robot: Robot, q: np.ndarray, qd: np.ndarray, rng: np.random.Generator) -> None:
    tau_max = np.asarray(robot.torque_limits)
    _, nxt = references(robot, q, qd, rng)
    problem = PTRProblem.at(robot, q, qd, *nxt, SEED_KV, TS, tau_max)
    s_min = 2 * tau_max.min()
    for _ in range(3):
        tau = rng.uniform(-1.5, 1.5, robot.n) * tau_max
        tau_next, cost, residual, MA = spec_terms(robot, q, qd, tau, nxt, tau_max, SEED_KV)
        scale = np.abs(tau_next).max()
        np.testing.assert_allclose(problem.y(tau) + problem.tau_c, tau_next, rtol=0, atol=1e-9 * scale)
        # W = s_min² W_B: the same minimiser, the cost s_min² times SPEC's, plus ε's term
        u = tau - problem.tau_c
        want = s_min**2 * cost + 0.5 * PTR_REGULARISATION * s_min**2 * np.sum(u**2 / (2 * tau_max) ** 2)
        assert problem.objective(tau) == pytest.approx(want, rel=1e-9)
        np.testing.assert_allclose(
            problem.A @ tau - problem.b, residual, rtol=0, atol=1e-11 * (1 + np.abs(problem.b).max())
        )
    np.testing.assert_allclose(problem.P, MA, rtol=0, atol=1e-9 * np.abs(MA).max())


@given(regular_angles(), speeds(3))
def test_objective_and_task_are_specs_on_the_3r(q: np.ndarray, qd: np.ndarray) -> None:
    check_against_spec(planar(), q, qd, np.random.default_rng(seed_of(q)))


def test_objective_and_task_are_specs_on_the_panda(panda: Robot) -> None:
    on_panda_states(check_against_spec, panda, seed=3, count=5)


def check_jacobian(robot: Robot, q: np.ndarray, qd: np.ndarray, rng: np.random.Generator) -> None:
    tau_max = np.asarray(robot.torque_limits)
    _, nxt = references(robot, q, qd, rng)
    problem = PTRProblem.at(robot, q, qd, *nxt, SEED_KV, TS, tau_max)
    tau = rng.uniform(-1.0, 1.0, robot.n) * tau_max
    D = problem.jacobian(tau)
    step = 1e-4
    E = np.eye(robot.n) * step
    fd = np.column_stack([(problem.y(tau + e) - problem.y(tau - e)) / (2 * step) for e in E])
    np.testing.assert_allclose(D, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())
    g = D.T @ (problem.w * problem.y(tau)) + PTR_REGULARISATION * problem.w * (tau - problem.tau_c)
    np.testing.assert_allclose(problem.gradient(tau), g, rtol=0, atol=1e-14 * np.abs(g).max())


@given(regular_angles(), speeds(3))
def test_jacobian_is_the_finite_difference_on_the_3r(q: np.ndarray, qd: np.ndarray) -> None:
    check_jacobian(planar(), q, qd, np.random.default_rng(seed_of(qd)))


def test_jacobian_is_the_finite_difference_on_the_panda(panda: Robot) -> None:
    on_panda_states(check_jacobian, panda, seed=4, count=4)


def check_model(robot: Robot, q: np.ndarray, qd: np.ndarray, rng: np.random.Generator) -> None:
    """The polarised model is n(q₁, v), h(q₁, v) and y at velocities it was not built from."""
    _, nxt = references(robot, q, qd, rng)
    problem = PTRProblem.at(robot, q, qd, *nxt, SEED_KV, TS, np.asarray(robot.torque_limits))
    assert problem.G.shape == (robot.n,) * 3 and problem.Bh.shape == (robot.n, robot.n, robot.m)
    np.testing.assert_array_equal(problem.G, problem.G.transpose(1, 0, 2))
    for v in (rng.uniform(-3.0, 3.0, robot.n), problem.v(rng.uniform(-1.0, 1.0, robot.n) * problem.upper)):
        n1, h1, y = problem.model(v)
        n_want, h_want = robot.n_vec(problem.q1, v), robot.h(problem.q1, v)
        y_want = problem.P @ (problem.xdd1 - h_want + problem.K @ (n_want - problem.tau_c))
        for got, want in ((n1, n_want), (h1, h_want), (y, y_want)):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())
    tau = rng.uniform(-1.0, 1.0, robot.n) * problem.upper
    np.testing.assert_array_equal(problem.y(tau), problem.model(problem.v(tau))[2])


@given(regular_angles(), speeds(3))
def test_the_polarised_model_is_the_arms_terms_on_the_3r(q: np.ndarray, qd: np.ndarray) -> None:
    check_model(planar(), q, qd, np.random.default_rng(seed_of(q) + 1))


def test_the_polarised_model_is_the_arms_terms_on_the_panda(panda: Robot) -> None:
    on_panda_states(check_model, panda, seed=11, count=3)


def check_hessian_and_change(robot: Robot, q: np.ndarray, qd: np.ndarray, rng: np.random.Generator) -> None:
    """`hessian` is the central difference of `gradient` (exact up to O(step²): the gradient is a
    cubic), with the relaxed term too; `change(τ, s)` is φ(τ + s) − φ(τ) for moderate s, up to
    the rounding of φ itself."""
    _, nxt = references(robot, q, qd, rng)
    problem = PTRProblem.at(robot, q, qd, *nxt, SEED_KV, TS, np.asarray(robot.torque_limits))
    tau = rng.uniform(-1.0, 1.0, robot.n) * problem.upper
    step = 1e-3 * problem.upper.min()
    rho = relaxed_weight(problem.hessian(tau), problem.A)
    for weight in (0.0, rho):
        H = problem.hessian(tau, weight)
        E = np.eye(robot.n) * step
        fd = np.column_stack(
            [(problem.gradient(tau + e, weight) - problem.gradient(tau - e, weight)) / (2 * step) for e in E]
        )
        np.testing.assert_allclose(H, fd, rtol=0, atol=1e-6 * np.abs(H).max())
        np.testing.assert_array_equal(H, H.T)
    for size in (1e-3, 1e-2, 0.1, 0.5):
        s = size * rng.uniform(-1.0, 1.0, robot.n) * problem.upper
        for weight in (0.0, rho):
            before, after = problem.objective(tau, weight), problem.objective(tau + s, weight)
            change = problem.change(tau, s, weight)
            assert abs(change - (after - before)) <= 1e-13 * (abs(before) + abs(after))
            assert abs(change - (after - before)) <= 1e-6 * abs(change)


@given(regular_angles(), speeds(3))
def test_hessian_and_change_are_exact_on_the_3r(q: np.ndarray, qd: np.ndarray) -> None:
    check_hessian_and_change(planar(), q, qd, np.random.default_rng(seed_of(qd) + 2))


def test_hessian_and_change_are_exact_on_the_panda(panda: Robot) -> None:
    on_panda_states(check_hessian_and_change, panda, seed=12, count=3)


def test_the_change_is_exact_in_rational_arithmetic() -> None:
    """`change` against φ(τ + s) − φ(τ) of the same model in exact rationals (the difference of
    the two float values is off by ~1e-12 of it there)."""
    from fractions import Fraction

    arm, rng = planar(), np.random.default_rng(13)
    q, qd = Q0 + rng.uniform(-0.3, 0.3, 3), rng.uniform(-1.0, 1.0, 3)
    _, nxt = references(arm, q, qd, rng)
    p = PTRProblem.at(arm, q, qd, *nxt, SEED_KV, TS, np.asarray(arm.torque_limits))

    def phi(t: list[Fraction]) -> Fraction:
        R = [[Fraction(x) for x in row] for row in p.R]
        v = [
            Fraction(p.qd[i]) + sum(R[i][j] * (t[j] - Fraction(p.n_k[j])) for j in range(3)) for i in range(3)
        ]
        y = [
            Fraction(p.y0[k]) + sum(v[i] * v[j] * Fraction(p.G[i, j, k]) for i in range(3) for j in range(3))
            for k in range(3)
        ]
        u = [t[i] - Fraction(p.tau_c[i]) for i in range(3)]
        eps = Fraction(PTR_REGULARISATION)
        return sum(Fraction(p.w[k]) * (y[k] ** 2 + eps * u[k] ** 2) for k in range(3)) / 2

    for size in (1e-6, 1e-3, 0.1):
        tau = rng.uniform(-1.0, 1.0, 3) * p.upper
        s = size * rng.uniform(-1.0, 1.0, 3) * p.upper
        t = [Fraction(x) for x in tau]
        exact = float(phi([a + Fraction(b) for a, b in zip(t, s, strict=True)]) - phi(t))
        assert abs(p.change(tau, s) - exact) <= 1e-12 * abs(exact)


def draw_steps(
    robot: Robot, count: int, seed: int, speed: float = 1.0
) -> list[tuple[PTRProblem, PTRStep, np.ndarray]]:
    """`count` random states of `robot` (the Panda's near its ready pose) whose step kept the task:
    (problem, step, MTNB's guess)."""
    rng = np.random.default_rng(seed)
    ptr = PeakTorqueReduction.of(robot)
    found = []
    for _ in range(50 * count):
        if robot.n == 7:
            q, qd = panda_state(rng)
            qd *= speed
        else:
            q, qd = rng.uniform(-np.pi, np.pi, 3), rng.uniform(-speed, speed, 3)
            if np.linalg.svd(robot.J(q), compute_uv=False)[-1] < 0.05:
                continue
        ref, nxt = references(robot, q, qd, rng)
        step = ptr.step(robot, q, qd, ref, nxt)
        if step.stage == "qp":
            found.append((ptr.problem(robot, q, qd, nxt), step, ptr.guess(robot, q, qd, ref)))
        if len(found) == count:
            return found
    raise AssertionError(f"fewer than {count} states that keep the task")


def active_bounds(problem: PTRProblem, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    span = problem.upper - problem.lower
    return tau <= problem.lower + 1e-9 * span, tau >= problem.upper - 1e-9 * span


def check_kkt(
    problem: PTRProblem, step: PTRStep, g: np.ndarray | None = None, equalities: bool = True
) -> None:
    """g + Aᵀλ + μ = 0 (g = ∇φ = Dᵀ W y + ε W (τ − τ_c) unless given) with μ ≥ 0 at an active upper
    bound, μ ≤ 0 at an active lower one and no μ at an inactive bound; A τ = b; the limits held."""
    tau, w = step.tau, problem.w
    if g is None:
        y, D = problem.y(tau), problem.jacobian(tau)
        g = D.T @ (w * y) + PTR_REGULARISATION * w * (tau - problem.tau_c)
    at_lower, at_upper = active_bounds(problem, tau)
    active = at_lower | at_upper
    rows = problem.A if equalities else np.zeros((0, len(tau)))
    E = np.vstack((rows, np.eye(len(tau))[active]))
    multipliers = np.linalg.lstsq(E.T, -g, rcond=None)[0]
    terms = E.T * multipliers  # each constraint's share of the stationarity
    scale = max(np.abs(g).max(), np.abs(terms).max(initial=0.0))
    assert np.abs(g + terms.sum(axis=1)).max() <= 1e-8 * scale
    mu = np.zeros(len(tau))
    mu[active] = multipliers[len(rows) :]
    assert np.all(mu[at_upper] >= -1e-8 * scale)
    assert np.all(mu[at_lower] <= 1e-8 * scale)
    if equalities:
        assert np.abs(problem.A @ tau - problem.b).max() <= 1e-9 * (1 + np.abs(problem.b).max())
    assert np.all(problem.lower <= tau) and np.all(tau <= problem.upper)


def check_feasible(problem: PTRProblem, step: PTRStep) -> None:
    assert np.abs(problem.A @ step.tau - problem.b).max() <= 1e-9 * (1 + np.abs(problem.b).max())
    assert np.all(problem.lower <= step.tau) and np.all(step.tau <= problem.upper)
    np.testing.assert_allclose(
        problem.M @ step.qdd + problem.n_k, step.tau, rtol=0, atol=1e-10 * (1 + np.abs(step.tau).max())
    )


def free_torques(problem: PTRProblem, tau: np.ndarray) -> int:
    return int(np.sum(~np.logical_or(*active_bounds(problem, tau))))


def first_point(problem: PTRProblem, guess: np.ndarray) -> np.ndarray:
    """τ₁: the first Newton QP's answer from the guess, the first point on the task."""
    x = solve_qp(QPSolvers(), "qp", problem.qp(guess), guess)
    assert x is not None
    return x


def unfinished(problem: PTRProblem, step: PTRStep) -> bool:
    """A step the iterations did not finish, of the two kinds measured (not a KKT point there):
    at PTR_ITERATIONS, or ended because the Newton QP at its τ was not solved."""
    if step.iterations == PTR_ITERATIONS:
        return True
    return not step.converged and solve_qp(QPSolvers(), "qp", problem.qp(step.tau), step.tau) is None


def check_unfinished(problem: PTRProblem, step: PTRStep, guess: np.ndarray) -> None:
    """What holds at an unfinished step: within the limits, on the task, q̈ its torque's, and a merit
    not above that of τ₁ (every later iteration decreased it)."""
    check_feasible(problem, step)
    assert not step.converged
    before = problem.objective(first_point(problem, guess))
    assert problem.objective(step.tau) <= before + 1e-13 * abs(before)


#: unfinished steps measured (σ AᵀA in Q, PTR_ITERATIONS = 50):
#: - 3R, 10x limits: none of the 20 states of seed 5; 1 of the 12 of seed 7, whose second QP
#:   (feasible: τ₁ is on it) ProxSuite calls primal infeasible and `exact` from τ₁ reaches a
#:   singular KKT system; the step ends at τ₁, 0.74 (of 1 + ‖τ‖∞) from SLSQP's answer.
#: - Panda: 6 of the 12 states of seed 6 and 3 of the 10 of seed 8 stop at PTR_ITERATIONS: φ
#:   restricted to A τ = b has negative curvatures (~ -4e-6 against ε W ~ 2e-8), Q is shifted
#:   (μ ~ 1e-3) and the steps crawl towards the limits; their merit is 4e-4–3.5e-2 below τ₁'s,
#:   and SLSQP from the guess finds a lower one on 7 of the 9.
#: Every other step meets the KKT conditions and agrees with SLSQP.
UNFINISHED = {"3r-10x": 1, "panda-kkt": 6, "panda-slsqp": 3}


@pytest.mark.parametrize(("scale", "speed"), [(1.0, 1.0), (10.0, 0.3)])
def test_answer_meets_the_kkt_conditions_on_the_3r(scale: float, speed: float) -> None:
    """With the seed's limits one torque limit is active at nearly every state (the answer is a
    vertex: n − m = 1); with limits ten times wider at lower speeds, some answers are inside them.
    Every step is a KKT point."""
    steps = draw_steps(planar(scale), 20, seed=5, speed=speed)
    for problem, step, guess in steps:
        check_feasible(problem, step)
        check_kkt(problem, step)
        check_newton_qp(problem, guess)
    free = [free_torques(p, s.tau) for p, s, _ in steps]
    assert min(free) == 2 and (max(free) == 3 or scale == 1.0)


def test_answer_meets_the_kkt_conditions_on_the_panda(panda: Robot) -> None:
    """Every step that ends before PTR_ITERATIONS is a converged KKT point; those at the limit (6 of
    the 12, see UNFINISHED) are within the limits, on the task and below τ₁'s merit."""
    steps = draw_steps(panda, 12, seed=6)
    free, at_limit = set(), 0
    for problem, step, guess in steps:
        if step.iterations == PTR_ITERATIONS:
            check_unfinished(problem, step, guess)
            at_limit += 1
            continue
        assert step.converged
        check_feasible(problem, step)
        check_kkt(problem, step)
        free.add(free_torques(problem, step.tau))
    assert at_limit <= UNFINISHED["panda-kkt"] and free == {3, 4}


@pytest.mark.parametrize(("scale", "speed"), [(1.0, 1.0), (10.0, 0.3)])
def test_every_step_keeps_the_task_and_the_limits_on_the_3r(scale: float, speed: float) -> None:
    """Every step is within the limits and on the task, whether or not it converged; one that
    ends on the step test is a KKT point."""
    check_steps(draw_steps(planar(scale), 20, seed=5, speed=speed))


def test_every_step_keeps_the_task_and_the_limits_on_the_panda(panda: Robot) -> None:
    check_steps(draw_steps(panda, 12, seed=6))


def check_steps(steps: list[tuple[PTRProblem, PTRStep, np.ndarray]]) -> None:
    for problem, step, _ in steps:
        check_feasible(problem, step)
        assert 1 <= step.iterations <= PTR_ITERATIONS
        if step.converged:
            check_kkt(problem, step)
    assert any(s.converged for _, s, _ in steps)


def independent_optimum(problem: PTRProblem, start: np.ndarray) -> np.ndarray:
    """SciPy's SLSQP on φ with A τ = b and the limits, from `start`."""
    from scipy.optimize import Bounds, minimize

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = minimize(
            problem.objective,
            start,
            jac=problem.gradient,
            method="SLSQP",
            bounds=Bounds(problem.lower, problem.upper),
            constraints=[
                {"type": "eq", "fun": lambda t: problem.A @ t - problem.b, "jac": lambda t: problem.A}
            ],
            options={"ftol": 1e-16, "maxiter": 1000},
        )
    return np.asarray(result.x)


@pytest.mark.parametrize(("scale", "speed"), [(1.0, 1.0), (10.0, 0.3)])
def test_an_independent_solver_finds_the_same_torque_on_the_3r(scale: float, speed: float) -> None:
    """SLSQP from mid-range finds every step's torque, but at the 10x limits for the one unfinished
    step (a later QP not solved, see UNFINISHED), which holds what an unfinished step holds."""
    checked, left = set(), 0
    for problem, step, guess in draw_steps(planar(scale), 12, seed=7, speed=speed):
        if unfinished(problem, step):
            check_unfinished(problem, step, guess)
            left += 1
            continue
        other = independent_optimum(problem, problem.tau_c)  # from mid-range
        np.testing.assert_allclose(other, step.tau, rtol=0, atol=1e-6 * (1 + np.abs(step.tau).max()))
        checked.add(free_torques(problem, step.tau))
    assert checked == ({2} if scale == 1.0 else {2, 3})
    assert left <= (0 if scale == 1.0 else UNFINISHED["3r-10x"])


def test_an_independent_solver_finds_the_same_torque_on_the_panda(panda: Robot) -> None:
    """SLSQP from the guess finds the torque of every step that ends before PTR_ITERATIONS (3 of the
    10 reach it, see UNFINISHED, and hold what an unfinished step holds)."""
    checked, at_limit = [], 0
    for problem, step, guess in draw_steps(panda, 10, seed=8):
        if step.iterations == PTR_ITERATIONS:
            check_unfinished(problem, step, guess)
            at_limit += 1
            continue
        other = independent_optimum(problem, np.clip(guess, problem.lower, problem.upper))
        np.testing.assert_allclose(other, step.tau, rtol=0, atol=1e-6 * (1 + np.abs(step.tau).max()))
        assert problem.objective(step.tau) <= problem.objective(other) + 1e-12
        checked.append(free_torques(problem, step.tau))
    assert at_limit <= UNFINISHED["panda-slsqp"] and set(checked) == {3, 4}


def check_shift(Q: np.ndarray, H: np.ndarray, w: np.ndarray) -> float:
    """Q = H + μ W with μ = 0 or ε 10^j (j ≥ 1), and Q positive definite; returns μ."""
    shift = float((Q - H)[0, 0] / w[0])
    np.testing.assert_allclose(Q, H + shift * np.diag(w), rtol=0, atol=1e-15 * np.abs(H).max())
    if shift:
        j = math.log10(shift / PTR_REGULARISATION)
        assert j == pytest.approx(round(j), abs=1e-9) and round(j) >= 1
    np.linalg.cholesky(Q)
    return shift


def check_newton_qp(problem: PTRProblem, tau: np.ndarray) -> None:
    """The unrelaxed QP at τ (`mintorque.schemes.ptr`): Q = H + σ AᵀA (+ μ W) with
    σ = 10 n max(max|H|, ε max w) / max|A|², r = g − (H + μ W) τ − σ Aᵀ b, and the task's rows as its
    equalities."""
    qp, H, g = problem.qp(tau), problem.hessian(tau), problem.gradient(tau)
    A, b, n = problem.A, problem.b, len(tau)
    sigma = 10 * n * max(np.abs(H).max(), PTR_REGULARISATION * problem.w.max()) / np.abs(A).max() ** 2
    base = H + sigma * A.T @ A
    shift = check_shift(qp.Q, base, problem.w)
    r = g - (H + shift * np.diag(problem.w)) @ tau - sigma * A.T @ b
    np.testing.assert_allclose(qp.r, r, rtol=0, atol=1e-12 * np.abs(r).max())
    np.testing.assert_array_equal(qp.A, A)
    np.testing.assert_array_equal(qp.b, b)


def check_relaxed(arm: PlanarArm, q: np.ndarray, qd: np.ndarray, ref: TaskReference, nxt: tuple) -> int:
    """The step minimises the relaxed merit φ + ½ ρ ‖A τ − b‖² over the limits (ρ = SLACK_WEIGHT
    max(1, max|Q₀|) / max|A|², Q₀ the first Newton QP's, σ AᵀA included): its KKT conditions, and
    L-BFGS-B from mid-range. Returns the torques inside their limits."""
    from scipy.optimize import Bounds, minimize

    ptr = PeakTorqueReduction.of(arm)
    step = ptr.step(arm, q, qd, ref, nxt)
    problem = ptr.problem(arm, q, qd, nxt)
    tau_max = np.asarray(arm.torque_limits)
    assert step.stage == "relaxed" and step.relaxed and step.converged
    assert np.all(np.abs(step.tau) <= tau_max)
    assert step.slack > 1e-6 and step.slack == pytest.approx(problem.residual(step.tau), rel=1e-12)
    np.testing.assert_allclose(arm.M(q) @ step.qdd + arm.n_vec(q, qd), step.tau, rtol=0, atol=1e-12)
    guess = ptr.guess(arm, q, qd, ref)
    first = problem.qp(guess)  # H₀ + σ AᵀA, shifted as needed
    check_newton_qp(problem, guess)
    rho = SLACK_WEIGHT * max(1.0, float(np.abs(first.Q).max())) / float(np.abs(problem.A).max()) ** 2
    assert relaxed_weight(first.Q, problem.A) == pytest.approx(rho, rel=1e-15)
    relaxed = problem.qp(guess, rho)  # H₀ + ρ AᵀA, with its own shift
    assert relaxed.A.shape == (0, 3)
    H = problem.hessian(guess) + rho * problem.A.T @ problem.A
    np.testing.assert_allclose(problem.hessian(guess, rho), H, rtol=0, atol=1e-15 * np.abs(H).max())
    check_shift(relaxed.Q, H, problem.w)  # no σ in the relaxed stage
    r = problem.gradient(guess, rho) - relaxed.Q @ guess
    np.testing.assert_allclose(relaxed.r, r, rtol=0, atol=1e-12 * np.abs(r).max())

    def merit(t: np.ndarray) -> float:
        s = problem.A @ t - problem.b
        return problem.objective(t) + 0.5 * rho * float(s @ s)

    def gradient(t: np.ndarray) -> np.ndarray:
        return problem.gradient(t) + rho * problem.A.T @ (problem.A @ t - problem.b)

    check_kkt(problem, step, gradient(step.tau), equalities=False)
    other = minimize(
        merit,
        np.zeros(3),
        jac=gradient,
        method="L-BFGS-B",
        bounds=Bounds(-tau_max, tau_max),
        options={"ftol": 1e-15},
    )
    np.testing.assert_allclose(other.x, step.tau, rtol=0, atol=1e-6 * tau_max.max())
    return free_torques(problem, step.tau)


def test_limits_that_cannot_keep_the_task_relax_it() -> None:
    """At 1e-3 of the seed's limits the task cannot hold: every torque at a limit."""
    arm = planar(1e-3)
    q, qd = Q0 + 0.1, np.array([0.5, -0.3, 0.8])
    ref, nxt = references(arm, q, qd, np.random.default_rng(9))
    assert check_relaxed(arm, q, qd, ref, nxt) == 0


def test_a_relaxed_step_with_a_free_torque_minimises_the_relaxed_merit() -> None:
    """At 0.3 of the seed's limits some relaxed answers keep a torque inside its limits."""
    arm, rng = planar(0.3), np.random.default_rng(0)
    ptr = PeakTorqueReduction.of(arm)
    for _ in range(30):
        q, qd = Q0 + rng.uniform(-0.3, 0.3, 3), rng.uniform(-1.0, 1.0, 3)
        ref, nxt = references(arm, q, qd, rng)
        step = ptr.step(arm, q, qd, ref, nxt)
        if step.relaxed and np.any(np.abs(step.tau) < np.asarray(arm.torque_limits) * (1 - 1e-9)):
            assert check_relaxed(arm, q, qd, ref, nxt) >= 1
            return
    raise AssertionError("no relaxed step with a torque inside its limits")


def test_the_loop_adaptor_reads_the_task_at_the_next_sample() -> None:
    """A short line, run through the loop: each step is PTR's step with the reference of
    t_{k+1} = (k + 1) T_s, and every torque is within the limits."""
    arm = PlanarArm.seed()
    task = LineTask.from_start(arm.f(Q0), (1.0, 1.0), 0.002, math.sqrt(2.0))
    ptr = PeakTorqueReduction.of(arm)
    controller = ptr.on(arm, task)
    run = simulate(arm, task, Scheme("MTNB"), Q0, controller=controller)
    assert not run.diverged and controller.k == len(run.t) > 40
    assert np.all(np.abs(run.tau) <= np.asarray(PAPER_TORQUE_LIMITS))
    assert controller.iterations == sum(controller.history) >= len(run.t)
    for k in (0, 7, len(run.t) - 1):
        ref = task.reference(run.t[k])
        step = ptr.step(arm, run.q[k], run.qd[k], ref, task.desired((k + 1) * TS))
        np.testing.assert_allclose(run.tau[k], step.tau, rtol=0, atol=1e-12)
        wrong = ptr.step(arm, run.q[k], run.qd[k], ref, task.desired(k * TS))
        assert np.abs(wrong.tau - step.tau).max() > 1e-9


@pytest.fixture(scope="module")
def long_run() -> tuple[Run, PTRController]:
    """The seed's long path in closed loop (about 7 s: 1823 steps), shared by the slow tests."""
    arm = PlanarArm.seed()
    task = LineTask.seed("long", arm.f(Q0))
    controller = PeakTorqueReduction.of(arm).on(arm, task)
    return simulate(arm, task, Scheme("MTNB"), Q0, controller=controller), controller


@pytest.mark.slow
def test_long_path_in_closed_loop_keeps_the_limits(long_run: tuple[Run, PTRController]) -> None:
    run, controller = long_run
    assert not run.diverged and len(run.t) == controller.k == 1823
    excess = np.abs(run.tau) - np.asarray(PAPER_TORQUE_LIMITS)
    assert excess.max() <= 0.0
    assert excess.max() > -1e-9  # a limit was reached
    assert run.metrics()["peak_tracking_error"] < 1e-3
    assert max(controller.history) < PTR_ITERATIONS  # every step ends before the iteration limit
    assert np.median(controller.history) == 2  # a vertex: the second Newton step is zero


#: with ProxSuite's default infeasibility tolerance (1e-4) it called the first QP of 27 of the 1823
#: steps (1562–1588) infeasible, though the task holds there with every torque 0.35 of its range
#: inside its limits; PTR's QPs are solved with PTR_INFEASIBLE = 1e-12
@pytest.mark.slow
def test_long_path_keeps_the_task_at_every_step(long_run: tuple[Run, PTRController]) -> None:
    run, controller = long_run
    assert controller.relaxed == 0 and "relaxed_steps" not in run.extra


def test_gravity_compensation_changes_only_the_guess(panda: Robot) -> None:
    rng = np.random.default_rng(10)
    plain, compensated = (
        PeakTorqueReduction.of(panda),
        PeakTorqueReduction.of(panda, gravity_compensation=True),
    )
    checked = 0
    for _ in range(10):
        q, qd = panda_state(rng)
        ref, nxt = references(panda, q, qd, rng)
        a, b = plain.step(panda, q, qd, ref, nxt), compensated.step(panda, q, qd, ref, nxt)
        assert np.abs(plain.guess(panda, q, qd, ref) - compensated.guess(panda, q, qd, ref)).max() > 1e-3
        if a.converged and b.converged:
            np.testing.assert_allclose(a.tau, b.tau, rtol=0, atol=1e-9 * (1 + np.abs(a.tau).max()))
            checked += 1
        if checked == 2:
            return
    raise AssertionError("fewer than two states where both steps converged")


def test_without_torque_limits_ptr_is_refused() -> None:
    with pytest.raises(ConfigError) as error:
        PeakTorqueReduction.of(PlanarArm.uniform(3))
    assert str(error.value) == NEEDS_LIMITS
    with pytest.raises(ConfigError, match=r"^control\.method: PTR keeps the torque limits"):
        PeakTorqueReduction.of(PlanarArm.uniform(3, torque_limits=(54.0, math.inf, 6.0)))
    arm = PlanarArm.uniform(3)
    with pytest.raises(ConfigError, match=r"^control\.method: PTR keeps the torque limits"):
        PeakTorqueReduction().on(arm, LineTask.seed("short", arm.f(Q0)))


@pytest.mark.parametrize("kv", [-1.0, math.nan, math.inf])
def test_a_bad_kv_is_refused(kv: float) -> None:
    with pytest.raises(ConfigError) as error:
        PeakTorqueReduction.of(PlanarArm.seed(), kv=kv)
    assert str(error.value) == f"control.kv: must be finite and non-negative, got {kv}"
    assert "\n" not in str(error.value)
