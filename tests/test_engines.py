"""The compiled engine against the reference, as one matrix: arm × scheme × task × window × limits.

Each case is an experiment run twice through `mintorque.runner`, compiled and by the NumPy (and
Pinocchio, ProxSuite) reference, and the two runs must be the same run: as many samples, the same
series to the round-off of their solvers, the same metrics. The cases cover every arm with every
scheme; the tasks, windows and limits are shared out among them so that every arm meets every
task and both limits, every scheme every task and both limits, and every single-step preview
scheme a changing window (`test_the_matrix_covers_every_pair`).
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest

from mintorque.experiment import Experiment, build, parse_config
from mintorque.runner import SIMULATORS
from mintorque.simulation import Run

#: the arms: the seed's 3R, a 5-link arm under gravity, the Panda's URDF (position and pose tasks)
ARMS: dict[str, dict[str, Any]] = {
    "3R": {"torque_limits": "paper"},
    "5R": {
        "links": 5,
        "mass": [8.0, 6.0, 4.0, 2.0, 1.0],
        "length": [0.8, 0.7, 0.6, 0.5, 0.4],
        "q0_deg": [20.0, 40.0, 30.0, 30.0, 20.0],
        "gravity": [0.0, -9.81],
        "torque_limits": [400.0, 250.0, 120.0, 50.0, 20.0],
    },
    "panda": {"model": "panda"},
    "panda pose": {"model": "panda", "space": "pose"},
}
SCHEMES = ("MTN", "MBP", "MTIWN", "MBIWP", "MTSIWN", "MBSIWP", "MTNB", "MBPB", "PTR", "MBP-N2")
PREVIEW = ("MBP", "MBIWP", "MBSIWP", "MBPB", "MBP-N2")
TASKS = ("line", "circle", "waypoints")
WINDOWS = ("fixed", "adaptive", "lookahead")
LIMITS = ("free", "bounded")


def _cases() -> list[tuple[str, str, str, str, str]]:
    """(arm, scheme, task, window, limits) of each case: every arm × every scheme, the task and the
    limits turning with the pair's place, a changing window for a free preview scheme on a planar
    arm in turn (the look-ahead's reference re-runs the loop at every sample: the planar arms only)."""
    cases = []
    for (i, arm), (j, scheme) in itertools.product(enumerate(ARMS), enumerate(SCHEMES)):
        task = TASKS[(i + j) % len(TASKS)]
        limits = "free" if scheme == "PTR" else LIMITS[(i + j // 2) % len(LIMITS)]
        window = "fixed"
        if scheme in PREVIEW[:-1] and limits == "free" and not arm.startswith("panda"):
            window = WINDOWS[1 + (i + j) % 2]
        cases.append((arm, scheme, task, window, limits))
    return cases


CASES = _cases()


def _task(kind: str, x0: np.ndarray, half: bool = False) -> dict[str, Any]:
    """A short task of `kind` from x0 (the positions; 2 or 3 coordinates): about 0.9 s, or with
    `half` about half as long."""
    planar = x0.size == 2
    if kind == "line":
        direction = [-1.0, 0.4] if planar else [0.0, 1.0, 0.3]
        return {"path": "line", "direction": direction, "length": 0.05 if half else 0.2, "accel": 1.0}
    if kind == "circle":
        toward = [0.0, 1.0] if planar else [0.0, 1.0, 0.0]
        normal = {} if planar else {"normal": [0.0, 0.0, 1.0]}
        angle = 0.5 if half else 2.0
        return {"path": "circle", "radius": 0.08, "toward": toward, "angle": angle, "accel": 1.0, **normal}
    step = np.array([-0.1, 0.05] if planar else [0.0, 0.08, 0.05])
    side = np.array([0.05, 0.05] if planar else [0.05, 0.0, -0.03])
    points = [x0 + step, x0 + step + side]
    return {
        "path": "waypoints",
        "points": [list(map(float, p)) for p in points],
        "duration": 0.5 if half else 1.0,
    }


def experiment(arm: str, scheme: str, task: str, window: str, limits: str) -> Experiment:
    """The experiment of one case of the matrix."""
    robot = dict(ARMS[arm])
    planar = not arm.startswith("panda")
    start = build(parse_config({"robot": robot, "task": _task("line", np.zeros(2 if planar else 3))}))
    x0 = start.robot.f(start.q0)[: start.robot.position_rows]
    control: dict[str, Any] = {"method": scheme} if scheme == "PTR" else {"method": scheme, "damping": 5.0}
    if scheme.endswith("-N2"):
        control |= {"method": "MBP", "preview": 25, "preview_steps": 2}
    elif scheme in PREVIEW:
        control["preview"] = 40 if window == "fixed" else window
    if limits == "bounded":
        control["bounded"] = True
    if arm == "5R" and scheme != "PTR":  # W = I under gravity whips the arm: round-off grows to 1e-3
        control["gravity_compensation"] = True
    # the look-ahead's reference re-runs the loop to the end at every sample (the samples²): half as long
    config = parse_config(
        {"robot": robot, "task": _task(task, x0, window == "lookahead"), "control": control}
    )
    return build(config, name=f"{arm}_{scheme}_{task}_{window}_{limits}")


def _tolerances(case: tuple[str, str, str, str, str], ref: Run) -> tuple[float, float, float]:
    """How far the two engines' q, τ and cost metrics may be apart (absolute, absolute, relative):
    the closed-form step's round-off, 1e-9 (1 + max |q|) and 1e-8 (1 + max |τ|); the bounded QP's
    (the project's own against ProxSuite), 1e-7 and 1e-5 (1 + max |τ|); PTR's, 1e-7 (1 + max |τ|):
    a step ends at its stopping rule's floor, 2 PTR_NOISE (1 + max |τ|), but a slow Newton (tens of
    iterations) can end one iterate apart (5.8e-8 of the scale on the Panda's pose waypoints). PTR
    on the Panda's position task (n = 7 > 2m: directions of the next torque that only ε prices)
    stops, in either engine, at iterates that differ along those flat directions: on this circle
    1.2e-4 of the torque scale, 1.2e-5 rad in q, 1.2e-6 of the cost and 9e-6 of the final speed."""
    arm, scheme, _, _, limits = case
    scale = 1 + np.abs(ref.tau).max()
    if scheme == "PTR" and arm == "panda":
        return 5e-5, 5e-4 * scale, 5e-5
    if scheme == "PTR":
        return 1e-9, 1e-7 * scale, 1e-6
    if limits == "bounded":
        return 1e-7, 1e-5 * scale, 1e-5
    return 1e-9 * (1 + np.abs(ref.q).max()), 1e-8 * scale, 1e-8


def _same_run(fast: Run, ref: Run, case: tuple[str, str, str, str, str]) -> None:
    """The two engines' runs of one experiment are the same run, to `_tolerances`."""
    assert (fast.samples, fast.diverged) == (ref.samples, ref.diverged)
    assert not ref.diverged
    q_tol, tau_tol, cost_tol = _tolerances(case, ref)
    np.testing.assert_allclose(fast.q, ref.q, rtol=0, atol=q_tol)
    np.testing.assert_allclose(fast.tau, ref.tau, rtol=0, atol=tau_tol)
    np.testing.assert_allclose(fast.x, ref.x, rtol=0, atol=q_tol)
    assert len(fast.extra.get("relaxed_steps", [])) == len(ref.extra.get("relaxed_steps", []))  # type: ignore[arg-type]
    for key in ("preview_mean", "preview_min", "preview_max"):
        assert fast.extra.get(key) == pytest.approx(ref.extra.get(key), rel=1e-12)
    ours, theirs = fast.metrics(), ref.metrics()
    for name in ("peak_torque_norm", "torque_norm_sq_integral", "final_joint_speed"):
        assert ours[name] == pytest.approx(theirs[name], rel=cost_tol), name


def test_the_matrix_covers_every_pair() -> None:
    """Every arm × scheme once; every arm and every scheme with every task and both limits; every
    task, window and limits somewhere."""
    assert {(a, s) for a, s, *_ in CASES} == set(itertools.product(ARMS, SCHEMES))
    for place, values in ((0, ARMS), (1, SCHEMES)):
        for value in values:
            mine = [c for c in CASES if c[place] == value]
            assert {c[2] for c in mine} == set(TASKS), value
            if value != "PTR":
                assert {c[4] for c in mine} == set(LIMITS), value
    assert {c[3] for c in CASES} == set(WINDOWS)
    for scheme in ("MBP", "MBIWP", "MBSIWP", "MBPB"):
        assert {c[3] for c in CASES if c[1] == scheme} > {"fixed"}, scheme


@pytest.mark.parametrize(
    "case",
    # the Panda's cases and the look-ahead's (whose reference re-runs the loop at every sample): slow
    [
        pytest.param(c, marks=pytest.mark.slow) if c[0].startswith("panda") or c[3] == "lookahead" else c
        for c in CASES
    ],
    ids=["-".join(c).replace(" ", "_") for c in CASES],
)
def test_the_compiled_run_is_the_reference_run(case: tuple[str, str, str, str, str]) -> None:
    e = experiment(*case)
    fast, ref = SIMULATORS["compiled"](e, None), SIMULATORS["reference"](e, None)
    assert fast.computed is not None and ref.computed is None  # the kernels' own metrics: compiled
    _same_run(fast, ref, case)
