from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

from mintorque import PlanarArm

# the suite draws the same examples on every run, so that a result is reproducible;
# HYPOTHESIS_PROFILE=explore draws new ones (and more) to search for failures
settings.register_profile("ci", max_examples=40, deadline=None, derandomize=True)
settings.register_profile("explore", max_examples=200, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


#: seconds the compile before the workers start may take (about 35 s on an empty cache)
WARMUP_TIMEOUT = 300


def pytest_sessionstart(session: pytest.Session) -> None:
    """In a parallel run (pytest-xdist), before its workers start: compile the kernels nearly every
    test file runs, once each, in two processes at a time (`warmup.py`), so that two workers
    never compile the same one at once. With the compile cache warm this only loads them."""
    config = session.config
    if hasattr(config, "workerinput") or not config.pluginmanager.hasplugin("dsession"):
        return
    warmup = Path(__file__).with_name("warmup.py")
    jobs = [subprocess.Popen([sys.executable, str(warmup), kind]) for kind in ("planar", "panda")]
    try:
        for job in jobs:  # a warm-up that fails or hangs leaves the compiling to the tests
            job.wait(timeout=WARMUP_TIMEOUT)
    except subprocess.TimeoutExpired:
        pass
    finally:
        for job in jobs:
            if job.poll() is None:
                job.kill()
                job.wait()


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
