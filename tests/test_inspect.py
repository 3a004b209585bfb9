"""Your own arm: `mintorque inspect` says its joints in q0's order, the locked ones, the frames, f(q0),
the redundancy and g(q0) against the limits; `simulate` warns of a task without redundancy, of
gravity alone beyond a limit and of a task that gave way; a circle can be given from its start;
`simulate --optimum` measures the run against the optimum in the scheme's own measure."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from tests.test_reliability import cli, write

from mintorque.experiment import load
from mintorque.optimum import TrajectoryProblem, multistart, run_cost
from mintorque.runner import compiled_simulator, local_starts


def branched_urdf() -> str:
    """A torso joint, then two arms of two joints each (left first in the file), tips at their ends:
    a tree, whose q0 order is Pinocchio's depth-first order of the joints."""

    def link(name: str) -> str:
        return (
            f'<link name="{name}"><inertial><origin xyz="0.25 0 0"/><mass value="1"/>'
            '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>'
        )

    def joint(name: str, parent: str, child: str, xyz: str, axis: str = "0 0 1") -> str:
        return (
            f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}"/><axis xyz="{axis}"/>'
            '<limit effort="40" lower="-2" upper="2" velocity="3"/></joint>'
        )

    parts = ['<link name="base"/>', link("torso"), joint("torso_joint", "base", "torso", "0 0 0")]
    for side, y in (("left", "0.2"), ("right", "-0.2")):
        parts += [link(f"{side}_upper"), link(f"{side}_lower"), f'<link name="{side}_tip"/>']
        parts.append(joint(f"{side}_shoulder", "torso", f"{side}_upper", f"0 {y} 0"))
        parts.append(joint(f"{side}_elbow", f"{side}_upper", f"{side}_lower", "0.5 0 0", "0 1 0"))
        parts.append(
            f'<joint name="{side}_tip_joint" type="fixed"><parent link="{side}_lower"/>'
            f'<child link="{side}_tip"/><origin xyz="0.5 0 0"/></joint>'
        )
    return f'<robot name="branched">{"".join(parts)}</robot>'


BRANCHED = (
    '[robot]\nmodel = "urdf"\nurdf = "tree.urdf"\nframe = "left_tip"\nlock = ["right_elbow"]\n'
    "q0_deg = [10, 20, 30, 40]\ngravity = [0, 0, -9.81]\n"
)


def test_inspect_the_panda() -> None:
    status, said = cli(["inspect", "--json", "examples/panda_line.toml"])
    assert status == 0, said
    info = json.loads(said)
    assert [j["joint"] for j in info["joints"]] == [f"panda_joint{i}" for i in range(1, 8)]
    assert [j["q0"] for j in info["joints"]] == pytest.approx([0, -45, 0, -135, 0, 90, 45])
    assert [j["torque_limit"] for j in info["joints"]] == [87.0] * 4 + [12.0] * 3
    assert [j["joint"] for j in info["locked"]] == ["panda_finger_joint1", "panda_finger_joint2"]
    assert info["frame"] == "panda_hand_tcp" and info["frames"][0] == "panda_hand_tcp"
    assert info["redundancy"] == 4 and info["task_rows"] == 3
    experiment = load("examples/panda_line.toml")
    np.testing.assert_allclose(info["x0"], experiment.robot.f(experiment.q0), atol=1e-12)
    np.testing.assert_allclose(
        [j["gravity"] for j in info["joints"]], experiment.robot.g(experiment.q0), atol=1e-9
    )
    assert info["warnings"] == []
    status, text = cli(["inspect", "examples/panda_line.toml"])
    assert status == 0 and "redundancy n − m = 7 − 3 = 4" in text and "panda_finger_joint1" in text


def test_inspect_a_branched_arm_gives_q0_order_locks_and_frames(tmp_path: Path) -> None:
    (tmp_path / "tree.urdf").write_text(branched_urdf())
    status, said = cli(["inspect", "--json", str(write(tmp_path, BRANCHED))])
    assert status == 0, said
    info = json.loads(said)
    # depth-first: the torso, the whole left arm, then what is left of the right one
    assert [j["joint"] for j in info["joints"]] == [
        "torso_joint",
        "left_shoulder",
        "left_elbow",
        "right_shoulder",
    ]
    assert [j["q0"] for j in info["joints"]] == pytest.approx([10, 20, 30, 40])
    assert info["locked"] == [{"joint": "right_elbow", "held_at": 0.0}]
    assert set(info["frames"][:2]) == {"left_tip", "right_tip"}  # the ends of the branches first
    assert info["redundancy"] == 1
    experiment = load(write(tmp_path, BRANCHED + '[task]\npath = "line"\nlength = 0.01\n'))
    np.testing.assert_allclose(info["x0"], experiment.robot.f(experiment.q0), atol=1e-12)
    # a wrong frame lists the likely ones first
    status, said = cli(["inspect", str(write(tmp_path, BRANCHED.replace('"left_tip"', '"hand"')))])
    assert (
        status == 2 and "no frame 'hand'" in said and "end-effector-like first: left_tip, right_tip" in said
    )


def test_warnings_of_no_redundancy_and_of_gravity_beyond_a_limit(tmp_path: Path) -> None:
    """A 2-link arm on a 2-D task has no redundancy; 10 kg links under gravity need more than 5 N·m."""
    text = (
        "[robot]\nlinks = 2\nmass = 10.0\nq0_deg = [30, 60]\ngravity = [0, -9.81]\ntorque_limits = [5, 500]\n"
        '[task]\npath = "line"\ndirection = [0, 1]\nlength = 0.1\n'
    )
    file = write(tmp_path, text)
    status, said = cli(["inspect", str(file)])
    assert status == 0 and "warning: the task has 2 rows for 2 joints: no redundancy" in said, said
    assert (
        "warning: gravity alone needs |τ| = " in said
        and "of joint joint1 at q0, beyond its limit 5 N·m" in said
    )
    status, said = cli(["simulate", str(file), "--out", str(tmp_path / "out"), "--no-animation"])
    assert status == 0
    warnings = [line for line in said.splitlines() if line.startswith("mintorque: warning:")]
    assert len(warnings) == 2 and "no redundancy" in warnings[0] and "gravity alone" in warnings[1]


@pytest.mark.slow
def test_a_bounded_run_whose_task_gave_way_says_so(tmp_path: Path) -> None:
    text = '[robot]\ntorque_limits = [2, 2, 2]\n[task]\npath = "short"\n'
    text += '[control]\nmethod = "MBP"\nbounded = true\n'
    status, said = cli(
        ["simulate", str(write(tmp_path, text)), "--out", str(tmp_path / "out"), "--no-animation"]
    )
    assert status == 0, said
    (row,) = csv.DictReader((tmp_path / "out" / "metrics.csv").open())
    relaxed = int(row["relaxed_steps"])
    assert relaxed > 0
    assert f"mintorque: warning: the run: the task gave way at {relaxed:,} of " in said
    assert f"task relaxed at {relaxed:,} steps" in (tmp_path / "out" / "index.html").read_text()


def test_a_circle_from_its_start(tmp_path: Path) -> None:
    """radius and toward give the centre x0 + r u: the Panda's example circle, without typing f(q0)."""
    given = load("examples/panda_circle.toml")
    text = (
        '[robot]\nmodel = "panda"\n[task]\npath = "circle"\nradius = 0.1\ntoward = [0, 1, 0]\n'
        "normal = [0, 0, 1]\nangle = 6.283185307\naccel = 0.5\n"
    )
    relative = load(write(tmp_path, text))
    np.testing.assert_allclose(relative.task.center, given.task.center, atol=1e-9)
    assert relative.task.radius == pytest.approx(0.1, rel=1e-12)
    status, said = cli(["simulate", str(write(tmp_path, text + "center = [0.3, 0.1, 0.5]\n")), "--out", "o"])
    assert status == 2 and "give the centre one way" in said, said
    status, said = cli(
        [
            "simulate",
            str(write(tmp_path, text.replace("toward = [0, 1, 0]\n", ""))),
            "--out",
            str(tmp_path / "o"),
        ]
    )
    assert status == 2 and "task.radius and task.toward" in said, said
    status, said = cli(
        ["simulate", str(write(tmp_path, text.replace("[0, 1, 0]", "[0, 1]"))), "--out", str(tmp_path / "o")]
    )
    assert status == 2 and "task.toward: needs 3 components" in said, said


@pytest.mark.slow
def test_simulate_with_the_optimum_gives_the_ratio_in_the_schemes_measure(tmp_path: Path) -> None:
    """cost / optimum of `simulate --optimum` is run_cost over the optimum of the same problem (here
    a URDF arm that compensates gravity: Σ‖τ − g‖² Ts), and series.csv carries g(q_k)."""
    (tmp_path / "tree.urdf").write_text(branched_urdf())
    text = BRANCHED + '[task]\npath = "line"\ndirection = [0, 0, 1]\nlength = 0.05\naccel = 1.0\n'
    file, out = write(tmp_path, text), tmp_path / "out"
    status, said = cli(["simulate", str(file), "--out", str(out), "--no-animation", "--optimum"])
    assert status == 0, said
    (row,) = csv.DictReader((out / "metrics.csv").open())
    experiment = load(file)
    run = compiled_simulator(experiment)
    problem = TrajectoryProblem.of(experiment)
    assert problem.gravity_compensation
    optimum = multistart(problem, local_starts(problem))
    assert float(row["cost_ratio"]) == pytest.approx(
        run_cost(run, problem.weighting) / optimum.cost, rel=1e-6
    )
    assert float(row["cost_ratio"]) >= 1 - 1e-6 and "cost / optimum = " in said
    series = list(csv.DictReader((out / "series.csv").open()))
    g = np.array([[float(r[f"g{i}"]) for i in range(1, 5)] for r in series])
    q = np.array([[float(r[f"q{i}"]) for i in range(1, 5)] for r in series])
    np.testing.assert_allclose(g[::50], [experiment.robot.g(v) for v in q[::50]], rtol=1e-8, atol=1e-8)
    assert json.loads((out / "mintorque.json").read_text())["command"] == "simulate"
