"""Hypothesis strategies for random arms and states."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mintorque import PlanarArm

finite = {"allow_nan": False, "allow_infinity": False}


def angles(n: int) -> st.SearchStrategy[np.ndarray]:
    return arrays(np.float64, n, elements=st.floats(-np.pi, np.pi, **finite))


def speeds(n: int) -> st.SearchStrategy[np.ndarray]:
    return arrays(np.float64, n, elements=st.floats(-3.0, 3.0, **finite))


@st.composite
def arms(draw: st.DrawFn, sizes: tuple[int, ...] = (2, 3, 4, 5, 6)) -> PlanarArm:
    n = draw(st.sampled_from(sizes))
    masses = draw(st.lists(st.floats(0.5, 20.0, **finite), min_size=n, max_size=n))
    lengths = draw(st.lists(st.floats(0.2, 1.5, **finite), min_size=n, max_size=n))
    com = [draw(st.floats(0.05, 1.0, **finite)) * l for l in lengths]
    inertias = [draw(st.floats(0.001, 2.0, **finite)) for _ in range(n)]
    gravity = draw(st.sampled_from([(0.0, 0.0), (0.0, -9.81)]))
    # unequal torque limits, so that the torque-range weighting W_B is not a multiple of I (up to
    # 10 apart: its conditioning, 100, is that of M⁻² on these arms)
    limits = tuple(draw(st.lists(st.floats(5.0, 50.0, **finite), min_size=n, max_size=n)))
    return PlanarArm(tuple(masses), tuple(lengths), tuple(com), tuple(inertias), gravity, limits)


@st.composite
def arm_states(
    draw: st.DrawFn, sizes: tuple[int, ...] = (2, 3, 4, 5, 6)
) -> tuple[PlanarArm, np.ndarray, np.ndarray]:
    arm = draw(arms(sizes))
    return arm, draw(angles(arm.n)), draw(speeds(arm.n))


def regular_angles(arm: PlanarArm | None = None, margin: float = 0.05) -> st.SearchStrategy[np.ndarray]:
    """Configurations of the seed's arm (or `arm`) away from kinematic singularities."""
    arm = arm or PlanarArm.seed()
    return angles(arm.n).filter(lambda q: np.linalg.svd(arm.J(q), compute_uv=False)[-1] > margin)
