from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import settings

from mintorque import PlanarArm

# the suite draws the same examples on every run, so that a result is reproducible;
# HYPOTHESIS_PROFILE=explore draws new ones (and more) to search for failures
settings.register_profile("ci", max_examples=40, deadline=None, derandomize=True)
settings.register_profile("explore", max_examples=200, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session")
def seed_reference_runs() -> list:
    """The seed's 24 runs through the NumPy reference, (experiment, run) each: computed once."""
    from mintorque.runner import reference_simulator, seed_experiments

    return [(e, reference_simulator(e)) for e in seed_experiments()]


@pytest.fixture
def arm() -> PlanarArm:
    return PlanarArm.seed()


@pytest.fixture
def q0() -> np.ndarray:
    return np.radians([-45.0, 135.0, -135.0])
