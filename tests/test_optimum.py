"""The whole-trajectory optimum: its CasADi model, its KKT conditions, and the bound it gives."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mintorque import LineTask, PlanarArm, cli
from mintorque.exceptions import ConfigError
from mintorque.optimum import (
    CONVERGED,
    InitialGuess,
    OptimumError,
    OptimumResult,
    TrajectoryNLP,
    TrajectoryProblem,
    constraint_violation,
    multistart,
    residuals,
    run_cost,
    symbolic_arm,
)
from mintorque.optimum.trajectory import check_model
from mintorque.report.outputs import run_row
from mintorque.robots.pinocchio import PinocchioArm
from mintorque.robots.urdf import PANDA_Q0_DEG, panda
from mintorque.runner import local_starts
from mintorque.schemes import Weighting
from mintorque.simulation import Run
from mintorque.tasks import PoseTask
from strategies import arm_states, speeds

TS = 2e-3  # short tasks at 2 ms keep N ≈ 100–220 samples
CASES = {
    # name: (arm, q0 in degrees, direction, length)
    "seed-3R": (PlanarArm.seed(), (-45.0, 135.0, -135.0), (1.0, 1.0), 0.04),
    "3R-other": (PlanarArm.seed(), (30.0, -70.0, 100.0), (-0.3, 1.0), 0.03),
    "5R-gravity": (
        PlanarArm.uniform(5, 5.0, 0.6, gravity_vector=(0.0, -9.81), torque_limits=(150, 100, 60, 30, 10)),
        (60.0, -30.0, -30.0, -30.0, -30.0),
        (0.2, -1.0),
        0.02,
    ),
    # a URDF arm under gravity, its schemes and optimum measuring τ − g(q)
    "panda": (panda(), PANDA_Q0_DEG, (0.0, 1.0, 1.0), 0.01),
}
#: the local runs each optimum of the tests starts from
STARTS = ("MTN", "MBSIWP", "MTSIWN D=10I", "MBPB", "MTN τ−g", "MBSIWP τ−g", "MTSIWN D=10I τ−g", "MBPB τ−g")
#: the cases whose schemes and optimum compensate gravity
COMPENSATED = {"panda"}


def problem(case: str, weighting: Weighting = Weighting.I, **kwargs: object) -> TrajectoryProblem:
    arm, q0_deg, direction, length = CASES[case]
    q0 = np.radians(q0_deg)
    task = LineTask.from_start(arm.f(q0), direction, length, 1.0, name=case)
    compensate = case in COMPENSATED
    return TrajectoryProblem(
        arm, task, tuple(q0), weighting, ts=TS, gravity_compensation=compensate, **kwargs
    )  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def runs() -> dict[str, list[Run]]:
    """The six local schemes, undamped and with D = 10 I, on every case."""
    return {case: local_starts(problem(case)) for case in CASES}


@pytest.fixture(scope="module")
def solved(
    runs: dict[str, list[Run]],
) -> dict[tuple[str, Weighting, bool], tuple[TrajectoryNLP, OptimumResult]]:
    """Each case's optimum for every W, and with `rest` for W = I, from the local runs."""
    out = {}
    for case in CASES:
        for weighting in Weighting:
            for rest in (False, True) if weighting is Weighting.I else (False,):
                p = problem(case, weighting, rest=rest)
                nlp = TrajectoryNLP(p)
                starts = [r for r in runs[case] if r.origin.label in STARTS]
                results = [nlp.solve(run) for run in starts]
                out[case, weighting, rest] = nlp, min(results, key=lambda r: r.cost if r.success else np.inf)
    return out


# ------------------------------------------------------------------------------------ the model
@given(arm_states(), st.data())
def test_symbolic_model_equals_planar_arm(state: tuple, data: st.DataObject) -> None:
    arm, q, qd = state
    qdd = data.draw(speeds(arm.n))
    model = symbolic_arm(arm)

    def close(symbolic: object, numeric: np.ndarray) -> None:
        value = np.asarray(symbolic).reshape(numeric.shape)
        np.testing.assert_allclose(value, numeric, rtol=1e-10, atol=1e-10)

    close(model.M(q), arm.M(q))
    close(model.S(q, qd), arm.S(q, qd))
    close(model.Sqd(q, qd), arm.S(q, qd) @ qd)
    close(model.g(q), arm.g(q))
    close(model.f(q), arm.f(q))
    close(model.J(q), arm.J(q))
    close(model.h(q, qd), arm.h(q, qd))
    close(model.tau(q, qd, qdd), arm.tau(q, qd, qdd))


# ------------------------------------------------------------------------- the problem's residuals
def test_local_runs_are_feasible(runs: dict[str, list[Run]]) -> None:
    """Every local run satisfies the integration, the start and the task constraint to round-off."""
    for case, case_runs in runs.items():
        p = problem(case)
        for run in case_runs:
            assert not run.diverged
            assert constraint_violation(p, run.q, run.qd, run.qdd) < 1e-11, (case, run.origin.label)


def test_residuals_see_a_violation(runs: dict[str, list[Run]]) -> None:
    run, p = runs["seed-3R"][0], problem("seed-3R")
    qdd = run.qdd.copy()
    qdd[50, 1] += 1e-3
    found = residuals(p, run.q, run.qd, qdd)
    assert found["integration"] > 1e-10 and found["task"] > 1e-5


# ----------------------------------------------------------------------------------- the optimum
@pytest.mark.slow  # IPOPT solves of the whole-trajectory optimum
@pytest.mark.parametrize("weighting", list(Weighting), ids=lambda w: w.name)
@pytest.mark.parametrize("case", list(CASES))
def test_optimum_satisfies_kkt(solved: dict, case: str, weighting: Weighting) -> None:
    nlp, result = solved[case, weighting, False]
    assert result.success and result.status == "Solve_Succeeded"
    assert result.violation < 1e-8
    f, g = nlp.evaluate(result.z)
    assert f == pytest.approx(result.cost, rel=1e-10)  # the NLP's objective is the NumPy cost
    assert np.abs(g).max() < 1e-8
    stationarity = nlp.stationarity(result.z, result.lam_g)
    assert np.abs(stationarity).max() < 1e-7 * max(1.0, np.abs(nlp.objective_gradient(result.z)).max())


@pytest.mark.slow  # IPOPT solves of the whole-trajectory optimum
@pytest.mark.parametrize("weighting", list(Weighting), ids=lambda w: w.name)
@pytest.mark.parametrize("case", list(CASES))
def test_optimum_bounds_every_local_scheme(
    solved: dict, runs: dict[str, list[Run]], case: str, weighting: Weighting
) -> None:
    """Σ‖τ‖²_W T_s of the optimum is at most that of each of the twelve local runs, same W."""
    _, result = solved[case, weighting, False]
    for run in runs[case]:
        assert result.cost <= run_cost(run, weighting) * (1 + 1e-9), run.origin.label


@pytest.mark.slow  # IPOPT solves of the whole-trajectory optimum
def test_optimum_time_series_are_a_run(solved: dict, runs: dict[str, list[Run]]) -> None:
    _, result = solved["seed-3R", Weighting.I, False]
    local = runs["seed-3R"][0]
    opt = result.run
    for name in ("t", "q", "qd", "qdd", "tau", "x", "x_d"):
        assert getattr(opt, name).shape == getattr(local, name).shape, name
    np.testing.assert_allclose(opt.x_d, local.x_d, atol=1e-15)
    arm = result.problem.robot
    np.testing.assert_allclose(opt.tau[7], arm.tau(opt.q[7], opt.qd[7], opt.qdd[7]))
    assert opt.origin.optimal and opt.scheme is None and opt.ts == local.ts
    row = run_row(opt)
    assert row["method"] == "OPT" and row["path"] == "seed-3R" and row["objective"] == result.cost
    assert row["weighting"] == "I" and row["rest"] is False and row["bounded"] is False
    assert result.metrics()["torque_norm_sq_integral"] == pytest.approx(result.cost, rel=1e-12)
    assert row["torque_norm_sq_integral"] == pytest.approx(result.cost, rel=1e-12)


@pytest.mark.slow  # IPOPT solves of the whole-trajectory optimum
@pytest.mark.parametrize("case", list(CASES))
def test_rest_stops_the_self_motion(solved: dict, case: str) -> None:
    _, free = solved[case, Weighting.I, False]
    nlp, rest = solved[case, Weighting.I, True]
    assert rest.success and rest.violation < 1e-8
    assert np.abs(nlp.stationarity(rest.z, rest.lam_g)).max() < 1e-7 * max(
        1.0, np.abs(nlp.objective_gradient(rest.z)).max()
    )

    def null_part(result: OptimumResult) -> float:
        J = result.problem.robot.J(result.run.q[-1])
        qd = result.run.qd[-1]
        return float(np.abs(qd - np.linalg.pinv(J) @ J @ qd).max())

    assert null_part(rest) < 1e-8
    assert null_part(free) > 1e-4  # without `rest` the arm is still moving in its null space
    assert rest.cost >= free.cost * (1 - 1e-9)


@pytest.mark.slow  # IPOPT solves of the whole-trajectory optimum
def test_torque_bounds_are_respected(solved: dict, runs: dict[str, list[Run]]) -> None:
    _, free = solved["seed-3R", Weighting.I, False]
    peak = np.abs(free.run.tau).max(axis=0)
    limits = (0.8 * peak[0], 2.0 * peak[1], 2.0 * peak[2])  # lowering joint 1's peak is feasible
    p = problem("seed-3R", torque_limits=limits)
    result = multistart(p, runs["seed-3R"][:2])
    assert result.success and result.violation < 1e-8
    assert np.all(np.abs(result.run.tau) <= np.asarray(limits) + 1e-6)
    assert np.abs(result.run.tau[:, 0]).max() >= limits[0] * (
        1 - 1e-4
    )  # the bound is active (interior point)
    assert result.cost >= free.cost


# ---------------------------------------------------------------------------------------- failure
def test_iteration_limit_is_a_failure(runs: dict[str, list[Run]]) -> None:
    p = problem("seed-3R")
    result = TrajectoryNLP(p, max_iter=1).solve(runs["seed-3R"][0])
    assert not result.success and result.status == "Maximum_Iterations_Exceeded"
    with pytest.raises(OptimumError, match="Maximum_Iterations_Exceeded") as error:
        multistart(p, runs["seed-3R"][:2], max_iter=1)
    assert "\n" not in str(error.value) and "none of 2 starts converged" in str(error.value)


@pytest.mark.slow  # a second or more
def test_infeasible_torque_bound_is_a_failure(runs: dict[str, list[Run]]) -> None:
    p = problem("seed-3R", torque_limits=(1e-3, 1e-3, 1e-3))
    result = TrajectoryNLP(p, max_iter=200).solve(runs["seed-3R"][0])
    assert not result.success and result.status not in CONVERGED
    assert result.violation > 1e-3
    with pytest.raises(OptimumError, match=result.status):
        multistart(p, runs["seed-3R"][:1], max_iter=200)


def test_diverged_start_is_skipped(runs: dict[str, list[Run]]) -> None:
    p = problem("seed-3R")
    good = runs["seed-3R"][0]
    series = (getattr(good, n)[:10] for n in ("t", "q", "qd", "qdd", "tau", "x", "x_d"))
    bad = Run(good.robot, good.task, good.origin, good.ts, *series, diverged=True)
    result = multistart(p, [bad, good])
    assert result.success and result.start == good.origin.label
    assert [a.success for a in result.attempts] == [False, True]


# ------------------------------------------------------------------------------------- URDF arms
@pytest.mark.slow  # IPOPT solves of the whole-trajectory optimum
def test_a_compensated_optimum_measures_torque_less_gravity(solved: dict, runs: dict[str, list[Run]]) -> None:
    """The Panda's optimum (schemes and optimum measuring τ − g) : its cost is Σ‖τ − g‖² T_s of
    its own time series, below every local run's, and well below Σ‖τ‖² T_s (gravity dominates)."""
    _, result = solved["panda", Weighting.I, False]
    run, arm = result.run, result.problem.robot
    less_gravity = run.tau - np.array([arm.g(q) for q in run.q])
    assert result.cost == pytest.approx(np.sum(less_gravity**2) * TS, rel=1e-12)
    assert result.cost < 0.1 * run.metrics()["torque_norm_sq_integral"]
    assert all(r.scheme is not None and r.scheme.gravity_compensation for r in runs["panda"])
    assert all(result.cost <= run_cost(r, Weighting.I) for r in runs["panda"])


def test_other_robots_and_joints_have_no_optimum() -> None:
    """The optimum models planar arms and URDF chains of revolute and prismatic joints (position
    or pose tasks); any other robot, or a joint of several degrees of freedom, is a ConfigError."""
    import pinocchio as pin

    arm = PlanarArm.seed()
    q0 = np.radians(CASES["seed-3R"][1])
    task = LineTask.from_start(arm.f(q0), (1.0, 1.0), 0.04, 1.0)
    with pytest.raises(ConfigError, match="has no model for object"):
        TrajectoryProblem(object(), task, tuple(q0))  # type: ignore[arg-type]
    model = pin.Model()
    ball = model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    model.appendBodyToJoint(ball, pin.Inertia.Random(), pin.SE3.Identity())
    tip = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.5]))
    frame = model.addFrame(pin.Frame("tip", ball, tip, pin.FrameType.OP_FRAME))
    with pytest.raises(ConfigError, match="one degree of freedom"):
        check_model(PinocchioArm(model, frame))
    check_model(panda("pose"))  # a pose task is modelled


# ------------------------------------------------------------------------------------- pose tasks
POSE_TS = 0.005


def pose_problem(weighting: Weighting = Weighting.I) -> TrajectoryProblem:
    """The Panda's pose: its position along a 2 cm line, its orientation held at the start's."""
    arm = panda("pose")
    q0 = np.radians(PANDA_Q0_DEG)
    x0 = arm.f(q0)
    line = LineTask.from_start(x0[:3], (0.0, 1.0, 1.0), 0.02, 1.0, name="panda-pose")
    task = PoseTask(line, (float(x0[3]), float(x0[4]), float(x0[5])))
    return TrajectoryProblem(arm, task, tuple(q0), weighting, ts=POSE_TS, gravity_compensation=True)


@pytest.fixture(scope="module")
def pose_runs() -> list[Run]:
    """The six local schemes, undamped and with D = 10 I, on the pose line."""
    return local_starts(pose_problem())


@pytest.fixture(scope="module")
def pose_solved(pose_runs: list[Run]) -> dict[Weighting, tuple[TrajectoryNLP, OptimumResult]]:
    """The pose line's optimum for every W, from two local runs (MTN and MBSIWP, undamped)."""
    out = {}
    for weighting in Weighting:
        nlp = TrajectoryNLP(pose_problem(weighting))
        results = [nlp.solve(run) for run in pose_runs[:10:5]]
        out[weighting] = nlp, min(results, key=lambda r: r.cost if r.success else np.inf)
    return out


def test_a_pose_tasks_local_runs_satisfy_the_nlps_constraints(pose_runs: list[Run]) -> None:
    """The local runs (the compiled path's, with its own log map) are feasible to round-off, in
    NumPy (Pinocchio's task error) and in the NLP's CasADi constraints (the symbolic pose model's
    J, h and log(R_d Rᵀ))."""
    p = pose_problem()
    nlp = TrajectoryNLP(p)
    for run in pose_runs:
        assert not run.diverged
        assert constraint_violation(p, run.q, run.qd, run.qdd) < 1e-10, run.origin.label
        _, g = nlp.evaluate(nlp.pack(InitialGuess.from_run(run)))
        assert np.abs(g).max() < 1e-10, run.origin.label


@pytest.mark.slow  # IPOPT solves of the whole-trajectory optimum
@pytest.mark.parametrize("weighting", list(Weighting), ids=lambda w: w.name)
def test_a_pose_optimum_satisfies_kkt_and_bounds_the_local_schemes(
    pose_solved: dict, pose_runs: list[Run], weighting: Weighting
) -> None:
    """The Panda's pose optimum converges to a KKT point, is feasible by Pinocchio's task error
    (log3) too, costs at most every local run, and holds the orientation."""
    nlp, result = pose_solved[weighting]
    assert result.success and result.status == "Solve_Succeeded"
    run = result.run
    found = residuals(result.problem, run.q, run.qd, run.qdd)  # the task's by Pinocchio's task error
    assert max(found.values()) < 1e-8, found
    f, g = nlp.evaluate(result.z)
    assert f == pytest.approx(result.cost, rel=1e-10)
    assert np.abs(g).max() < 1e-8
    stationarity = nlp.stationarity(result.z, result.lam_g)
    assert np.abs(stationarity).max() < 1e-7 * max(1.0, np.abs(nlp.objective_gradient(result.z)).max())
    for local in pose_runs:
        assert result.cost <= run_cost(local, weighting) * (1 + 1e-9), local.origin.label
    # the run records the positions and the orientation error, as a local pose run does
    K = result.problem.samples
    assert run.x.shape == run.x_d.shape == (K, 3) and run.orientation_error is not None
    assert run.orientation_error.shape == (K,) and run.orientation_error.max() < 1e-4
    assert run.metrics()["peak_orientation_error"] == pytest.approx(run.orientation_error.max())


@pytest.mark.slow  # IPOPT solves of the whole-trajectory optimum
def test_optimal_command_on_the_panda(tmp_path: Path) -> None:
    """`mintorque optimal` takes a URDF arm: a metrics row of method OPT, its cost below the runs'."""
    experiment = tmp_path / "panda.toml"
    experiment.write_text(
        '[robot]\nmodel = "panda"\n[task]\nlength = 0.02\n[control]\nts = 0.005\npreview = 20\n'
    )
    out = tmp_path / "opt"
    assert cli.run(["optimal", str(experiment), "--out", str(out)]) == 0
    row = next(csv.DictReader((out / "metrics.csv").open()))
    assert row["method"] == "OPT" and row["ipopt_status"] == "Solve_Succeeded"
    assert float(row["constraint_violation"]) < 1e-8 and float(row["objective"]) > 0


@pytest.mark.slow  # IPOPT solves of the whole-trajectory optimum
def test_seed_optima_of_a_urdf_arm_from_each_weightings_own_runs() -> None:
    """`reproduce --robot panda`'s optima: one per W, started from that W's undamped schemes only,
    compensating gravity as the Panda's schemes do, each below its schemes' costs."""
    from mintorque.report.pages import add_cost_ratios
    from mintorque.runner import seed_optima

    p = problem("panda")
    runs = local_starts(p)
    optima = seed_optima(runs, own_starts=True)
    assert [o.problem.weighting for o in optima] == list(Weighting)  # the W of the schemes run
    for o in optima:
        assert o.success and o.problem.gravity_compensation
        assert len(o.attempts) == 2  # the instantaneous and the preview scheme of this W, undamped
    rows: list[dict] = [{} for _ in runs]
    add_cost_ratios(rows, runs, optima)
    assert all(row["cost_ratio"] >= 1 - 1e-9 for row in rows)
