"""Values that are each allowed but make no arm, no task or no computable run: each is refused in
one line (exit 2) naming its cause, or runs to finite numbers; never a run to NaN, never an
internal error."""

from __future__ import annotations

import errno
import math
import os
import shutil
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
from tests.test_reliability import cli, write

from mintorque.exceptions import INTERRUPTED
from mintorque.experiment import load
from mintorque.runner import compiled_simulator
from mintorque.sweeps.spec import parse_sweep

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def refused(tmp_path: Path, text: str, expected: str) -> str:
    """Run `simulate` on the experiment `text`: exit 2, one line that says `expected`, nothing written."""
    status, said = cli(
        ["simulate", str(write(tmp_path, text)), "--out", str(tmp_path / "out"), "--no-animation"]
    )
    assert status == 2, said
    assert said.count("\n") == 1 and "Traceback" not in said and expected in said, said
    assert not (tmp_path / "out").exists()
    return said


# ---------------------------------------------------------------------------------------- tasks


@pytest.mark.parametrize(
    ("robot", "task", "expected"),
    [
        ('model = "panda"', "center = [0.3, 0.1]\nangle = 1.0", "task.center: needs 3 components"),
        ("", "center = [0.3, 0.1, 0.2]\nangle = 1.0", "task.center: needs 2 components"),
        (
            'model = "panda"',
            "center = [0.306890567, 0.1, 0.486882052]\nnormal = [0.0, 1.0]\nangle = 1.0",
            "task.normal: needs 3 components",
        ),
        # a centre 1e150 m away: the path leaves the workspace (not a sample count to blame on T_s)
        ('model = "panda"', "center = [1e150, 0, 0]\nnormal = [0, 0, 1]\nangle = 1.0", "reachable workspace"),
    ],
)
def test_a_circle_of_the_wrong_size_is_refused(tmp_path: Path, robot: str, task: str, expected: str) -> None:
    refused(tmp_path, f'[robot]\n{robot}\n[task]\npath = "circle"\n{task}\n', expected)


def test_a_motion_shorter_than_half_a_sample_is_refused(tmp_path: Path) -> None:
    """T_f = 2 √(L / A) = 2 ns: no sample would see the motion (it reported tracking error 0)."""
    refused(
        tmp_path,
        '[task]\npath = "line"\nlength = 1e-12\naccel = 1e6\n',
        "less than half a sample (control.ts = 0.001 s)",
    )


def test_a_single_waypoint_at_the_start_typed_to_nine_digits_is_refused(tmp_path: Path) -> None:
    """f(q0) = (1.41421356237…, −0.41421356237…): a waypoint 5e-10 m away repeats it (it ran)."""
    refused(
        tmp_path,
        '[task]\npath = "waypoints"\npoints = [[1.414213562, -0.414213562]]\nduration = 1.0\n',
        "waypoint 1 repeats the start point f(q0)",
    )


def test_a_weighting_message_keeps_the_names_as_written(tmp_path: Path) -> None:
    refused(
        tmp_path,
        '[task]\npath = "short"\n[control]\nmethod = "RH"\nweighting = "i"\n',
        "input should be 'I', 'Minv' or 'Minv2', got 'i'",
    )


# ------------------------------------------------------------------------------- overflowing values


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("[robot]\nmass = 1e150\ngravity = [0, -1e150]\n", "overflows double precision"),
        ("[control]\ndamping = 1e150\n", "overflows double precision"),
        ('[robot]\nlength = 1e-150\n[task]\npath = "line"\nlength = 1e-151\naccel = 1e-150\n', "overflows"),
    ],
)
def test_values_whose_products_overflow_are_refused(tmp_path: Path, text: str, expected: str) -> None:
    if "[task]" not in text:
        text += '[task]\npath = "short"\n'
    refused(tmp_path, text, expected)


def test_torque_ranges_too_far_apart_for_w_b_are_refused(tmp_path: Path) -> None:
    """W_B = diag((s_min / s_i)²) of ranges 1e10 apart has no Cholesky factor (NaN from the first
    sample); ranges 100 apart run."""
    refused(
        tmp_path,
        '[robot]\ntorque_limits = [1e-4, 1e6, 1e6]\n[task]\npath = "short"\n[control]\nmethod = "MTNB"\n',
        "1e+10 times apart",
    )
    path = write(
        tmp_path,
        '[robot]\ntorque_limits = [1, 100, 100]\n[task]\npath = "short"\n[control]\nmethod = "MTNB"\n',
    )
    metrics = compiled_simulator(load(path)).metrics()
    assert not metrics["diverged"] and math.isfinite(metrics["peak_torque_norm"])


@pytest.mark.slow
def test_a_braking_of_1e100_keeps_the_torque_limits_as_without_one(tmp_path: Path) -> None:
    """The viability bound at a = 1e100 is the position bound (it broke the torque limit by 1e68)."""
    base = '[robot]\ntorque_limits = "paper"\nposition_limits = [[-3, 3], [-3, 3], [-3, 3]]\n'
    runs = {}
    for given_ in ('"none"', "[1e100, 1e100, 1e100]"):
        text = f'{base}acceleration_limits = {given_}\n[task]\npath = "short"\n[control]\nbounded = true\n'
        runs[given_] = compiled_simulator(load(write(tmp_path, text))).metrics()
    assert runs['"none"']["peak_torque_ratio"] <= 1 + 1e-9
    for key in ("peak_torque_ratio", "peak_tracking_error", "torque_norm_sq_integral"):
        assert runs["[1e100, 1e100, 1e100]"][key] == pytest.approx(runs['"none"'][key], rel=1e-12)


# ------------------------------------------------------------------------------------- messages


def test_mintorque_alone_prints_its_help() -> None:
    """Not one `error:` line: the help, as --help prints it."""
    status, said = cli([])
    assert status == 0 and said == cli(["--help"])[1] and "Commands:" in said


def test_a_full_disk_is_said_as_such(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def full(path: Path, rows: object) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr("mintorque.report.outputs.write_rows", full)
    monkeypatch.setattr("mintorque.report.pages.write_rows", full)
    file, out = write(tmp_path, '[task]\npath = "short"\n'), tmp_path / "out"
    status, said = cli(["simulate", str(file), "--out", str(out), "--no-animation"])
    assert status == 1 and said.count("\n") == 1 and "No space left on device" in said, said
    assert "internal error" not in said and not out.exists()


def test_a_swept_file_that_is_missing_is_an_error_of_the_sweep(tmp_path: Path) -> None:
    """Not a failed row of each rollout naming it (exit 0); and a relative task.file is read from
    the sweep file's folder, as robot.urdf is."""
    shutil.copy(EXAMPLES / "seed_file.csv", tmp_path / "path.csv")
    text = '[task]\npath = "file"\nfile = "path.csv"\n[grid]\ntask.file = ["path.csv", "missing.csv"]\n'
    status, said = cli(["sweep", str(write(tmp_path, text, "s.toml")), "--out", str(tmp_path / "out")])
    assert status == 2 and said.count("\n") == 1, said
    assert f"[grid] task.file: no such file {tmp_path / 'missing.csv'}" in said
    sweep = parse_sweep(tomllib.loads(text.replace("missing", "path")), root=tmp_path)
    assert sweep.base["task"]["file"] == str(tmp_path / "path.csv")


@pytest.mark.slow
def test_an_interrupt_off_a_terminal_is_its_one_line(tmp_path: Path) -> None:
    """No blank line before the message (click's, meant to close a terminal's ^C echo)."""
    file = write(tmp_path, '[task]\npath = "long"\n[control]\nhold = 1000\nmethod = "MBP"\n')
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mintorque",
            "simulate",
            str(file),
            "--out",
            str(tmp_path / "out"),
            "--engine",
            "reference",
        ],
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        text=True,
    )
    time.sleep(6.0)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130 and err == INTERRUPTED, repr(err)


# ---------------------------------------------------------------------------------------- URDF arms


def urdf(
    inertia: str = "0.1",
    mass: str = "1",
    last_mass: str | None = None,
    axis: str = "0 0 1",
    limits: tuple[str, str] = ("-3", "3"),
    effort: str = "50",
    slide: bool = False,
) -> str:
    """A 3-joint arm in the x-y plane, links of 1 m; the first joint a slide along x if `slide`."""
    links, joints = ['<link name="base"/>'], []
    for i in range(3):
        m = last_mass if last_mass is not None and i == 2 else mass
        links.append(
            f'<link name="link{i + 1}"><inertial><origin xyz="0.5 0 0"/><mass value="{m}"/>'
            f'<inertia ixx="{inertia}" ixy="0" ixz="0" iyy="{inertia}" iyz="0" izz="{inertia}"/>'
            "</inertial></link>"
        )
        kind, ax = ("prismatic", "1 0 0") if slide and i == 0 else ("revolute", axis if i == 2 else "0 0 1")
        joints.append(
            f'<joint name="joint{i + 1}" type="{kind}"><parent link="{"base" if i == 0 else f"link{i}"}"/>'
            f'<child link="link{i + 1}"/><origin xyz="{0 if i == 0 else 1} 0 0"/><axis xyz="{ax}"/>'
            f'<limit effort="{effort}" lower="{limits[0]}" upper="{limits[1]}" velocity="10"/></joint>'
        )
    links.append('<link name="tip"/>')
    joints.append(
        '<joint name="tip_joint" type="fixed"><parent link="link3"/><child link="tip"/>'
        '<origin xyz="1 0 0"/></joint>'
    )
    return f'<robot name="arm">{"".join(links)}{"".join(joints)}</robot>'


def urdf_experiment(tmp_path: Path, text: str, start: str = "q0_deg = [30, -30, 60]", extra: str = "") -> str:
    (tmp_path / "arm.urdf").write_text(text)
    return (
        f'[robot]\nmodel = "urdf"\nurdf = "arm.urdf"\nframe = "tip"\nspace = "planar"\n{start}\n{extra}'
        '[task]\npath = "line"\ndirection = [0.1, 0.1]\nlength = 0.2\n'
    )


@pytest.mark.parametrize(
    ("arm", "expected"),
    [
        (urdf(inertia="0", mass="0"), "M(q0) is singular"),
        (urdf(inertia="0", last_mass="0"), "joint 'joint3' moves no mass or inertia"),
        (urdf(inertia="-1"), "link 'link1': its inertia is not positive semi-definite"),
        (urdf(axis="0 0 0"), "joint 'joint3': <axis xyz='0 0 0'> has no direction"),
        (urdf(limits=("1", "-1")), "joint 'joint1': its position range has lower 1 > upper -1"),
        (urdf(effort="-5"), "a limit cannot be negative"),
    ],
    ids=[
        "no inertia",
        "massless last link",
        "negative inertia",
        "zero axis",
        "lower > upper",
        "negative effort",
    ],
)
def test_a_urdf_that_is_no_arm_is_refused(tmp_path: Path, arm: str, expected: str) -> None:
    """Each ran to all-NaN metrics (or dropped its limits) with exit 0."""
    refused(tmp_path, urdf_experiment(tmp_path, arm), expected)


def test_a_prismatic_start_is_in_metres_and_within_the_slides_reach(tmp_path: Path) -> None:
    """q0_deg would scale a slide's 1.5 m by π/180: refused, q0 is in rad and m. A start 1.5 m
    along the slide lies beyond the links' 3 m only with the slide's travel: reachable."""
    arm = urdf(slide=True, limits=("-1", "2"))
    refused(
        tmp_path, urdf_experiment(tmp_path, arm, "q0_deg = [1.5, -30, 60]"), "joint 'joint1' is prismatic"
    )
    refused(
        tmp_path,
        urdf_experiment(tmp_path, arm, "q0_deg = [1.5, -30, 60]\nq0 = [1.5, -0.5, 1.0]"),
        "robot.q0 or robot.q0_deg: give one of them",
    )
    text = urdf_experiment(tmp_path, arm, "q0 = [1.5, -0.5236, 1.0472]", 'position_limits = "urdf"\n')
    experiment = load(write(tmp_path, text))
    assert experiment.q0[0] == 1.5 and np.linalg.norm(experiment.robot.f(experiment.q0)) > 3.0
    status, said = cli(
        ["simulate", str(write(tmp_path, text)), "--out", str(tmp_path / "run"), "--no-animation"]
    )
    assert status == 0, said
    # a slide without a range: nothing is beyond reach; one of range [-1, 0.1] cannot get there
    refused(
        tmp_path,
        urdf_experiment(
            tmp_path, urdf(slide=True, limits=("-1", "0.1")), "q0 = [0.05, -0.5236, 1.0472]"
        ).replace("length = 0.2", "length = 2.0"),
        "reachable workspace",
    )


def test_a_huge_circle_is_said_in_a_line_of_reasonable_length(tmp_path: Path) -> None:
    """Times and points of 1e75 are written with four digits, not 140."""
    said = refused(
        tmp_path,
        '[task]\npath = "circle"\nradius = 1e150\ntoward = [1, 0]\nangle = 1.0\n',
        "reachable workspace",
    )
    assert len(said) < 300 and "e+75 s" in said, said


def test_a_start_of_the_wrong_length_or_not_finite_names_robot_q0(tmp_path: Path) -> None:
    refused(
        tmp_path, "[robot]\nq0 = [1.0, 2.0]\n", "robot.q0: needs 3 values (rad, and m for a slide), got 2"
    )
    status, said = cli(["inspect", str(write(tmp_path, "[robot]\nq0 = [nan, 0, 0]\n"))])
    assert status == 2 and said.startswith(f"mintorque: error: {tmp_path / 'exp.toml'}: robot.q0: "), said
