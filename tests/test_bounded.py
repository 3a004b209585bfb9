"""Bounded schemes: the paper's torque limits kept, the task kept where it can be, and the QP right."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mintorque import LineTask, PlanarArm, Scheme, simulate
from mintorque.cli import run as cli
from mintorque.robots.planar import PAPER_TORQUE_LIMITS
from mintorque.schemes.bounded import BoundedScheme

Q0 = np.radians([-45.0, 135.0, -135.0])


def bounded_run(
    method: str, path: str, limits: tuple[float, ...] = PAPER_TORQUE_LIMITS, damping: float = 0.0
):
    arm = PlanarArm.uniform(3, torque_limits=limits)
    scheme = Scheme(method, damping=damping)
    bounded = BoundedScheme.of(scheme, arm)
    task = LineTask.seed(path, arm.f(Q0))
    return simulate(arm, task, scheme, Q0, controller=bounded.on(arm))


@pytest.mark.slow  # a second or more
@pytest.mark.parametrize("method", ["MTN", "MBP"])
def test_long_path_keeps_the_paper_limits_and_the_line(method: str) -> None:
    run = bounded_run(method, "long")
    assert not run.diverged
    excess = np.abs(run.tau) - np.asarray(PAPER_TORQUE_LIMITS)
    assert excess.max() <= 1e-6
    assert excess.max() > -1e-6  # a limit was reached: the bounds were active
    assert "relaxed_steps" not in run.extra
    assert run.metrics()["peak_tracking_error"] < 1e-3


def test_inactive_bounds_give_the_unbounded_scheme() -> None:
    arm = PlanarArm.seed()
    bounded = bounded_run("MBP", "short")  # the short path stays inside the limits
    free = simulate(arm, LineTask.seed("short", arm.f(Q0)), Scheme("MBP"), Q0)
    np.testing.assert_allclose(bounded.tau, free.tau, rtol=0, atol=1e-8)
    np.testing.assert_allclose(bounded.q, free.q, rtol=0, atol=1e-8)


def test_qp_step_is_the_constrained_optimum() -> None:
    """At an active step, ProxSuite's answer solves the KKT system of its active set."""
    arm = PlanarArm.seed()
    run = bounded_run("MBP", "long")
    limits = np.asarray(PAPER_TORQUE_LIMITS)
    k = int(np.argmax(np.any(np.abs(run.tau) >= limits - 1e-9, axis=1)))
    q, qd = run.q[k], run.qd[k]
    scheme = Scheme("MBP")
    task = LineTask.seed("long", arm.f(Q0))
    ref = task.reference(run.t[k], scheme.horizon)
    step = BoundedScheme.of(scheme, arm).step(arm, q, qd, ref)
    assert step.stage == "qp"
    p = scheme.problem(arm, q, qd, ref)
    M, n_k = arm.M(q), arm.n_vec(q, qd)
    active = np.flatnonzero(np.abs(step.tau) >= limits - 1e-7)
    C = np.zeros((len(active), p.Q.shape[0]))
    C[:, :3] = M[active]
    rhs = np.sign(step.tau[active]) * limits[active] - n_k[active]
    E = np.vstack((p.A, C))
    K = np.block([[p.Q, E.T], [E, np.zeros((len(E), len(E)))]])
    sol = np.linalg.solve(K, np.concatenate((-p.r, p.b, rhs)))
    np.testing.assert_allclose(step.qdd, sol[:3], rtol=1e-6, atol=1e-6)
    multipliers = sol[p.Q.shape[0] + p.A.shape[0] :]
    # with Q z + r + Eᵀν = 0, an active upper bound has ν ≥ 0 and an active lower bound ν ≤ 0
    assert np.all(multipliers * np.sign(step.tau[active]) >= -1e-9)


@pytest.mark.slow  # a second or more
def test_impossible_limits_relax_the_task_and_keep_the_limits() -> None:
    tight = (5.0, 3.0, 1.0)
    run = bounded_run("MBP", "long", tight)
    assert np.all(np.abs(run.tau) <= np.asarray(tight) + 1e-6)
    assert len(run.extra["relaxed_steps"]) > 0
    assert run.metrics()["peak_tracking_error"] > 1e-3  # the line could not be kept


@pytest.mark.slow  # a second or more
def test_cli_bounded(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    exp = tmp_path / "b.toml"
    exp.write_text('[robot]\ntorque_limits = "paper"\n[control]\nmethod = "MBP"\nbounded = true\n')
    assert cli(["simulate", str(exp), "--out", str(tmp_path / "out")]) == 0
    header, row = (tmp_path / "out" / "metrics.csv").read_text().splitlines()
    values = dict(zip(header.split(","), row.split(","), strict=True))
    assert values["bounded"] == "True" and values["relaxed_steps"] == "0"
    assert float(values["peak_torque_j2"]) <= 24.0 + 1e-6
    bad = tmp_path / "bad.toml"
    bad.write_text(
        '[robot]\nlinks = 4\nq0_deg = [10, 20, 30, 40]\n[task]\npath = "line"\nlength = 0.2\n'
        "[control]\nbounded = true\n"
    )
    assert cli(["simulate", str(bad), "--out", str(tmp_path / "bad")]) == 2
    assert "control.bounded: needs robot.torque_limits" in capsys.readouterr().err


def test_bounded_scheme_rejects_bad_limits() -> None:
    from mintorque.exceptions import ConfigError

    with pytest.raises(ConfigError):
        PlanarArm.uniform(3, torque_limits=(1.0, -1.0, 1.0))
    with pytest.raises(ConfigError, match="no torque, velocity or position limits"):
        BoundedScheme.of(Scheme("MBP"), PlanarArm.uniform(3))


def test_the_bounded_lq_problem_is_solved_to_its_conditions() -> None:
    """`BoundedLQ` through `QPSolvers`: with the bounds inactive the closed form of the same LQ
    problem; with them active, the task and every bound hold, and the cost is no higher than at
    any feasible point near the solution; an infeasible task relaxed keeps its bounds."""
    from mintorque.schemes.lq import BoundedLQ, LQProblem, QPSettings, QPSolvers, solve

    rng = np.random.default_rng(4)
    nz, me = 6, 2
    G = rng.normal(size=(nz, nz))
    H, g = G @ G.T + np.eye(nz), rng.normal(size=nz)
    A, b = rng.normal(size=(me, nz)), rng.normal(size=me)
    free = solve(LQProblem(H, g, A, b))
    solvers, settings = QPSolvers(), QPSettings("test")
    wide = BoundedLQ(H, g, A, b, np.eye(nz), -np.full(nz, 1e3), np.full(nz, 1e3))
    z, _ = solvers.solve(wide, settings)
    np.testing.assert_allclose(z, free, atol=1e-7)
    limit = 0.5 * np.abs(free).max()  # the closed form leaves these bounds
    tight = BoundedLQ(H, g, A, b, np.eye(nz), -np.full(nz, limit), np.full(nz, limit))
    solution = solvers.solve(tight, settings)
    assert solution is not None
    z = solution[0]
    assert tight.residual(z) < 1e-8 and tight.violation(z) < 1e-8
    assert tight.violation(free) > 0.1
    cost = 0.5 * z @ H @ z + g @ z
    null = np.linalg.svd(A)[2][me:].T  # moves that keep A z = b
    for _ in range(50):
        trial = z + null @ rng.normal(scale=1e-3, size=nz - me)
        if tight.violation(trial) == 0.0:
            assert 0.5 * trial @ H @ trial + g @ trial >= cost - 1e-12
    impossible = BoundedLQ(H, g, A, 1e3 * b, np.eye(nz), -np.full(nz, limit), np.full(nz, limit))
    assert solvers.solve(impossible, settings) is None
    relaxed = impossible.relaxed()
    assert relaxed.A.shape == (0, nz)
    solution = solvers.solve(relaxed, QPSettings("relaxed", eps_rel=1e-10, max_iter=10_000))
    assert solution is not None and relaxed.violation(solution[0]) < 1e-8
