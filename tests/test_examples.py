"""The shipped examples run as the README says."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from mintorque.cli import run

EXAMPLES = Path(__file__).parent.parent / "examples"
#: the examples run with their GIF, one in the plane and one in space (drawing a GIF takes as long
#: as the rest of a run; `test_animation.py` checks the GIFs of every kind of run)
ANIMATED = ("seed_file", "panda_pose")


@pytest.mark.slow  # a second or more
@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.stem)
def test_example_experiment(path: Path, tmp_path: Path) -> None:
    out = tmp_path / path.stem
    animation = [] if path.stem in ANIMATED else ["--no-animation"]
    assert run(["simulate", str(path), "--out", str(out), *animation]) == 0
    assert (out / "index.html").exists()
    assert (out / "motion.gif").exists() == (path.stem in ANIMATED)


def test_the_animated_examples_exist() -> None:
    assert all((EXAMPLES / f"{name}.toml").exists() for name in ANIMATED)


@pytest.mark.slow  # a second or more
def test_own_loop_example() -> None:
    result = subprocess.run(
        [sys.executable, str(EXAMPLES / "own_loop.py")], capture_output=True, text=True, check=True
    )
    error_mm = float(result.stdout.split("end: ")[1].split(" mm")[0])
    assert error_mm < 1.0


@pytest.mark.slow  # a second or more
def test_urdf_loop_example() -> None:
    result = subprocess.run(
        [sys.executable, str(EXAMPLES / "urdf_loop.py")], capture_output=True, text=True, check=True
    )
    lines = result.stdout.splitlines()
    assert lines[0].startswith("1001 steps of 1 ms on the panda (7 joints")
    step_us = float(lines[1].split("compiled step: ")[1].split(" µs")[0])
    assert 0 < step_us < 10_000
    worst_mm = float(lines[2].split("tracking error: ")[1].split(" mm")[0])
    final_mm = float(lines[2].split(", ")[1].split(" mm")[0])
    assert worst_mm < 1.0 and final_mm < 1.0
