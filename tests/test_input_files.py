"""Input files at their limits: a trajectory file's rows each tested against the workspace, files
too large refused on their size or line count before they are parsed, a byte order mark read as
nothing, and --out paths that the system cannot use refused with their cause, nothing written."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from tests.test_reliability import cli, snapshot, write

from mintorque.exceptions import WorkspaceError
from mintorque.experiment import build, load, parse_config
from mintorque.files import MAX_TOML_BYTES
from mintorque.input_limits import MAX_SAMPLES
from mintorque.robots.planar import REACH_TOLERANCE, PlanarArm
from mintorque.tasks import read_trajectory
from mintorque.tasks.trajectory import MAX_LINE_BYTES
from mintorque.tasks.waypoints import WaypointsTask

#: the seed's 3R arm's start f(q0), m
START = "1.414213562,-0.414213562"
BOM = b"\xef\xbb\xbf"
EXAMPLES = Path(__file__).parent.parent / "examples"


def _file_task(folder: Path, name: str = "out.csv") -> Path:
    return write(folder, f'[task]\npath = "file"\nfile = "{name}"\n')


def test_a_row_of_a_file_out_of_reach_is_refused_with_its_time_and_row(tmp_path: Path) -> None:
    """Rows every 0.5 ms at rest at the start but one, at x = 5 m (the 3R reaches 3 m): with zero
    velocities the Hermite spline leaves the start only between that row's neighbours, which the
    even grid of the reach check steps over."""
    rows = ["t,x,y,xd,yd"]
    for j in range(6001):
        rows.append(f"{j * 0.0005:.4f},{'5.0,0.0' if j == 3001 else START},0,0")
    (tmp_path / "out.csv").write_text("\n".join(rows) + "\n")
    file, out = _file_task(tmp_path), tmp_path / "results"
    before = snapshot(tmp_path)
    status, said = cli(["simulate", str(file), "--out", str(out)])
    assert status == 2, said
    assert said.count("\n") == 1 and "Traceback" not in said
    assert "leaves the reachable workspace" in said and "t = 1.5005 s" in said and "row 3003 of" in said
    assert "x = (5.0000, 0.0000)" in said
    assert snapshot(tmp_path) == before


def test_a_waypoint_at_the_edge_of_reach_is_tested_itself() -> None:
    """A first waypoint exactly where the workspace ends, a second one back inside: only the
    waypoint's own time is out of reach, and it is among the times tested."""
    arm = PlanarArm.seed()
    r_max = arm.reach[1]
    edge = r_max - REACH_TOLERANCE * r_max
    x0 = arm.f(np.radians([-45.0, 90.0, -90.0]))
    task = WaypointsTask.from_start(x0, [[edge, 0.0], [2.0, 0.0]], accel=1.0)
    with pytest.raises(WorkspaceError, match=r"\(at waypoint 1\)"):
        task.check_reachable(arm)
    assert set(task.given_times) <= set(task.reach_times())


def test_a_trajectory_file_of_too_many_lines_is_refused_before_it_is_parsed(tmp_path: Path) -> None:
    """59.5 MiB (below the byte limit) of 2.4 million rows: the message counts lines, which only
    the count before the CSV parse does (a parse would count samples)."""
    rows = 2_400_000
    (tmp_path / "out.csv").write_bytes(b"t,x,y\n" + b"0.0005,1.414214,-0.414214\n" * rows)
    file, out = _file_task(tmp_path), tmp_path / "results"
    status, said = cli(["simulate", str(file), "--out", str(out)])
    assert status == 2, said
    assert f"{rows + 1:,} lines; a trajectory file has at most {MAX_SAMPLES + 1:,}" in said
    assert not out.exists()


def test_a_trajectory_file_with_an_endless_line_is_refused_before_it_is_parsed(tmp_path: Path) -> None:
    width = 100 * MAX_LINE_BYTES
    (tmp_path / "out.csv").write_text(f"t,x,y\n0,{START}\n{'0,' * (width // 2)}\n1,{START}\n")
    status, said = cli(["simulate", str(_file_task(tmp_path)), "--out", str(tmp_path / "results")])
    assert status == 2, said
    assert f"line 3 has {width:,} bytes; a line of a trajectory file has at most {MAX_LINE_BYTES:,}" in said


@pytest.mark.parametrize("command", ["simulate", "sweep"])
def test_a_toml_file_with_a_huge_array_is_refused_by_its_size(tmp_path: Path, command: str) -> None:
    """600,000 masses, 1.2 MB: refused on the file's size (the parse would refuse the list)."""
    file = write(tmp_path, "[robot]\nlinks = 3\nmass = [" + "1, " * 600_000 + "1]\n")
    before = snapshot(tmp_path)
    status, said = cli([command, str(file), "--out", str(tmp_path / "results")])
    assert status == 2, said
    assert f"bytes, more than the {MAX_TOML_BYTES:,} read for a TOML file" in said
    assert said.count("\n") == 1 and snapshot(tmp_path) == before


def test_a_toml_file_with_a_byte_order_mark_is_read(tmp_path: Path) -> None:
    text = (EXAMPLES / "seed_file.toml").read_text()
    (tmp_path / "seed_file.csv").write_bytes((EXAMPLES / "seed_file.csv").read_bytes())
    (tmp_path / "plain.toml").write_text(text)
    (tmp_path / "marked.toml").write_bytes(BOM + text.encode())
    plain, marked = load(tmp_path / "plain.toml"), load(tmp_path / "marked.toml")
    assert marked.scheme == plain.scheme and marked.task.describe() == plain.task.describe()


def test_a_trajectory_file_with_a_byte_order_mark_is_read(tmp_path: Path) -> None:
    data = (EXAMPLES / "seed_file.csv").read_bytes()
    (tmp_path / "marked.csv").write_bytes(BOM + data)
    plain = read_trajectory(EXAMPLES / "seed_file.csv", 2)
    marked = read_trajectory(tmp_path / "marked.csv", 2)
    np.testing.assert_array_equal(marked.t, plain.t)
    np.testing.assert_array_equal(marked.x, plain.x)
    e = build(parse_config({"task": {"path": "file", "file": str(tmp_path / "marked.csv")}}))
    assert len(e.task.given_times) == len(plain.t)


@pytest.mark.parametrize("below", ["a/x", "a", "b/c/d"])
def test_out_through_a_loop_of_links_says_so(tmp_path: Path, below: str) -> None:
    folder = tmp_path / "L"
    folder.mkdir()
    (folder / "a").symlink_to("b")
    (folder / "b").symlink_to("a")
    file = write(tmp_path, '[task]\npath = "short"\n')
    before = snapshot(tmp_path)
    status, said = cli(["simulate", str(file), "--out", str(folder / below)])
    assert status == 2, said
    culprit = folder / below.split("/")[0]
    assert f"{culprit} is a loop of symbolic links" in said and said.count("\n") == 1
    assert snapshot(tmp_path) == before


def _long_name(folder: Path) -> Path:
    return folder / ("n" * (os.pathconf(folder, "PC_NAME_MAX") + 1)) / "results"


def _long_path(folder: Path) -> Path:
    return folder.joinpath(*["abcdefghij" * 10] * (os.pathconf(folder, "PC_PATH_MAX") // 100 + 1))


def _long_relative(folder: Path) -> Path:
    """A path longer than PATH_MAX as given, that folds to a short one."""
    return Path(os.path.relpath(folder)) / ("a/../" * (os.pathconf(folder, "PC_PATH_MAX") // 5 + 1)) / "x"


@pytest.mark.parametrize(
    ("path", "message"),
    [
        (_long_name, "path too long: a name of"),
        (_long_path, "path too long: "),
        (_long_relative, "path too long: "),
    ],
)
def test_out_beyond_the_systems_path_limits_says_it_is_too_long(
    tmp_path: Path, path: object, message: str
) -> None:
    assert callable(path)
    file = write(tmp_path, '[task]\npath = "short"\n')
    before = snapshot(tmp_path)
    status, said = cli(["simulate", str(file), "--out", str(path(tmp_path))])
    assert status == 2, said
    assert message in said and said.count("\n") == 1 and len(said) < 500
    assert snapshot(tmp_path) == before
