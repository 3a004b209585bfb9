"""The closed loop and the record of a run."""

from mintorque.simulation.loop import DIVERGENCE_SPEED, check_start, sample_count, simulate
from mintorque.simulation.run import Run

__all__ = ["DIVERGENCE_SPEED", "Run", "check_start", "sample_count", "simulate"]
