"""The closed loop and the record of a run."""

from mintorque.simulation.loop import DIVERGENCE_SPEED, check_start, sample_count, simulate
from mintorque.simulation.run import OPTIMUM, Origin, Run

__all__ = ["DIVERGENCE_SPEED", "OPTIMUM", "Origin", "Run", "check_start", "sample_count", "simulate"]
