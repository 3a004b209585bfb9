"""Pose tasks: the frame's position and orientation, its Jacobian, drift, log map and error, and
the Panda tracking both (reference and compiled)."""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mintorque import Scheme, TaskReference
from mintorque.exceptions import ConfigError, SingularityError
from mintorque.experiment import build, load, parse_config
from mintorque.fast import BatchControl, CompiledStep, run_batch, simulate_fast
from mintorque.fast.chain import SCRATCH_COLUMNS, chain_record, chain_terms_entry, exp3, log3, task_error
from mintorque.fast.step import TERMS
from mintorque.robots.pinocchio import POSE_AXES, PinocchioArm
from mintorque.robots.urdf import PANDA_Q0_DEG, load_urdf, panda, panda_urdf_path
from mintorque.runner import compiled_simulator, reference_simulator
from mintorque.simulation import simulate
from mintorque.tasks import LineTask, PoseTask
from test_chain import random_chain

EXAMPLES = Path(__file__).parents[1] / "examples"
ROBOTS = Path(str(panda_urdf_path())).parents[2]
ARMS = {
    "panda": functools.cache(lambda: panda("pose")),
    "ur5": functools.cache(lambda: load_urdf(ROBOTS / "ur_description/urdf/ur5_robot.urdf", "tool0", "pose")),
    "xarm7": functools.cache(
        lambda: load_urdf(ROBOTS / "xarm_description/urdf/xarm7.urdf", "link_eef", "pose")
    ),
}
Q0 = np.radians(PANDA_Q0_DEG)
#: a circle of 0.1 m in the horizontal plane beside the Panda's start, once around
CIRCLE = {
    "path": "circle",
    "center": [0.306890567, 0.1, 0.486882052],
    "normal": [0.0, 0.0, 1.0],
    "angle": 2 * math.pi,
    "accel": 0.5,
}


def _rotation(arm: PinocchioArm, q: np.ndarray) -> np.ndarray:
    pin.framesForwardKinematics(arm.model, arm.data, q)
    return np.array(arm.data.oMf[arm.frame].rotation)


def _compiled(
    arm: PinocchioArm, q: np.ndarray, qd: np.ndarray, x_d: np.ndarray | None = None, rolled: bool = False
) -> dict:
    """The compiled terms, unrolled for this n or `rolled` (one compiled version for every n)."""
    n, m = arm.n, arm.m
    out = {"M": np.empty((n, n)), "S": np.empty((n, n)), "g": np.empty(n)}
    out.update(J=np.empty((m, n)), h=np.empty(m), x=np.empty(m))
    scratch = np.full((n, SCRATCH_COLUMNS), np.nan)
    record = chain_record(arm)
    chain_terms_entry(q, qd, record, TERMS.record(**out), scratch, np.zeros(n) if rolled else (0.0,) * n)
    if x_d is not None:
        out["e"] = np.empty(m)
        task_error(record, np.asarray(x_d, dtype=float), out["x"], out["e"], scratch)
    return out


def test_a_pose_task_has_six_rows_three_of_them_a_position() -> None:
    arm = ARMS["panda"]()
    assert (arm.m, arm.position_rows, arm.pose) == (6, 3, True)
    assert (panda().m, panda().position_rows, panda().pose) == (3, 3, False)
    x = arm.f(Q0)
    np.testing.assert_allclose(x[:3], panda().f(Q0), atol=1e-15)
    np.testing.assert_allclose(pin.exp3(x[3:]), _rotation(arm, Q0), atol=1e-15)
    assert arm.joint_positions(Q0).shape == (8, 3)


@pytest.mark.parametrize("name", list(ARMS))
def test_pose_jacobian_and_drift_equal_pinocchio_and_finite_differences(name: str) -> None:
    arm = ARMS[name]()
    rng = np.random.default_rng(3)
    q, qd = rng.uniform(-2.0, 2.0, arm.n), rng.normal(size=arm.n)
    J, h = arm.J(q), arm.h(q, qd)
    frame_J = pin.computeFrameJacobian(arm.model, arm.data, q, arm.frame, pin.LOCAL_WORLD_ALIGNED)
    np.testing.assert_allclose(J, frame_J, atol=1e-14)
    pin.forwardKinematics(arm.model, arm.data, q, qd, np.zeros(arm.n))
    acc = pin.getFrameClassicalAcceleration(arm.model, arm.data, arm.frame, pin.LOCAL_WORLD_ALIGNED)
    np.testing.assert_allclose(h, np.concatenate((acc.linear, acc.angular)), atol=1e-14)
    eps = 1e-6
    # the linear rows: ṗ = J_lin q̇; the angular rows: ω, with R(q + ε q̇) ≈ exp(ε ω) R(q)
    p = lambda q: arm.f(q)[:3]  # noqa: E731
    np.testing.assert_allclose((p(q + eps * qd) - p(q - eps * qd)) / (2 * eps), J[:3] @ qd, atol=1e-8)
    R0 = _rotation(arm, q)
    turn = lambda q: pin.log3(_rotation(arm, q) @ R0.T)  # noqa: E731
    omega = (turn(q + eps * qd) - turn(q - eps * qd)) / (2 * eps)
    np.testing.assert_allclose(omega, J[3:] @ qd, atol=1e-8)
    # h = J̇ q̇: the Jacobian's change along q̇
    J_dot = (arm.J(q + eps * qd) - arm.J(q - eps * qd)) / (2 * eps)
    np.testing.assert_allclose(J_dot @ qd, h, atol=1e-7 * (1 + np.abs(h).max()))


@pytest.mark.parametrize("name", list(ARMS))
@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), speed=st.sampled_from([0.0, 1.0, 10.0]))
def test_compiled_pose_terms_equal_pinocchio(name: str, seed: int, speed: float) -> None:
    arm = ARMS[name]()
    rng = np.random.default_rng(seed)
    q, qd = rng.uniform(-np.pi, np.pi, arm.n), speed * rng.normal(size=arm.n)
    x_d = arm.f(q) + np.concatenate((0.01 * rng.normal(size=3), np.zeros(3)))
    x_d[3:] = pin.log3(pin.exp3(0.05 * rng.normal(size=3)) @ _rotation(arm, q))
    got = _compiled(arm, q, qd, x_d)
    for key, want in (("J", arm.J(q)), ("h", arm.h(q, qd)), ("e", arm.task_error(q, x_d))):
        scale = max(1.0, float(np.abs(want).max()))
        np.testing.assert_allclose(got[key], want, rtol=0, atol=1e-10 * scale, err_msg=key)
    np.testing.assert_allclose(got["x"][:3], arm.f(q)[:3], atol=1e-12)
    # the rotation vector itself may differ in sign at θ = π: the rotation it stands for may not
    np.testing.assert_allclose(pin.exp3(got["x"][3:]), _rotation(arm, q), atol=1e-12)


def test_random_pose_chains_and_trees_equal_pinocchio() -> None:
    """Rolled loops for these 3 to 9 joints; the unrolled terms of a pose task are checked on the
    URDF arms."""
    for seed in range(12):
        arm = random_chain(seed, 3 + seed % 7, tree=bool(seed % 2), axes=POSE_AXES)
        rng = np.random.default_rng(seed)
        q, qd = rng.uniform(-np.pi, np.pi, arm.n), 3.0 * rng.normal(size=arm.n)
        x_d = arm.f(q) + 0.02 * rng.normal(size=6)
        got = _compiled(arm, q, qd, x_d, rolled=True)
        for key, want in (("J", arm.J(q)), ("h", arm.h(q, qd)), ("e", arm.task_error(q, x_d))):
            scale = max(1.0, float(np.abs(want).max()))
            np.testing.assert_allclose(got[key], want, rtol=0, atol=1e-10 * scale, err_msg=f"{seed} {key}")


def _random_rotations(count: int, seed: int) -> list[np.ndarray]:
    """Rotations of random axes at angles across (0, π], many of them near 0 and near π."""
    rng = np.random.default_rng(seed)
    angles = [1e-12, 1e-9, 1e-6, 1e-4, 9.99e-4, 1e-3, 1.001e-3, 0.1, 1.0, 2.0, 3.0]
    angles += [math.pi - d for d in (1.1e-2, 1e-2, 9e-3, 1e-3, 1e-5, 1e-7)]
    angles += list(rng.uniform(0.0, math.pi, count))
    out = []
    for theta in angles:
        axis = rng.normal(size=3)
        out.append(pin.exp3(theta * axis / np.linalg.norm(axis)))
    return out


def test_log_map_equals_pinocchio() -> None:
    for R in _random_rotations(200, 0):
        want = pin.log3(R)
        got = np.array(log3(tuple(R.ravel())))
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-14, err_msg=f"θ = {np.linalg.norm(want)}")
        np.testing.assert_allclose(np.array(exp3(*want)).reshape(3, 3), R, atol=1e-14)
        np.testing.assert_allclose(np.array(exp3(*want)).reshape(3, 3), pin.exp3(want), atol=1e-15)


def test_log_map_at_pi_is_a_rotation_vector_of_the_rotation() -> None:
    """At θ = π, ±θ a are both log R: either will do, as long as it gives R back."""
    rng = np.random.default_rng(1)
    for axis in [*np.eye(3), *rng.normal(size=(20, 3))]:
        R = pin.exp3(math.pi * axis / np.linalg.norm(axis))
        got = np.array(log3(tuple(R.ravel())))
        assert np.linalg.norm(got) == pytest.approx(math.pi, abs=1e-12)
        np.testing.assert_allclose(np.array(exp3(*got)).reshape(3, 3), R, atol=1e-12)


def test_orientation_error_and_its_derivative() -> None:
    """e_o = log(R_d Rᵀ): a rotation δ of the frame (in the world) gives e_o = −δ; and at R = R_d
    the error changes as ė = −J q̇ on every row, so that J q̈ = b gives ë + K_D ė + K_P e ≈ 0."""
    arm = ARMS["panda"]()
    rng = np.random.default_rng(2)
    q, qd = Q0 + 0.2 * rng.normal(size=7), rng.normal(size=7)
    x = arm.f(q)
    delta = 0.01 * rng.normal(size=3)
    x_d = np.concatenate((x[:3], pin.log3(pin.exp3(-delta) @ _rotation(arm, q))))
    np.testing.assert_allclose(arm.task_error(q, x_d), np.concatenate((np.zeros(3), -delta)), atol=1e-15)
    eps = 1e-6
    e_dot = (arm.task_error(q + eps * qd, x) - arm.task_error(q - eps * qd, x)) / (2 * eps)
    np.testing.assert_allclose(e_dot, -arm.J(q) @ qd, atol=1e-8)


@pytest.mark.parametrize("d", [0.0, 10.0])
@pytest.mark.parametrize("method", ["MBP", "MTIWN", "MBSIWP"])
def test_compiled_pose_step_equals_reference_step(method: str, d: float) -> None:
    arm = ARMS["panda"]()
    rng = np.random.default_rng(4)
    for _ in range(5):
        q, qd = Q0 + 0.3 * rng.normal(size=7), rng.normal(size=7)
        x_d = arm.f(q) + np.concatenate((0.01 * rng.normal(size=3), np.zeros(3)))
        x_d[3:] = pin.log3(pin.exp3(0.02 * rng.normal(size=3)) @ _rotation(arm, q))
        ref = TaskReference(x_d, *rng.normal(size=(3, 6)))
        scheme = Scheme(method, damping=d, gravity_compensation=True)
        want, got = scheme.step(arm, q, qd, ref), CompiledStep(arm, scheme)(q, qd, ref)
        np.testing.assert_allclose(got.qdd, want.qdd, rtol=1e-8, atol=1e-9 * (1 + np.abs(want.qdd).max()))
        np.testing.assert_allclose(got.tau, want.tau, rtol=1e-8, atol=1e-9 * (1 + np.abs(want.tau).max()))


def _experiment(method: str, damping: float, task: dict | None = None, **control: object) -> object:
    config = {
        "robot": {"model": "panda", "space": "pose"},
        "task": task or {},
        "control": {"method": method, "damping": damping, **control},
    }
    return build(parse_config(config), name=method)


def _same_metrics(a: dict, b: dict, tolerance: float = 1e-9) -> None:
    for key, value in b.items():
        assert a[key] == pytest.approx(value, rel=tolerance, abs=0, nan_ok=True), key


@pytest.mark.slow  # a second or more
@pytest.mark.parametrize("d", [0.0, 10.0], ids=["undamped", "damped"])
@pytest.mark.parametrize("method", ["MBP", "MTIWN"])
@pytest.mark.parametrize("path", ["line", "circle"])
def test_panda_tracks_the_pose_to_a_millimetre_and_a_milliradian(path: str, method: str, d: float) -> None:
    e = _experiment(method, d, CIRCLE if path == "circle" else None)
    ref = simulate(e.robot, e.task, e.scheme, e.q0)
    fast = simulate_fast(e.robot, e.task, e.scheme, e.q0)
    assert not ref.diverged and fast.samples == ref.samples
    metrics = ref.metrics()
    assert metrics["peak_tracking_error"] < 1e-3
    assert 0 < metrics["peak_orientation_error"] < 1e-3
    _same_metrics(fast.metrics(), metrics)
    np.testing.assert_allclose(fast.x, ref.x, rtol=0, atol=1e-10)
    np.testing.assert_allclose(fast.orientation_error, ref.orientation_error, rtol=0, atol=1e-12)
    assert ref.x.shape == ref.x_d.shape == (ref.samples, 3)
    assert "orientation_error" in ref.columns()


@pytest.mark.parametrize(
    "task",
    [
        {"path": "waypoints", "points": [[0.35, 0.05, 0.45], [0.3, -0.05, 0.5]], "accel": 1.0},
        {"path": "line", "direction": [1.0, -1.0, 0.5], "length": 0.1},
    ],
    ids=["waypoints", "line"],
)
def test_pose_tasks_compiled_equal_reference_with_a_preview_and_a_hold(task: dict) -> None:
    e = _experiment("MBIWP", 10.0, task, hold=0.1)
    fast, ref = compiled_simulator(e), reference_simulator(e)
    assert fast.samples == ref.samples
    _same_metrics(fast.metrics(), ref.metrics())
    assert ref.metrics()["peak_orientation_error"] < 1e-3


def test_pose_file_task(tmp_path: Path) -> None:
    arm = ARMS["panda"]()
    line = LineTask.from_start(arm.f(Q0)[:3], [0.0, 1.0, 1.0], 0.1, 1.0)
    t = np.arange(0.0, line.duration + 1e-9, 0.01)
    x, xd, xdd = line.desired_many(t)
    rows = np.column_stack((t, x, xd, xdd))
    header = "t,x,y,z,xd,yd,zd,xdd,ydd,zdd"
    np.savetxt(tmp_path / "traj.csv", rows, delimiter=",", header=header, comments="")
    (tmp_path / "pose.toml").write_text(
        '[robot]\nmodel = "panda"\nspace = "pose"\n[task]\npath = "file"\nfile = "traj.csv"\n'
    )
    e = load(tmp_path / "pose.toml")
    fast, ref = compiled_simulator(e), reference_simulator(e)
    _same_metrics(fast.metrics(), ref.metrics())
    assert ref.metrics()["peak_orientation_error"] < 1e-3


def test_a_bounded_pose_run_keeps_the_limits_and_the_pose() -> None:
    e = _experiment("MBIWP", 10.0, CIRCLE, bounded=True)
    run = compiled_simulator(e)
    results = run.results()
    assert not run.diverged and results["relaxed_steps"] == 0
    assert results["peak_torque_ratio"] <= 1 + 1e-9 and results["peak_speed_ratio"] <= 1 + 1e-9
    assert results["min_position_margin"] >= 0
    assert results["peak_tracking_error"] < 1e-3 and results["peak_orientation_error"] < 1e-3
    # the reference bounded step (ProxSuite) on a shorter line: the same run
    e = _experiment("MBP", 10.0, {"length": 0.1}, bounded=True)
    fast, ref = compiled_simulator(e), reference_simulator(e)
    for key in ("peak_tracking_error", "peak_orientation_error", "peak_torque_norm", "work"):
        assert fast.metrics()[key] == pytest.approx(ref.metrics()[key], rel=1e-5), key


def test_pose_under_mujoco_tracks_the_pose() -> None:
    e = _experiment("MTIWN", 10.0, {"length": 0.1}, plant="mujoco")
    run = compiled_simulator(e)
    results = run.results()
    assert results["peak_tracking_error"] < 1e-3 and results["peak_orientation_error"] < 1e-3
    assert results["peak_deviation_from_ideal"] < 1e-3


def test_pose_batch_equals_single_runs() -> None:
    e = _experiment("MBP", 10.0)
    arm = e.robot
    rng = np.random.default_rng(6)
    B = 4
    q0 = e.q0 + np.radians(3.0) * rng.standard_normal((B, arm.n))
    direction, length = rng.normal(size=(B, 3)), rng.uniform(0.05, 0.15, B)
    cols = run_batch(
        arm, q0, direction, length, 1.0, BatchControl(method="MTIWN", damping=10.0, gravity_compensation=True)
    )
    # the batch's start orientations are the compiled log map's (at θ ≈ π: round-off apart)
    for i in range(B):
        x0 = arm.f(q0[i])
        task = PoseTask(LineTask.from_start(x0[:3], direction[i], length[i], 1.0), tuple(x0[3:]))
        scheme = Scheme("MTIWN", damping=10.0, gravity_compensation=True)
        single = simulate_fast(arm, task, scheme, q0[i]).metrics()
        for key, value in single.items():
            assert cols[key][i] == pytest.approx(value, rel=1e-9, abs=1e-15, nan_ok=True), (i, key)


def test_a_position_task_has_no_orientation_error(tmp_path: Path) -> None:
    from mintorque.report.outputs import run_row, write_rows

    e = build(parse_config({"robot": {"model": "panda"}, "task": {"length": 0.05}}))
    run = compiled_simulator(e)
    assert math.isnan(run.metrics()["peak_orientation_error"]) and run.orientation_error is None
    assert math.isnan(simulate(e.robot, e.task, e.scheme, e.q0).metrics()["peak_orientation_error"])
    write_rows(tmp_path / "metrics.csv", [run_row(run)])
    header, row = (tmp_path / "metrics.csv").read_text().splitlines()
    cells = dict(zip(header.split(","), row.split(","), strict=True))
    assert cells["peak_orientation_error"] == ""


def test_the_example_holds_the_pose() -> None:
    e = load(EXAMPLES / "panda_pose.toml")
    assert e.robot.pose
    results = compiled_simulator(e).results()
    assert results["peak_tracking_error"] < 1e-3 and results["peak_orientation_error"] < 1e-3


def test_bad_pose_input() -> None:
    with pytest.raises(ConfigError, match=r"^robot.space: 'pose' is for URDF arms") as error:
        build(parse_config({"robot": {"space": "pose"}}))
    assert "\n" not in str(error.value)
    arm = random_chain(0, 5, axes=POSE_AXES)
    with pytest.raises(SingularityError, match="a task of 6 rows needs at least 6 joints"):
        simulate(arm, _experiment("MBP", 0.0).task, Scheme("MBP"), np.zeros(5))
    with pytest.raises(ValueError, match="axes"):
        PinocchioArm(arm.model, arm.frame, (0, 1, 3))


def test_a_pose_sweep(monkeypatch: pytest.MonkeyPatch) -> None:
    """Pose lines run through the compiled batch, with the metrics of single runs."""
    from mintorque.sweeps import chunks
    from mintorque.sweeps.spec import parse_sweep

    batches: list[int] = []
    run_batch = chunks._run_batch
    monkeypatch.setattr(
        chunks, "_run_batch", lambda group, j: (batches.append(len(group)), run_batch(group, j))[1]
    )
    robot, task = {"model": "panda", "space": "pose"}, {"length": 0.05}
    sweep = parse_sweep({"robot": robot, "task": task, "grid": {"control.damping": [0.0, 10.0]}})
    rows = chunks.evaluate_chunk(sweep, 0).table.to_pylist()
    assert batches == [2]
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert all(0 < r["peak_orientation_error"] < 1e-3 and r["peak_tracking_error"] < 1e-3 for r in rows)
    for row in rows:
        config = {"robot": robot, "task": task, "control": {"damping": row["control.damping"]}}
        single = compiled_simulator(build(parse_config(config))).results()
        for key in ("torque_norm_sq_integral", "peak_orientation_error", "final_joint_speed"):
            assert row[key] == pytest.approx(single[key], rel=1e-8), key


# --------------------------------------------------------------------- turning through waypoints
#: three waypoints beside the Panda's start, turning the tool about two axes and back
TURNS = {
    "path": "waypoints",
    "points": [[0.40, 0.0, 0.45], [0.40, 0.15, 0.45], [0.30, 0.15, 0.50]],
    "orientation": [[0.0, 0.0, 0.5], [0.3, 0.0, 0.5], [0.0, 0.0, 0.0]],
    "accel": 0.5,
}


def test_turning_waypoints_reference_is_consistent() -> None:
    """ω_d is the angular velocity of R_d and ω̇_d its rate (finite differences); each waypoint is
    reached in the orientation exp(ρ_i) R_0 and the last one is held."""
    from scipy.spatial.transform import Rotation

    task = _experiment("MBP", 0.0, TURNS).task
    assert isinstance(task, PoseTask) and len(task.turns) == 3
    dt = 1e-5
    t = np.linspace(2 * dt, task.duration + 0.2, 997)  # from t > 0: the profile starts at rest
    x, xd, xdd = task.desired_many(t)
    xp, xdp, _ = task.desired_many(t + dt)
    xm, xdm, _ = task.desired_many(t - dt)
    R, Rp, Rm = (Rotation.from_rotvec(v[:, 3:]) for v in (x, xp, xm))
    omega = ((Rp * R.inv()).as_rotvec() - (Rm * R.inv()).as_rotvec()) / (2 * dt)
    np.testing.assert_allclose(omega, xd[:, 3:], rtol=0, atol=1e-7)
    np.testing.assert_allclose((xdp[:, 3:] - xdm[:, 3:]) / (2 * dt), xdd[:, 3:], rtol=0, atol=1e-5)
    assert np.abs(xd[:, 3:]).max() > 0.5 and np.abs(xdd[:, 3:]).max() > 1.0  # it does turn
    start = Rotation.from_rotvec(task.rotation)
    ends = np.cumsum(task.position.times)
    at_ends = Rotation.from_rotvec(task.desired_many(ends)[0][:, 3:])
    for i, turn in enumerate(TURNS["orientation"]):
        target = Rotation.from_rotvec(turn) * start
        assert (at_ends[i] * target.inv()).magnitude() < 1e-12
    late = task.desired_many(np.array([task.duration, task.duration + 1.0]))
    assert (Rotation.from_rotvec(late[0][1, 3:]) * start.inv()).magnitude() < 1e-12  # back to R_0
    assert np.all(late[1][:, 3:] == 0) and np.all(late[2][:, 3:] == 0)


@pytest.mark.slow  # a second or more
@pytest.mark.parametrize("method", ["MBIWP", "MTSIWN"])
def test_panda_follows_turning_orientations_to_a_millimetre_and_a_milliradian(method: str) -> None:
    e = _experiment(method, 10.0, TURNS)
    fast, ref = compiled_simulator(e), reference_simulator(e)
    metrics = ref.metrics()
    assert metrics["peak_tracking_error"] < 1e-3
    assert 0 < metrics["peak_orientation_error"] < 1e-3
    _same_metrics(fast.metrics(), metrics)
    held = _experiment(method, 10.0, {k: v for k, v in TURNS.items() if k != "orientation"})
    held_cost = reference_simulator(held).metrics()["torque_norm_sq_integral"]
    assert held_cost != metrics["torque_norm_sq_integral"]


def test_bad_orientation_targets() -> None:
    def error(task: dict, robot: dict | None = None) -> str:
        with pytest.raises(ConfigError) as caught:
            build(parse_config({"robot": robot or {"model": "panda", "space": "pose"}, "task": task}))
        assert "\n" not in str(caught.value)
        return str(caught.value)

    assert "needs a pose task" in error(TURNS, {"model": "panda"})
    assert "one rotation per waypoint (3), got 2" in error({**TURNS, "orientation": TURNS["orientation"][:2]})
    assert error({**TURNS, "orientation": []}).startswith("task.orientation")
    assert error({**TURNS, "orientation": [[0.0, 0.0]] * 3}).startswith("task.orientation")
    assert error({**TURNS, "orientation": [[0.0, 0.0, math.nan]] * 3}).startswith("task.orientation")
    assert error({**TURNS, "orientation": [[0.0, 0.0, 1e308]] * 3}).startswith("task.orientation")
    assert "only for path = 'waypoints'" in error({**CIRCLE, "orientation": [[0.0, 0.0, 0.1]]})


def test_a_sweep_turns_one_waypoint() -> None:
    from mintorque.sweeps.chunks import evaluate_chunk
    from mintorque.sweeps.spec import parse_sweep

    turns = [[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    grid = {"task.orientation.1": turns}
    sweep = parse_sweep({"robot": {"model": "panda", "space": "pose"}, "task": TURNS, "grid": grid})
    rows = evaluate_chunk(sweep, 0).table.to_pylist()
    assert [r["task.orientation.1"] for r in rows] == turns
    assert all(r["status"] == "ok" and 0 < r["peak_orientation_error"] < 1e-3 for r in rows)
    assert rows[0]["torque_norm_sq_integral"] != rows[1]["torque_norm_sq_integral"]
