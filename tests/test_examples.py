"""The shipped examples run as the README says."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from mintorque.cli import run

EXAMPLES = Path(__file__).parent.parent / "examples"


@pytest.mark.slow  # a second or more
@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.stem)
def test_example_experiment(path: Path, tmp_path: Path) -> None:
    assert run(["simulate", str(path), "--out", str(tmp_path / path.stem)]) == 0
    assert (tmp_path / path.stem / "index.html").exists()


@pytest.mark.slow  # a second or more
def test_own_loop_example() -> None:
    result = subprocess.run(
        [sys.executable, str(EXAMPLES / "own_loop.py")], capture_output=True, text=True, check=True
    )
    error_mm = float(result.stdout.split("end: ")[1].split(" mm")[0])
    assert error_mm < 1.0
