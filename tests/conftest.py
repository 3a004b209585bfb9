from __future__ import annotations

import numpy as np
import pytest
from hypothesis import settings

from mintorque import PlanarArm

settings.register_profile("ci", max_examples=40, deadline=None)
settings.load_profile("ci")


@pytest.fixture
def arm() -> PlanarArm:
    return PlanarArm.seed()


@pytest.fixture
def q0() -> np.ndarray:
    return np.radians([-45.0, 135.0, -135.0])
