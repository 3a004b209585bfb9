"""URDF arms through Pinocchio, and MuJoCo as the plant."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from mintorque import PlanarArm
from mintorque.cli import run as cli
from mintorque.experiment import build, parse_config
from mintorque.robots.urdf import load_urdf, panda
from mintorque.runner import compiled_simulator, reference_simulator, seed_experiments
from mintorque.schemes import SEED_ORDER
from mintorque.simulation.plants import MujocoPlant

EPS = 1e-6


def planar_urdf(arm: PlanarArm) -> str:
    """A URDF of a planar arm written by hand: revolute z joints, links along x."""
    links, joints = ['<link name="base"/>'], []
    for i, (m, c, inertia) in enumerate(zip(arm.masses, arm.com, arm.inertias, strict=True)):
        links.append(
            f'<link name="link{i + 1}"><inertial><origin xyz="{c} 0 0"/><mass value="{m}"/>'
            f'<inertia ixx="0" ixy="0" ixz="0" iyy="{inertia}" iyz="0" izz="{inertia}"/></inertial></link>'
        )
        parent = "base" if i == 0 else f"link{i}"
        offset = 0.0 if i == 0 else arm.lengths[i - 1]
        joints.append(
            f'<joint name="joint{i + 1}" type="revolute"><parent link="{parent}"/><child link="link{i + 1}"/>'
            f'<origin xyz="{offset} 0 0"/><axis xyz="0 0 1"/>'
            f'<limit effort="50" lower="-10" upper="10" velocity="10"/></joint>'
        )
    links.append('<link name="tip"/>')
    joints.append(
        f'<joint name="tip_joint" type="fixed"><parent link="link{arm.n}"/><child link="tip"/>'
        f'<origin xyz="{arm.lengths[-1]} 0 0"/></joint>'
    )
    return f'<robot name="planar">{"".join(links)}{"".join(joints)}</robot>'


def test_urdf_of_a_planar_arm_equals_the_planar_model(tmp_path: Path) -> None:
    arm = PlanarArm.uniform(4, [3.0, 2.0, 1.5, 1.0], [0.7, 0.6, 0.5, 0.4])
    path = tmp_path / "planar.urdf"
    path.write_text(planar_urdf(arm))
    urdf = load_urdf(path, "tip", "planar", gravity=[0.0, 0.0, 0.0])
    assert urdf.torque_limits == (50.0,) * 4
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, qd = rng.normal(size=4), rng.normal(size=4)
        np.testing.assert_allclose(urdf.M(q), arm.M(q), atol=1e-10)
        np.testing.assert_allclose(urdf.S(q, qd) @ qd, arm.S(q, qd) @ qd, atol=1e-10)
        np.testing.assert_allclose(urdf.J(q), arm.J(q), atol=1e-10)
        np.testing.assert_allclose(urdf.h(q, qd), arm.h(q, qd), atol=1e-10)
        np.testing.assert_allclose(urdf.f(q), arm.f(q), atol=1e-10)


def test_panda_coriolis_is_christoffel_skew() -> None:
    """Pinocchio's S for the Panda: Ṁ − 2S skew-symmetric, Ṁ by central differences."""
    arm = panda()
    rng = np.random.default_rng(1)
    for _ in range(10):
        q, qd = 0.8 * rng.normal(size=7), rng.normal(size=7)
        Mdot = (arm.M(q + EPS * qd) - arm.M(q - EPS * qd)) / (2 * EPS)
        N = Mdot - 2 * arm.S(q, qd)
        np.testing.assert_allclose(N, -N.T, atol=1e-6)
        Jdot = (arm.J(q + EPS * qd) - arm.J(q - EPS * qd)) / (2 * EPS)
        np.testing.assert_allclose(arm.h(q, qd), Jdot @ qd, atol=1e-6)


@pytest.mark.parametrize("robot", ["planar", "panda"])
def test_mujoco_model_is_the_same_arm(robot: str) -> None:
    """MuJoCo's inertia and bias forces equal the model's: one description, two engines."""
    import mujoco

    arm = PlanarArm.uniform(3, 10.0, 1.0, gravity_vector=(0.0, -9.81)) if robot == "planar" else panda()
    plant = MujocoPlant(arm, 1e-3)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q, qd = 0.7 * rng.normal(size=arm.n), rng.normal(size=arm.n)
        np.testing.assert_allclose(plant.inertia(q), arm.M(q), atol=1e-10)
        plant.data.qpos[plant._index], plant.data.qvel[plant._index] = q, qd
        mujoco.mj_forward(plant.model, plant.data)
        np.testing.assert_allclose(plant.data.qfrc_bias[plant._index], arm.n_vec(q, qd), atol=1e-9)
        np.testing.assert_allclose(plant.data.qfrc_passive, 0.0, atol=1e-15)  # no friction, no damping


@pytest.mark.slow
def test_seed_long_path_under_mujoco_stays_within_a_millimetre_of_the_ideal_run() -> None:
    experiments = [e for e in seed_experiments(plant="mujoco") if e.task.name == "long"]
    assert len(experiments) == 12
    for experiment in experiments:
        run = compiled_simulator(experiment)
        assert not run.diverged
        assert run.origin.plant == "mujoco"
        assert run.extra["peak_deviation_from_ideal"] < 1e-3, experiment.name


def test_mujoco_deviation_is_the_zero_order_hold() -> None:
    """MuJoCo holds τ over a sample where the ideal plant holds q̈: the gap shrinks with Ts."""
    gaps = []
    for ts in (2e-3, 1e-3):
        config = {"task": {"path": "short"}, "control": {"method": "MTN", "plant": "mujoco", "ts": ts}}
        gaps.append(compiled_simulator(build(parse_config(config))).extra["peak_deviation_from_ideal"])
    assert gaps[1] < 0.7 * gaps[0]


@pytest.mark.slow  # a second or more
def test_panda_runs_every_scheme_on_a_line_in_space() -> None:
    for damping in (0.0, 10.0):
        for method in SEED_ORDER:
            config = {"robot": {"model": "panda"}, "control": {"method": method, "damping": damping}}
            experiment = build(parse_config(config))
            assert experiment.task.x0.__len__() == 3 and experiment.scheme.gravity_compensation
            run = reference_simulator(experiment)
            metrics = run.metrics()
            assert not metrics["diverged"], method
            assert metrics["peak_tracking_error"] < 1e-3, (method, damping)


@pytest.mark.slow  # a second or more
def test_panda_under_mujoco_tracks_the_line(tmp_path: Path) -> None:
    example = Path(__file__).parent.parent / "examples" / "panda_line.toml"
    out = tmp_path / "panda"
    assert cli(["simulate", str(example), "--out", str(out)]) == 0
    header, row = (out / "metrics.csv").read_text().splitlines()
    values = dict(zip(header.split(","), row.split(","), strict=True))
    assert values["plant"] == "mujoco" and "peak_torque_j7" in values
    assert float(values["peak_deviation_from_ideal"]) < 3e-3
    assert float(values["peak_tracking_error"]) < 3e-3


BAD = {
    "not xml": ("<robot", "robot.urdf: "),
    "not a urdf": ("<mujoco/>", "is not a URDF"),
    "broken model": (
        '<robot name="r"><link name="a"/><joint name="j" type="revolute"><parent link="a"/>'
        '<child link="missing"/><axis xyz="0 0 1"/><limit effort="1" velocity="1" lower="-1" '
        'upper="1"/></joint></robot>',
        "joint 'j' names a link 'missing' the file does not have",
    ),
    "a loop below the root": (
        '<robot name="r"><link name="a"/><link name="b"/><link name="c"/>'
        '<joint name="j1" type="fixed"><parent link="a"/><child link="b"/></joint>'
        '<joint name="j2" type="fixed"><parent link="b"/><child link="c"/></joint>'
        '<joint name="j3" type="fixed"><parent link="c"/><child link="b"/></joint></robot>',
        "link 'b' is the child of two joints ('j1' and 'j3')",
    ),
    "a loop through every link": (
        '<robot name="r"><link name="a"/><link name="b"/>'
        '<joint name="j1" type="fixed"><parent link="a"/><child link="b"/></joint>'
        '<joint name="j2" type="fixed"><parent link="b"/><child link="a"/></joint></robot>',
        "so there is no root: a loop",
    ),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_urdf(case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text, expected = BAD[case]
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(text)
    exp = tmp_path / "exp.toml"
    exp.write_text(f'[robot]\nmodel = "urdf"\nurdf = "{urdf}"\nframe = "tip"\nq0_deg = [0.0]\n')
    assert cli(["simulate", str(exp), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and expected in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("robot", "task", "expected"),
    [
        ('model = "urdf"\nurdf = "URDF"\nframe = "nope"\nq0_deg = [0, 0, 0, 0]', "", "no frame 'nope'"),
        ('model = "urdf"\nurdf = "missing.urdf"\nframe = "tip"\nq0_deg = [0]', "", "no such file"),
        ('model = "panda"', 'path = "line"\nlength = 3.0', "leaves the reachable workspace"),
        ('model = "panda"', 'path = "long"', "planar paths"),
        ('model = "panda"', 'path = "line"\ndirection = [1.0, 0.0]', "needs 3 components"),
        ('model = "panda"\nmass = 3.0', "", "robot.mass: only for model = 'planar'"),
        ('model = "urdf"\nurdf = "URDF"\nframe = "tip"', "", "robot.q0_deg: needed"),
    ],
)
def test_bad_robot_or_task(
    robot: str, task: str, expected: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(planar_urdf(PlanarArm.uniform(4, 1.0, 0.5)))
    exp = tmp_path / "exp.toml"
    exp.write_text(f"[robot]\n{robot.replace('URDF', str(urdf))}\n[task]\n{task}\n")
    assert cli(["simulate", str(exp), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and expected in err, err
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_reproduce_panda(tmp_path: Path) -> None:
    out = tmp_path / "panda"
    assert cli(["reproduce", "--robot", "panda", "--no-optimum", "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert len(rows) == 16 + 16  # the eight schemes undamped and damped, then bounded
    free = [r for r in rows if r["bounded"] == "False"]
    bounded = [r for r in rows if r["bounded"] == "True"]
    # without bounds the whipping schemes ask for several times the rated joint speed
    assert max(float(r["peak_speed_ratio"]) for r in free) > 5
    for r in bounded:  # bounded: every limit of the URDF kept, and the line tracked within 1 mm
        assert float(r["peak_speed_ratio"]) <= 1 + 1e-9 and float(r["peak_torque_ratio"]) <= 1 + 1e-9
        assert float(r["min_position_margin"]) >= -1e-9
        assert r["relaxed_steps"] == "0" and float(r["peak_tracking_error"]) < 1e-3
    for name in (
        "norms",
        "joints",
        "motion",
        "work_impulse",
        "damping",
        "bounded",
        "speeds",
        "speeds_damped",
    ):
        assert (out / "line" / f"{name}.png").exists()
    assert (out / "line" / "motion.gif").exists()  # MTN and MBP moving, side by side
    assert (out / "index.html").read_text().count("line/motion.gif") == 1


def test_experiments_on_one_urdf_load_it_once_and_keep_their_own_limits(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from mintorque.experiment import build, parse_config
    from mintorque.robots.urdf import panda_urdf_path

    a = build(parse_config({"robot": {"model": "panda"}}))
    b = build(parse_config({"robot": {"model": "panda", "torque_limits": [1.0] * 7}}))
    assert a.robot.model is b.robot.model  # loaded once (a sweep builds one experiment per rollout)
    assert b.robot.torque_limits == (1.0,) * 7 and a.robot.torque_limits != b.robot.torque_limits
    # a URDF file that changes is read again
    file = tmp_path / "arm.urdf"
    text = panda_urdf_path().read_text()
    file.write_text(text)
    robot = {
        "model": "urdf",
        "urdf": str(file),
        "frame": "panda_hand_tcp",
        "lock": ["panda_finger_joint1", "panda_finger_joint2"],
        "q0_deg": [0.0, -45.0, 0.0, -135.0, 0.0, 90.0, 45.0],
    }
    first = build(parse_config({"robot": robot, "control": {"method": "MTN"}}))
    assert (
        build(parse_config({"robot": robot, "control": {"method": "MTN"}})).robot.model is first.robot.model
    )
    file.write_text(text.replace('<mass value="0.73"', '<mass value="0.74"', 1) + "\n")
    second = build(parse_config({"robot": robot, "control": {"method": "MTN"}}))
    assert second.robot.model is not first.robot.model
