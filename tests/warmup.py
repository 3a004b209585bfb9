"""Compile (or load from the cache) the kernels that nearly every test file runs, before the
workers of a parallel run start: `python tests/warmup.py planar` and `... panda` on two cores.

Two workers that need the same kernel at the same moment both compile it; this compiles each of
these once. It computes nothing the tests check.
"""

from __future__ import annotations

import sys


def planar() -> None:
    """The 3R's rollout and its bounded rollout."""
    from mintorque.experiment import build, parse_config
    from mintorque.runner import bounded_experiments, compiled_simulator

    compiled_simulator(build(parse_config({"task": {"path": "short"}})))
    compiled_simulator(bounded_experiments()[0])


def panda() -> None:
    """The Panda's rollout (seven joints: the URDF arms of the tests that have as many share it),
    then the 3R's batch."""
    import numpy as np

    from mintorque import PlanarArm
    from mintorque.experiment import build, parse_config
    from mintorque.fast import BatchControl, run_batch
    from mintorque.runner import compiled_simulator

    compiled_simulator(build(parse_config({"robot": {"model": "panda"}, "task": {"length": 0.01}})))
    q0 = np.radians([-45.0, 135.0, -135.0])
    run_batch(
        PlanarArm.seed(), np.tile(q0, (2, 1)), (1.0, 1.0), 0.05, 1.0, BatchControl(method=["MTN", "MBP"])
    )


if __name__ == "__main__":
    {"planar": planar, "panda": panda}[sys.argv[1]]()
