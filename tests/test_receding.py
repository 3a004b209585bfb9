"""The receding-horizon controller: its linearisation, its QP, its closed loop and its optimum."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mintorque import PlanarArm
from mintorque.exceptions import ConfigError
from mintorque.optimum.chain_model import error_parameters
from mintorque.optimum.receding import (
    HorizonProblem,
    Linearization,
    RecedingController,
    RecedingHorizon,
    receding_origin,
    solve_qp,
)
from mintorque.schemes.objectives import Weighting
from mintorque.simulation import simulate
from mintorque.tasks.line import LineTask

Q0 = np.radians([-45.0, 135.0, -135.0])
finite = {"allow_nan": False, "allow_infinity": False}
KNOTS = 5


def seed_task(path: str = "short") -> LineTask:
    return LineTask.seed(path, PlanarArm.seed().f(Q0))


_problems: dict[tuple[Weighting, str, bool], HorizonProblem] = {}


def problem(
    weighting: Weighting = Weighting.I, terminal: str = "free", bounds: bool = False
) -> HorizonProblem:
    """A small horizon (5 knots of 25 ms) on the seed's arm and short path, built once."""
    key = (weighting, terminal, bounds)
    if key not in _problems:
        controller = RecedingHorizon(
            weighting, knots=KNOTS, terminal=terminal, torque_bounds=bounds, damping=2.0
        )
        _problems[key] = HorizonProblem(PlanarArm.seed(), seed_task(), controller)
    return _problems[key]


def states() -> st.SearchStrategy[tuple[np.ndarray, np.ndarray, np.ndarray, float]]:
    """(q_0 near the seed's start, q̇_0, a plan U, a solve time t_s)."""
    return st.tuples(
        arrays(np.float64, 3, elements=st.floats(-0.3, 0.3, **finite)),
        arrays(np.float64, 3, elements=st.floats(-1.0, 1.0, **finite)),
        arrays(np.float64, (KNOTS, 3), elements=st.floats(-3.0, 3.0, **finite)),
        st.floats(0.0, 1.0, **finite),
    )


def well_posed(p: HorizonProblem, U: np.ndarray, q0: np.ndarray, qd0: np.ndarray) -> bool:
    """Every knot (and the rest knot) far enough from a singularity of J for the checks."""
    q, _ = _knots(p, U, q0, qd0)
    return all(np.linalg.svd(p.robot.J(q_j), compute_uv=False)[-1] > 0.05 for q_j in q)


def _knots(
    p: HorizonProblem, U: np.ndarray, q0: np.ndarray, qd0: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    dt = p.controller.spacing
    q, qd = [q0], [qd0]
    for u in U:
        q.append(q[-1] + dt * qd[-1] + 0.5 * dt**2 * u)
        qd.append(qd[-1] + dt * u)
    return np.array(q), np.array(qd)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("knots", 1),
        ("knots", 201),
        ("knots", 2.5),
        ("spacing", 0.0),
        ("spacing", float("nan")),
        ("spacing", 1e-4),
        ("resolve_every", 0),
        ("resolve_every", 10_000),
        ("iterations", 0),
        ("first_iterations", True),
        ("terminal", "stop"),
        ("damping", -1.0),
        ("kp", float("inf")),
        ("ts", 0.0),
        ("weighting", "B"),
        ("torque_bounds", "yes"),
    ],
)
def test_settings_are_checked(field: str, value: object) -> None:
    with pytest.raises(ConfigError, match=f"control.{field}") as raised:
        RecedingHorizon(**{field: value})  # type: ignore[arg-type]
    assert "\n" not in str(raised.value)


def test_defaults_and_label() -> None:
    c = RecedingHorizon(Weighting.Minv, terminal="rest")
    assert c.every == 25 and c.knots == 20 and c.iterations == 1
    assert c.label() == "RH W=M⁻¹ H=20×25ms rest"
    origin = receding_origin(c)
    assert origin.method == "RH" and origin.weighting is Weighting.Minv and origin.rest


@given(states(), st.sampled_from(["free", "rest"]))
def test_linearization_matches_finite_differences(state: tuple, terminal: str) -> None:
    dq, qd0, U, t_s = state
    q0 = Q0 + dq
    p = problem(Weighting.I, terminal)
    assume(well_posed(p, U, q0, qd0))
    t_s = p.task.duration - 0.05 if terminal == "rest" else t_s  # the rest rows apply
    knot = p.rest_knot(t_s)
    assert (knot is not None) == (terminal == "rest")
    lin = p.linearize(U, q0, qd0, t_s)
    Zbar = None
    if knot is not None:
        Zbar = np.linalg.svd(p.robot.J(lin.q[knot]))[2][p.robot.m :].T  # the same null space
        lin = p.linearize(U, q0, qd0, t_s, Zbar=Zbar)
    eps = 1e-6
    u = U.ravel()
    for i in range(u.size):
        step = np.zeros(u.size)
        step[i] = eps
        plus = p.linearize((u + step).reshape(U.shape), q0, qd0, t_s, rest_knot=knot, Zbar=Zbar)
        minus = p.linearize((u - step).reshape(U.shape), q0, qd0, t_s, rest_knot=knot, Zbar=Zbar)
        scale = 1.0 + np.abs(lin.JR).max()
        np.testing.assert_allclose((plus.R - minus.R) / (2 * eps), lin.JR[:, i], atol=1e-6 * scale)
        np.testing.assert_allclose((plus.C - minus.C) / (2 * eps), lin.JC[:, i], atol=1e-6 * scale)


@given(states(), st.sampled_from([Weighting.I, Weighting.Minv, Weighting.Minv2]))
def test_residual_is_the_weighted_torque(state: tuple, weighting: Weighting) -> None:
    """‖R_j‖² = ω_j Δ (τ_j − τ_D,j)ᵀ W(M_j) (τ_j − τ_D,j), C_j the task constraint, from the robot."""
    dq, qd0, U, t_s = state
    q0 = Q0 + dq
    p = problem(weighting)
    assume(well_posed(p, U, q0, qd0))
    lin = p.linearize(U, q0, qd0, t_s)
    robot, c = p.robot, p.controller
    q, qd = _knots(p, U, q0, qd0)
    np.testing.assert_allclose(lin.q, q, atol=1e-12)
    scheme = c.scheme()
    omega = p.knot_weights(t_s)
    for j in range(KNOTS):
        M = robot.M(q[j])
        r = robot.tau(q[j], qd[j], U[j]) + c.damping * M @ qd[j]
        expected = omega[j] * c.spacing * r @ weighting.W(M) @ r
        R_j = lin.R[3 * j : 3 * j + 3]
        assert R_j @ R_j == pytest.approx(expected, rel=1e-9, abs=1e-12)
        ref = p.task.reference(t_s + j * c.spacing)
        b = scheme.task_rhs(robot, q[j], qd[j], ref)
        np.testing.assert_allclose(lin.C[2 * j : 2 * j + 2], robot.J(q[j]) @ U[j] - b, atol=1e-9)


def dense_kkt(lin: Linearization) -> tuple[np.ndarray, np.ndarray]:
    """δ and λ from [[J_Rᵀ J_R, J_Cᵀ], [J_C, 0]] (δ, λ) = (−J_Rᵀ R̄, −C̄)."""
    nz, rows = lin.JR.shape[1], lin.JC.shape[0]
    K = np.block([[lin.JR.T @ lin.JR, lin.JC.T], [lin.JC, np.zeros((rows, rows))]])
    x = np.linalg.solve(K, np.concatenate((-lin.JR.T @ lin.R, -lin.C)))
    return x[:nz], x[nz:]


def check_kkt(lin: Linearization, delta: np.ndarray, lam: np.ndarray) -> None:
    gradient = lin.JR.T @ (lin.R + lin.JR @ delta)
    scale = 1.0 + np.abs(lin.JR.T @ lin.R).max() + np.abs(lin.JC.T @ lam).max()
    np.testing.assert_allclose(gradient + lin.JC.T @ lam, 0.0, atol=1e-8 * scale)
    np.testing.assert_allclose(lin.JC @ delta, -lin.C, atol=1e-9 * (1.0 + np.abs(lin.C).max()))


@given(
    states(),
    st.sampled_from([Weighting.I, Weighting.Minv, Weighting.Minv2]),
    st.sampled_from(["free", "rest"]),
)
def test_qp_solve_equals_the_dense_kkt_solution(state: tuple, weighting: Weighting, terminal: str) -> None:
    dq, qd0, U, t_s = state
    q0 = Q0 + dq
    p = problem(weighting, terminal)
    assume(well_posed(p, U, q0, qd0))
    if terminal == "rest":
        t_s = p.task.duration - 0.06
    lin = p.linearize(U, q0, qd0, t_s)
    sol = solve_qp(lin)
    delta, lam = dense_kkt(lin)
    np.testing.assert_allclose(sol.delta, delta, rtol=1e-7, atol=1e-7 * (1.0 + np.abs(delta).max()))
    np.testing.assert_allclose(sol.multipliers, lam, rtol=1e-6, atol=1e-6 * (1.0 + np.abs(lam).max()))
    check_kkt(lin, sol.delta, sol.multipliers)


@given(st.integers(2, 12), st.integers(1, 6), st.integers(0, 2**32 - 1))
def test_qp_solve_on_random_problems(size: int, rows: int, seed: int) -> None:
    assume(rows <= size)
    rng = np.random.default_rng(seed)
    JR = rng.normal(size=(size, size)) + 3 * np.eye(size)
    JC = rng.normal(size=(rows, size))
    assume(np.linalg.cond(JR) < 1e6 and np.linalg.svd(JC, compute_uv=False)[-1] > 1e-3)
    lin = Linearization(
        rng.normal(size=size), JR, rng.normal(size=rows), JC, np.zeros((1, 1)), np.zeros((1, 1))
    )
    sol = solve_qp(lin)
    delta, lam = dense_kkt(lin)
    np.testing.assert_allclose(sol.delta, delta, atol=1e-8 * (1.0 + np.abs(delta).max()))
    np.testing.assert_allclose(sol.multipliers, lam, atol=1e-7 * (1.0 + np.abs(lam).max()))
    check_kkt(lin, sol.delta, sol.multipliers)


@given(states())
def test_bounded_step_keeps_the_linearised_torque_limits(state: tuple) -> None:
    dq, qd0, U, t_s = state
    q0 = Q0 + dq
    p = problem(Weighting.I, "free", bounds=True)
    assume(well_posed(p, U, q0, qd0))
    lin = p.linearize(U, q0, qd0, t_s)
    assert lin.tau is not None and lin.Jtau is not None
    sol = p.step(lin)
    if not sol.bounded:  # the unbounded step keeps them, or the QP is infeasible and the task is kept
        free = solve_qp(lin)
        np.testing.assert_allclose(sol.delta, free.delta)
        return
    limits = np.tile(np.asarray(p.robot.torque_limits), KNOTS)
    assert np.all(np.abs(lin.tau + lin.Jtau @ sol.delta) <= limits * (1 + 1e-6))
    np.testing.assert_allclose(lin.JC @ sol.delta, -lin.C, atol=1e-7 * (1.0 + np.abs(lin.C).max()))


@pytest.mark.slow  # a second or more
@pytest.mark.parametrize(
    "controller",
    [
        RecedingHorizon(),
        RecedingHorizon(Weighting.Minv, terminal="rest", damping=10.0),
        RecedingHorizon(Weighting.Minv2, knots=10, spacing=0.05, iterations=2),
    ],
    ids=lambda c: c.label(),
)
def test_closed_loop_tracks_the_short_path(controller: RecedingHorizon) -> None:
    robot = PlanarArm.seed()
    stepper = RecedingController(robot, seed_task(), controller)
    run = stepper.run(Q0)
    with pytest.raises(RuntimeError, match="make a new one"):  # its plan and counts are this run's
        stepper.run(Q0)
    metrics = run.metrics()
    assert not metrics["diverged"]
    assert run.samples == round(seed_task().duration / controller.ts) + 1
    assert metrics["peak_tracking_error"] < 1e-3
    assert run.origin.method == "RH" and run.origin.label == controller.label()
    if controller.rest:
        assert metrics["final_joint_speed"] < 0.05


def test_the_loop_given_the_controller_makes_the_controllers_run() -> None:
    """`RecedingController.run` is the one closed loop with the controller in it: its `finish`
    makes the run a receding horizon's there too (origin method "RH", the solves in its extra)."""
    robot, task = PlanarArm.seed(), seed_task()
    horizon = RecedingHorizon(Weighting.Minv2, knots=10, spacing=0.05, iterations=2)
    mine = RecedingController(robot, task, horizon).run(Q0)
    stepper = RecedingController(robot, task, horizon)
    loop = simulate(robot, task, stepper.scheme, Q0, controller=stepper)
    assert loop.origin == mine.origin and loop.origin.method == "RH"
    np.testing.assert_array_equal(loop.tau, mine.tau)
    assert loop.extra["solves"] == mine.extra["solves"] > 0 and "preview_mean" not in loop.extra
    with pytest.raises(RuntimeError, match="make a new one"):  # the loop again with the same controller
        simulate(robot, task, stepper.scheme, Q0, controller=stepper)


@pytest.mark.slow  # a second or more
def test_closed_loop_keeps_the_torque_limits() -> None:
    robot = PlanarArm.uniform(3, 10.0, 1.0, torque_limits=(30.0, 12.0, 3.0))
    free = RecedingController(robot, seed_task(), RecedingHorizon()).run(Q0)
    limits = np.asarray(robot.torque_limits)
    assert np.any(np.abs(free.tau) > limits)  # the limits matter on this path
    run = RecedingController(robot, seed_task(), RecedingHorizon(torque_bounds=True)).run(Q0)
    metrics = run.metrics()
    assert not metrics["diverged"] and metrics["peak_tracking_error"] < 1e-3
    assert np.all(np.abs(run.tau) <= limits * (1 + 1e-6))
    assert run.origin.bounded


def ipopt_horizon(p: HorizonProblem, rest: bool) -> float:
    """The same discretised horizon problem from rest at Q0, t_s = 0, transcribed independently
    (the torque by the Newton–Euler `tau`, the rest condition as q̇_H = J(q_H)ᵀ μ) and solved by IPOPT."""
    model, c, H, n = p.model, p.controller, p.H, p.n
    dt = c.spacing
    U = ca.SX.sym("U", n, H)
    mu = ca.SX.sym("mu", p.robot.m if rest else 0)
    times = np.arange(H) * dt
    x, xd, xdd = p.task.desired_many(times)
    params = error_parameters(p.robot, x)
    omega = p.knot_weights(0.0)
    q, qd = ca.DM(Q0), ca.DM.zeros(n)
    cost, g = 0, []
    for j in range(H):
        u = U[:, j]
        r = model.tau(q, qd, u) + c.damping * model.M(q) @ qd
        cost += omega[j] * dt * ca.dot(r, r)
        J = model.J(q)
        b = xdd[j] + c.kd * (xd[j] - J @ qd) + c.kp * model.error(q, params[j])
        g.append(J @ u + model.h(q, qd) - b)
        q, qd = q + dt * qd + 0.5 * dt**2 * u, qd + dt * u
    if rest:
        g.append(qd - model.J(q).T @ mu)
    z = ca.vertcat(ca.vec(U), mu)
    solver = ca.nlpsol(
        "horizon",
        "ipopt",
        {"x": z, "f": cost, "g": ca.vertcat(*g)},
        {"ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-12}, "print_time": False},
    )
    sol = solver(x0=np.zeros(z.numel()), lbg=0, ubg=0)
    assert solver.stats()["return_status"] == "Solve_Succeeded"
    return float(sol["f"])


@pytest.mark.slow  # a second or more
@pytest.mark.parametrize("terminal", ["free", "rest"])
def test_converged_sqp_equals_ipopt_on_the_whole_short_path(terminal: str) -> None:
    task = seed_task()
    knots = int(np.ceil(task.duration / 0.025))  # 36 knots cover the path (0.894 s)
    controller = RecedingHorizon(knots=knots, terminal=terminal, damping=1.0)
    p = HorizonProblem(PlanarArm.seed(), task, controller)
    if terminal == "rest":
        assert p.rest_knot(0.0) == knots  # the rest condition at the horizon's end
    U, _ = p.solve(np.zeros((knots, 3)), Q0, np.zeros(3), 0.0, 60)
    lin = p.linearize(U, Q0, np.zeros(3), 0.0)
    assert np.abs(lin.C).max() < 1e-9
    assert lin.cost == pytest.approx(ipopt_horizon(p, terminal == "rest"), rel=1e-6)


@pytest.mark.slow  # a second or more
def test_closed_loop_on_the_panda_pose_task() -> None:
    from mintorque.experiment import build, parse_config

    config = {
        "robot": {"model": "panda", "space": "pose"},
        "task": {"path": "line", "direction": [0.0, 1.0, 0.0], "length": 0.1, "accel": 1.0},
        "control": {"method": "MBP"},
    }
    e = build(parse_config(config), name="panda")
    controller = RecedingHorizon(knots=6, spacing=0.05, terminal="rest", gravity_compensation=True)
    run = RecedingController(e.robot, e.task, controller).run(e.q0)
    metrics = run.metrics()
    assert not metrics["diverged"]
    assert metrics["peak_tracking_error"] < 1e-3
    assert run.orientation_error is not None and run.orientation_error.max() < 1e-3
    assert metrics["final_joint_speed"] < 0.05


# ---------------------------------------------------------------------------- experiment files, sweeps


def _rh(**control: object):
    from mintorque.experiment import build, parse_config

    return build(parse_config({"task": {"path": "short"}, "control": {"method": "RH", **control}}), "rh")


def test_an_experiment_file_makes_a_receding_horizon() -> None:
    e = _rh(weighting="Minv", knots=12, spacing=0.02, terminal="rest", iterations=2, damping=1.0)
    rh = e.receding
    assert rh is not None and rh.weighting is Weighting.Minv and rh.knots == 12 and rh.every == 20
    assert (rh.spacing, rh.terminal, rh.iterations, rh.damping) == (0.02, "rest", 2, 1.0)
    assert e.scheme.method == "MTIWN" and e.scheme.damping == 1.0  # whose task feedback it shares
    assert _rh(bounded=True).receding.torque_bounds  # type: ignore[union-attr]


@pytest.mark.parametrize(
    ("control", "message"),
    [
        ({"method": "MBP", "knots": 10}, "control.knots: only for method = 'RH'"),
        ({"method": "MTN", "terminal": "rest"}, "control.terminal: only for method = 'RH'"),
        ({"knots": 1}, "control.knots"),
        ({"knots": 10**30}, "control.knots"),
        ({"weighting": "B"}, "control.weighting"),
        ({"spacing": 0.0}, "control.spacing"),
        ({"spacing": float("nan")}, "control.spacing"),
        ({"spacing": 1e100}, "control.spacing: must be at most 10 s"),
        ({"resolve_every": 10_000}, "control.resolve_every"),
        ({"iterations": 0}, "control.iterations"),
        ({"terminal": "stop"}, "control.terminal"),
        ({"preview": 50}, "control.preview: not for method = 'RH'"),
        ({"preview_steps": 2}, "control.preview_steps: not for method = 'RH'"),
        ({"weights": [1.0, 2.0]}, "control.weights: not for method = 'RH'"),
    ],
)
def test_bad_receding_keys_are_one_line(control: dict, message: str) -> None:
    from mintorque.experiment import build, parse_config

    config = {"task": {"path": "short"}, "control": {"method": "RH", **control}}
    with pytest.raises(ConfigError, match=message) as raised:
        build(parse_config(config), "bad")
    assert "\n" not in str(raised.value)


def test_bounds_need_the_torque_limits() -> None:
    from mintorque.experiment import build, parse_config

    # a speed limit satisfies the schemes' bounded mode; RH keeps the torque limits, and needs them
    config = {"robot": {"torque_limits": "none", "velocity_limits": [2.5] * 3}, "task": {"path": "short"}}
    with pytest.raises(ConfigError, match="RH keeps the torque limits"):
        build(parse_config({**config, "control": {"method": "RH", "bounded": True}}), "bad")


@pytest.mark.slow  # a second or more
def test_the_runner_and_a_sweep_run_it_as_a_single_run(monkeypatch: pytest.MonkeyPatch) -> None:
    from mintorque.runner import compiled_simulator, reference_simulator
    from mintorque.sweeps import chunks
    from mintorque.sweeps.spec import parse_sweep

    e = _rh(knots=10)
    run = compiled_simulator(e)
    assert run.origin.method == "RH" and run.origin.preview == 10 and not run.diverged
    assert (
        run.results()["torque_norm_sq_integral"]
        == reference_simulator(e).results()["torque_norm_sq_integral"]
    )
    batched: list[int] = []
    run_batch = chunks._run_batch
    monkeypatch.setattr(
        chunks, "_run_batch", lambda group, j: (batched.append(len(group)), run_batch(group, j))[1]
    )
    grid = {"control.method": ["RH"], "control.knots": [8, 10]}
    rows = chunks.evaluate_chunk(parse_sweep({"task": {"path": "short"}, "grid": grid}), 0).table.to_pylist()
    assert batched == [] and [r["status"] for r in rows] == ["ok", "ok"]
    assert rows[1]["torque_norm_sq_integral"] == pytest.approx(
        run.results()["torque_norm_sq_integral"], rel=1e-12
    )


@pytest.mark.slow  # MuJoCo and a process of its own
def test_the_command_line_runs_it_on_mujoco(tmp_path) -> None:
    from commands import simulate_in_a_process

    experiment = '[task]\npath = "short"\n[control]\nmethod = "RH"\nknots = 10\nplant = "mujoco"\n'
    row = simulate_in_a_process(tmp_path, experiment)
    assert row["method"] == "RH" and row["plant"] == "mujoco" and row["diverged"] == "False"
    assert float(row["peak_tracking_error"]) < 1e-3 and float(row["peak_deviation_from_ideal"]) < 1e-3


@pytest.mark.slow  # a second or more
def test_a_cold_start_far_from_a_solution_does_not_run_away() -> None:
    """The first solve's steps are backtracked: on this held-out line (T_f = 0.69 s) full
    Gauss–Newton steps from U = 0 over a 1 s horizon grow without bound and the run diverged."""
    from mintorque.learning.tasks import random_tasks

    tasks = random_tasks(20, 0, "evaluate")
    task, q0 = tasks.task(12), tasks.q0[12]
    run = RecedingController(tasks.robot, task, RecedingHorizon(knots=40)).run(q0)
    assert not run.diverged and run.samples == 687
    assert np.linalg.norm(run.x_d - run.x, axis=1).max() < 1e-3
