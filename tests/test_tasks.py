"""The bang-bang line and the workspace check."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mintorque import LineTask, PlanarArm
from mintorque.exceptions import ConfigError, WorkspaceError
from mintorque.tasks import BangBang


@given(st.floats(0.01, 3.0), st.floats(0.1, 10.0))
def test_profile_is_rest_to_rest_and_consistent(L: float, A: float) -> None:
    prof = BangBang(L, A)
    Tf = prof.duration
    assert math.isclose(Tf, 2 * math.sqrt(L / A))
    assert prof(0.0)[:2] == (0.0, 0.0)
    s, sd, sdd = prof(Tf)
    assert math.isclose(s, L) and abs(sd) < 1e-12 and sdd == -A
    assert prof(Tf + 1e-9) == (L, 0.0, 0.0)
    # continuity of s and ṡ at the switch, and ṡ is the derivative of s
    for t in np.linspace(0.01, 0.99, 23) * Tf:
        eps = 1e-6 * Tf
        fd = (prof(t + eps)[0] - prof(t - eps)[0]) / (2 * eps)
        assert math.isclose(prof(t)[1], fd, rel_tol=1e-5, abs_tol=1e-7)
    assert math.isclose(prof(0.5 * Tf)[0], 0.5 * L)


def test_seed_paths(arm: PlanarArm, q0: np.ndarray) -> None:
    long = LineTask.seed("long", arm.f(q0))
    short = LineTask.seed("short", arm.f(q0))
    assert math.isclose(long.length, 0.83 * math.sqrt(2)) and math.isclose(short.length, 0.2 * math.sqrt(2))
    assert math.isclose(long.duration, 2 * math.sqrt(0.83))
    np.testing.assert_allclose(long.end, [math.sqrt(2) + 0.83, 1 - math.sqrt(2) + 0.83])
    ref = long.reference(long.duration + 0.5, 0.1)
    np.testing.assert_allclose(ref.x, long.end)
    assert not ref.xd.any() and not ref.xdd.any() and not ref.xdd_preview.any()
    long.check_reachable(arm)


def test_line_out_of_reach_says_where(arm: PlanarArm, q0: np.ndarray) -> None:
    task = LineTask.from_start(arm.f(q0), [1.0, 0.0], 5.0, 1.0)
    with pytest.raises(WorkspaceError, match=r"at s = 1\.\d+ m of 5\.0000 m") as info:
        task.check_reachable(arm)
    # the crossing is where |x| reaches the arm's reach of 3 m
    x = float(str(info.value).split("x = (")[1].split(",")[0])
    assert math.isclose(math.hypot(x, 1 - math.sqrt(2)), 3.0, rel_tol=1e-4)  # printed to 4 decimals


def test_inner_hole_of_the_workspace() -> None:
    arm = PlanarArm.uniform(2, 1.0, [1.0, 0.5])  # annulus 0.5 < r < 1.5
    task = LineTask.from_start(np.array([1.0, 0.0]), [-1.0, 0.0], 1.0, 1.0)
    with pytest.raises(WorkspaceError, match=r"s = 0\.5"):
        task.check_reachable(arm)


def test_bad_direction() -> None:
    with pytest.raises(ConfigError, match="direction"):
        LineTask.from_start(np.zeros(2), [0.0, 0.0], 1.0, 1.0)
    with pytest.raises(ConfigError, match=r"needs 2 components"):
        LineTask.from_start(np.zeros(2), [1.0, 0.0, 0.0], 1.0, 1.0)
