"""Tasks beyond straight lines: circles, waypoints and recorded trajectories, on both engines."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from mintorque import CircleTask, LineTask, PlanarArm, WaypointsTask, simulate
from mintorque.cli import run as cli
from mintorque.exceptions import ConfigError, MintorqueError
from mintorque.experiment import build, parse_config
from mintorque.tasks import read_trajectory

SEED = np.radians([-45.0, 135.0, -135.0])
finite = {"allow_nan": False, "allow_infinity": False}


def _finite_differences(task, t: float, h: float = 1e-6) -> None:  # type: ignore[no-untyped-def]
    _, xd, xdd = task.desired(t)
    ahead, behind = task.desired(t + h), task.desired(t - h)
    np.testing.assert_allclose((ahead[0] - behind[0]) / (2 * h), xd, atol=1e-7)
    np.testing.assert_allclose((ahead[1] - behind[1]) / (2 * h), xdd, atol=1e-6)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-1.0, 1.0, **finite), min_size=2, max_size=2),
    st.floats(0.2, 1.0, **finite),
    st.floats(-6.0, 6.0, **finite).filter(lambda a: abs(a) > 0.1),
    st.floats(0.3, 3.0, **finite),
    st.floats(0.02, 0.98),
)
def test_circle_derivatives_are_the_finite_differences(
    start: list[float], radius: float, angle: float, accel: float, share: float
) -> None:
    x0 = np.asarray(start)
    center = x0 + radius * np.array([math.cos(1.0), math.sin(1.0)])
    task = CircleTask.from_start(x0, center.tolist(), angle, accel)
    t = share * task.duration
    assume(abs(t - 0.5 * task.duration) >= 1e-4)  # the profile's switch: ẍ_d jumps there
    _finite_differences(task, t)
    x = task.desired(t)[0]
    assert np.linalg.norm(x - center) == pytest.approx(radius, rel=1e-12)  # on the circle
    end = task.desired(task.duration + 0.3)
    assert np.allclose(end[1], 0) and np.allclose(end[2], 0)
    turned = task.end - center
    v = x0 - center
    assert math.atan2(v[0] * turned[1] - v[1] * turned[0], v @ turned) == pytest.approx(
        math.remainder(angle, 2 * math.pi), abs=1e-9
    )


def test_circle_in_space_turns_about_its_normal() -> None:
    x0 = np.array([0.3, 0.0, 0.5])
    task = CircleTask.from_start(x0, [0.3, 0.1, 0.5], math.pi / 2, 1.0, [0.0, 0.0, 2.0])
    np.testing.assert_allclose(task.end, [0.4, 0.1, 0.5], atol=1e-12)  # counter-clockwise about +z
    _finite_differences(task, 0.3 * task.duration)
    with pytest.raises(ConfigError, match="perpendicular"):
        CircleTask.from_start(x0, [0.3, 0.1, 0.5], 1.0, 1.0, [0.0, 1.0, 0.0])
    with pytest.raises(ConfigError, match="needs the axis"):
        CircleTask.from_start(x0, [0.3, 0.1, 0.5], 1.0, 1.0)


def test_waypoints_pass_through_their_points_smoothly() -> None:
    x0 = np.array([1.4, -0.4])
    points = [[1.5, -0.2], [1.2, -0.1], [1.3, -0.4]]
    task = WaypointsTask.from_start(x0, points, accel=2.0)
    corners = np.concatenate(([0.0], np.cumsum(task.times)))
    for corner, point in zip(corners[1:], points, strict=True):
        x, xd, xdd = task.desired(corner)
        np.testing.assert_allclose(x, point, atol=1e-12)
        assert np.allclose(xd, 0, atol=1e-12) and np.allclose(xdd, 0, atol=1e-12)  # C²: rests there
    for t in np.linspace(0.01, task.duration - 0.01, 13):
        _finite_differences(task, float(t))
    _, _, xdd = task.desired_many(np.linspace(0, task.duration, 4001))
    assert np.linalg.norm(xdd, axis=1).max() == pytest.approx(2.0, rel=1e-4)  # the peak asked for
    timed = WaypointsTask.from_start(x0, points, duration=3.0)
    assert timed.duration == pytest.approx(3.0)
    with pytest.raises(ConfigError, match="waypoint 2 repeats waypoint 1"):
        WaypointsTask.from_start(x0, [[1.5, -0.2], [1.5, -0.2]], accel=1.0)
    with pytest.raises(ConfigError, match="waypoint 1 repeats the start point"):
        WaypointsTask.from_start(x0, [x0.tolist()], accel=1.0)


def _long_path_file(tmp_path: Path, derivatives: bool = True, step: int = 1) -> Path:
    arm = PlanarArm.seed()
    task = LineTask.seed("long", arm.f(SEED))
    t = np.arange(0, round(task.duration / 1e-3) + 1, step) * 1e-3
    x, xd, xdd = task.desired_many(t)
    columns = [t[:, None], x] + ([xd, xdd] if derivatives else [])
    header = "t,x,y" + (",xd,yd,xdd,ydd" if derivatives else "")
    file = tmp_path / "long.csv"
    np.savetxt(file, np.hstack(columns), delimiter=",", header=header, comments="", fmt="%.17g")
    return file


@pytest.mark.slow  # a second or more
@pytest.mark.parametrize("engine", ["compiled", "reference"])
def test_a_file_of_the_long_path_gives_the_long_path(tmp_path: Path, engine: str) -> None:
    from mintorque.runner import SIMULATORS

    file = _long_path_file(tmp_path)
    control = {"method": "MBP"}
    ref = SIMULATORS[engine](build(parse_config({"task": {"path": "long"}, "control": control})))
    got = SIMULATORS[engine](
        build(parse_config({"task": {"path": "file", "file": str(file)}, "control": control}))
    )
    for key, value in ref.metrics().items():
        assert got.metrics()[key] == pytest.approx(value, rel=1e-6, abs=1e-12, nan_ok=True), key


def test_a_file_without_derivatives_is_interpolated(tmp_path: Path) -> None:
    """Positions only, every 10 ms: the splines' derivatives stand in for the line's own."""
    task = read_trajectory(_long_path_file(tmp_path, derivatives=False, step=10), 2)
    line = LineTask.seed("long", PlanarArm.seed().f(SEED))
    t = np.linspace(0.05, 0.8, 9)  # inside the first half, where the profile is smooth
    for got, want in zip(task.desired_many(t), line.desired_many(t), strict=True):
        np.testing.assert_allclose(got, want, atol=2e-3 * max(1.0, float(np.abs(want).max())))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("t,x\n0,1\n1,2\n", "needs the columns t, x, y (missing: y)"),
        ("t,x,y\n0,1.4142135623730951,-0.41421356237309515\n", "needs at least 2 samples"),
        ("t,x,y\n0,1.41421,-0.41421\n0.5,nan,0\n", "row 3 has a value that is not finite"),
        ("t,x,y\n0,1.41421,-0.41421\n0,1,1\n", "the times must increase, row 3"),
        ("t,x,y\n0.1,1.41421,-0.41421\n1,1,1\n", "the times must start at 0"),
        ("t,x,y\n0,1.5,-0.41421\n1,1,1\n", "mm from the arm's start"),
        ("t,x,y,q\n0,1,1,1\n", "unknown column 'q'"),
        ("t,x,y,xd\n0,1,1,1\n1,1,1,1\n", "give all of xd, yd or none"),
        ("t,x,y\n0,1.41421,-0.41421\n1,a,1\n", "row 3 has a value that is not a number"),
    ],
)
def test_bad_trajectory_files_are_one_line(tmp_path: Path, text: str, message: str) -> None:
    file = tmp_path / "bad.csv"
    file.write_text(text)
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        build(parse_config({"task": {"path": "file", "file": str(file)}}))


@pytest.mark.slow  # a second or more
@pytest.mark.parametrize("path", ["circle", "waypoints"])
@pytest.mark.parametrize("method", ["MTIWN", "MBP"])
def test_compiled_paths_equal_the_reference(path: str, method: str) -> None:
    from mintorque.fast import simulate_fast

    task = {
        "circle": {"center": [1.1, -0.1], "angle": -2.0},
        "waypoints": {"points": [[1.6, -0.1], [1.2, 0.2]]},
    }
    e = build(
        parse_config({"task": {"path": path, **task[path]}, "control": {"method": method, "damping": 10.0}})
    )
    fast = simulate_fast(e.robot, e.task, e.scheme, e.q0, hold=0.2)
    ref = simulate(e.robot, e.task, e.scheme, e.q0, hold=0.2)
    np.testing.assert_allclose(fast.q, ref.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.x_d, ref.x_d, rtol=0, atol=1e-12)
    assert fast.metrics()["peak_tracking_error"] < 1e-3


def test_every_path_on_the_panda_and_bounded() -> None:
    from mintorque.runner import compiled_simulator

    tasks = {
        "circle": {"angle": 3.0, "normal": [0.0, 0.0, 1.0]},
        "waypoints": {"points": [[0.35, 0.05, 0.45], [0.35, 0.1, 0.4]], "duration": 1.5},
    }
    for path, keys in tasks.items():
        x0 = build(parse_config({"robot": {"model": "panda"}})).robot.f(
            np.radians([0.0, -45, 0, -135, 0, 90, 45])
        )
        if path == "circle":  # the centre in the start's horizontal plane
            keys = {**keys, "center": [x0[0], x0[1] + 0.1, x0[2]]}
        e = build(
            parse_config(
                {"robot": {"model": "panda"}, "task": {"path": path, **keys}, "control": {"bounded": True}}
            )
        )
        run = compiled_simulator(e).results()
        assert run["relaxed_steps"] == 0 and run["peak_tracking_error"] < 1e-3, path
        assert run["peak_speed_ratio"] <= 1 + 1e-9 and run["min_position_margin"] >= 0


@pytest.mark.parametrize(
    ("task", "message"),
    [
        (
            {"path": "circle", "angle": 1.0},
            "task.center (or task.radius and task.toward: the centre from the start): needed",
        ),
        (
            {"path": "circle", "center": [1.4142135623730951, -0.41421356237309515], "angle": 1.0},
            "radius is zero",
        ),
        ({"path": "circle", "center": [1.0, 0.0], "angle": 0.0}, "task.angle: must be non-zero"),
        ({"path": "circle", "center": [3.0, 0.0], "angle": 3.0}, "leaves the reachable workspace"),
        (
            {"path": "circle", "center": [1.0, 0.0], "angle": 1.0, "normal": [0, 0, 1]},
            "task.normal: only for 3-D",
        ),
        ({"path": "circle", "center": [1.0, 0.0], "angle": 1e150}, "samples"),
        ({"path": "waypoints"}, "task.points: needed"),
        ({"path": "waypoints", "points": [[1.0, 0.0]], "accel": 1.0, "duration": 2.0}, "give one of them"),
        ({"path": "waypoints", "points": [[1.0, 0.0, 1.0]]}, "waypoint 1 needs 2 coordinates"),
        ({"path": "waypoints", "points": [[9.0, 0.0]]}, "leaves the reachable workspace"),
        ({"path": "file"}, "task.file: needed"),
        ({"path": "file", "file": "/nonexistent.csv"}, "task.file"),
        ({"path": "line", "center": [1.0, 0.0]}, "task.center: only for path = 'circle', not 'line'"),
        ({"path": "circle", "points": [[1.0, 0.0]]}, "task.points: only for path = 'waypoints'"),
    ],
)
def test_bad_tasks_are_one_line(task: dict[str, object], message: str) -> None:
    with pytest.raises(MintorqueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        build(parse_config({"task": task}))


@pytest.mark.slow  # a second or more
def test_cli_runs_a_circle_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    exp = tmp_path / "c.toml"
    exp.write_text('[task]\npath = "circle"\ncenter = [1.1, -0.1]\nangle = -2.0\n')
    assert cli(["simulate", str(exp), "--out", str(tmp_path / "out")]) == 0
    assert "an arc of -114.6°" in (tmp_path / "out" / "index.html").read_text()
    exp.write_text(
        '[task]\npath = "circle"\ncenter = [1.4142135623730951, -0.41421356237309515]\nangle = 1.0\n'
    )
    capsys.readouterr()
    assert cli(["simulate", str(exp), "--out", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err
    assert "radius is zero" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "bad").exists()


def test_sweeps_vary_circles_and_waypoints() -> None:
    from mintorque.sweeps.chunks import evaluate_chunk
    from mintorque.sweeps.spec import parse_sweep

    circle = {"task": {"path": "circle", "center": [1.1, -0.1], "angle": -2.0}}
    sweep = parse_sweep({**circle, "grid": {"task.angle": [-2.0, 1.0], "task.center.2": [-0.1, 0.0]}})
    rows = evaluate_chunk(sweep, 0).table.to_pylist()
    assert [r["status"] for r in rows] == ["ok"] * 4
    assert len({r["torque_norm_sq_integral"] for r in rows}) == 4
    points = {"task": {"path": "waypoints", "points": [[1.6, -0.1], [1.2, 0.2]]}}
    sweep = parse_sweep(
        {**points, "random": {"samples": 3, "task.points.2": {"low": [1.1, 0.1], "high": [1.3, 0.3]}}}
    )
    rows = evaluate_chunk(sweep, 0).table.to_pylist()
    assert [r["status"] for r in rows] == ["ok"] * 3
    with pytest.raises(ConfigError, match=r"task\.angle: only for task\.path = 'circle'"):
        parse_sweep({"grid": {"task.angle": [1.0, 2.0]}})


@pytest.mark.slow  # MuJoCo integrates 1.4 s of a circle, and IPOPT solves its optimum
def test_a_circle_on_mujoco_and_its_optimum() -> None:
    from mintorque.optimum import TrajectoryProblem, multistart
    from mintorque.runner import compiled_simulator, local_starts
    from mintorque.schemes import Weighting

    task = {"path": "circle", "center": [1.1, -0.1], "angle": -1.0}
    e = build(parse_config({"task": task, "control": {"plant": "mujoco"}}))
    run = compiled_simulator(e)
    assert run.results()["peak_deviation_from_ideal"] < 1e-3 and not run.diverged
    problem = TrajectoryProblem(e.robot, e.task, tuple(e.q0), Weighting.I, ts=0.01)
    best = multistart(problem, local_starts(problem, ("MTN", "MBP"), (0.0,)))
    assert best.success
    assert best.cost <= min(
        r.metrics()["torque_norm_sq_integral"] for r in local_starts(problem, ("MBP",), (0.0,))
    )


@pytest.mark.slow  # IPOPT: three optima per task
def test_harder_tasks_score_every_scheme_against_the_optimum(tmp_path: Path) -> None:
    from mintorque.learning.harder import harder_tasks, score, write

    tasks = harder_tasks(2, seed=3)
    assert [t.kind for t in tasks] == ["circle", "waypoints"]
    assert harder_tasks(2, seed=3)[1].task == tasks[1].task  # the same stream, the same tasks
    scores = score(tasks, ts=0.01)
    assert len(scores) == 2 * 12
    # every local run is feasible for the optimum of its W: none does better
    assert all(s.ratio >= 1 - 1e-6 for s in scores if math.isfinite(s.ratio))
    rows = write(tmp_path / "harder", scores)
    assert len(rows) == 12 and (tmp_path / "harder" / "tasks.csv").exists()


def test_the_pandas_harder_tasks_start_inside_its_ranges_and_stay_in_reach() -> None:
    from mintorque.learning.harder import PANDA_INSIDE, PANDA_SPREAD, harder_tasks
    from mintorque.robots.urdf import PANDA_Q0_DEG, panda

    arm = panda()
    tasks = harder_tasks(6, seed=1, robot=arm)
    assert [t.kind for t in tasks] == ["circle", "waypoints"] * 3
    lower, upper = np.array(arm.position_limits).T
    ready = np.radians(PANDA_Q0_DEG)
    for item in tasks:
        assert np.all(item.q0 >= lower + PANDA_INSIDE - 1e-12) and np.all(
            item.q0 <= upper - PANDA_INSIDE + 1e-12
        )
        assert np.all(np.abs(item.q0 - ready) <= PANDA_SPREAD + 1e-12)
        np.testing.assert_allclose(item.task.x0, arm.f(item.q0), atol=1e-12)
        item.task.check_reachable(arm)  # raises if not
        if item.kind == "circle":
            assert isinstance(item.task, CircleTask) and len(item.task.center) == 3
            assert 0.05 - 1e-12 <= np.linalg.norm(np.subtract(item.task.x0, item.task.center)) <= 0.15 + 1e-12


@pytest.mark.slow  # IPOPT: three optima per task
def test_the_pandas_harder_tasks_are_scored_with_gravity_compensated(tmp_path: Path) -> None:
    from mintorque.fast import simulate_fast
    from mintorque.learning.harder import PANDA, harder_tasks, score, write
    from mintorque.optimum import TrajectoryProblem, multistart, run_cost
    from mintorque.robots.urdf import panda
    from mintorque.schemes import Weighting

    arm = panda()
    tasks = harder_tasks(1, seed=0, robot=arm)
    scores = score(tasks, arm, methods=("MTN", "MBP"), ts=0.02)  # one W: one optimum
    assert len(scores) == 2 * 2
    assert all(math.isfinite(s.ratio) and s.ratio >= 1 - 1e-6 for s in scores)
    # the first task's MBP ratio is the one of τ − g, its scheme and its optimum compensating gravity
    item = tasks[0]
    problem = TrajectoryProblem(
        arm, item.task, tuple(item.q0), Weighting.I, ts=0.02, gravity_compensation=True
    )
    assert problem.scheme("MBP").gravity_compensation and PANDA.gravity_compensation
    starts = [
        simulate_fast(
            arm, item.task, dataclasses.replace(problem.scheme(m, d), preview=PANDA.preview), item.q0
        )
        for d in (0.0, 10.0)
        for m in ("MTN", "MBP")
    ]
    mbp = next(s for s in scores if (s.task, s.method, s.damping) == (0, "MBP", 0.0))
    optimum = multistart(problem, starts)
    assert mbp.ratio == pytest.approx(run_cost(starts[1], Weighting.I) / optimum.cost, rel=1e-9)
    # and that optimum is of Σ‖τ − g‖² T_s, far below the Σ‖τ‖² T_s of its own motion (gravity dominates)
    assert optimum.cost < 0.1 * optimum.run.metrics()["torque_norm_sq_integral"]
    rows = write(tmp_path / "harder", scores, "panda")
    assert len(rows) == 4
    assert json.loads((tmp_path / "harder" / "mintorque.json").read_text())["robot"] == "panda"
