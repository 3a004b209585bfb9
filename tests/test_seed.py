"""The seed's 24 runs: the numbers of an independent implementation, and the seed's story."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from mintorque.metrics import LIMIT_METRICS
from mintorque.report.outputs import run_row
from mintorque.robots.planar import PAPER_TORQUE_LIMITS
from mintorque.runner import reference_simulator, seed_experiments

#: metrics of the 24 runs from a separate implementation of the same conventions, which writes
#: the preview schemes' Q and r with the seed's explicit block formulas (data/seed_reference.csv)
REFERENCE = Path(__file__).parent / "data" / "seed_reference.csv"


@pytest.fixture(scope="session")
def seed_rows(seed_reference_runs: list) -> list[dict]:
    return [run_row(run) for _, run in seed_reference_runs]


def by_key(rows: list[dict]) -> dict[tuple, dict]:
    return {(r["path"], r["method"], float(r["damping"])): r for r in rows}


@pytest.mark.slow  # the 24 NumPy reference runs
def test_24_runs(seed_rows: list[dict]) -> None:
    assert len(seed_rows) == 24
    assert len(by_key(seed_rows)) == 24
    assert not any(r["diverged"] for r in seed_rows)


@pytest.mark.slow  # the 24 NumPy reference runs
def test_matches_independent_implementation(seed_rows: list[dict]) -> None:
    with REFERENCE.open() as handle:
        reference = by_key(list(csv.DictReader(handle)))
    worst = 0.0
    for key, row in by_key(seed_rows).items():
        ref = reference[key]
        assert int(ref["preview"]) == row["preview"]
        for name, value in row.items():
            if name in ("path", "method", "damping", "preview", "plant", "bounded", "diverged"):
                continue
            if name == "preview_steps":  # the seed previews one step
                assert value == (1 if row["preview"] else 0)
                continue
            if name.startswith("preview_"):  # the window's mean and range: p itself for a fixed window
                assert value == row["preview"]
                continue
            if name == "peak_torque_ratio":  # the paper's limits, from the reference's joint peaks
                ref[name] = str(
                    max(float(ref[f"peak_torque_j{i + 1}"]) / t for i, t in enumerate(PAPER_TORQUE_LIMITS))
                )
            elif name in LIMIT_METRICS:  # the seed's arm has no velocity or position limits
                assert math.isnan(value), name
                continue
            worst = max(worst, abs(value - float(ref[name])) / abs(float(ref[name])))
    # the runs are not chaotic: a convention that differs shows up far above round-off
    assert worst < 1e-8


@pytest.mark.slow  # the 24 NumPy reference runs
def test_mtn_whips_on_the_long_path(seed_rows: list[dict]) -> None:
    rows = by_key(seed_rows)
    mtn, mbp = rows[("long", "MTN", 0.0)], rows[("long", "MBP", 0.0)]
    assert mtn["peak_torque_norm"] > 1.5 * mbp["peak_torque_norm"]
    assert mtn["final_joint_speed"] > 1.5 * mbp["final_joint_speed"]


@pytest.mark.slow  # the 24 NumPy reference runs
def test_damping_stops_the_self_motion_on_the_long_path(seed_rows: list[dict]) -> None:
    rows = by_key(seed_rows)
    for method in ("MTN", "MBP", "MTIWN", "MBIWP", "MTSIWN", "MBSIWP"):
        undamped, damped = rows[("long", method, 0.0)], rows[("long", method, 10.0)]
        assert damped["final_joint_speed"] < undamped["final_joint_speed"] / 10, method


@pytest.mark.slow  # the 24 NumPy reference runs
def test_short_path_tracks_within_a_millimetre(seed_rows: list[dict]) -> None:
    for row in seed_rows:
        if row["path"] == "short":
            assert row["peak_tracking_error"] < 1e-3, row["method"]


@pytest.mark.slow  # the 24 NumPy reference runs
def test_every_run_tracks_the_line(seed_rows: list[dict]) -> None:
    assert max(r["peak_tracking_error"] for r in seed_rows) < 1e-3


@pytest.mark.slow  # a second or more
def test_perturbed_start_changes_nothing_but_round_off() -> None:
    """The runs are not chaotic: perturbing q0 by 1e-9 rad moves every metric by less than 1e-6 relative."""
    from dataclasses import replace

    from mintorque.tasks import LineTask

    experiment = seed_experiments()[0]  # long, MTN, undamped: the most sensitive run
    q0 = experiment.q0 + 1e-9
    task = LineTask.seed("long", experiment.robot.f(q0))
    base = run_row(reference_simulator(experiment))
    moved = run_row(reference_simulator(replace(experiment, q0=q0, task=task)))
    for name, value in base.items():
        if isinstance(value, float) and name != "damping":  # the metrics (NaN: a limit the arm lacks)
            assert moved[name] == pytest.approx(value, rel=1e-6, abs=0, nan_ok=True), name
    assert np.isfinite(base["peak_torque_norm"])
