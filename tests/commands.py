"""The command line run as a user runs it: in a process of its own."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path


def simulate_in_a_process(folder: Path, experiment: str) -> dict[str, str]:
    """`mintorque simulate` of the experiment file's text, in a new process, into folder/out: the
    row of its metrics.csv (the command must succeed)."""
    toml, out = folder / "experiment.toml", folder / "out"
    toml.write_text(experiment)
    done = subprocess.run(
        [sys.executable, "-m", "mintorque", "simulate", str(toml), "--out", str(out), "--no-animation"],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    return next(csv.DictReader((out / "metrics.csv").open()))
