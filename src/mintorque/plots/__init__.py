"""Figures of runs, in the seed's layout, and the animation of their motion."""

from mintorque.plots.animation import animate
from mintorque.plots.figures import (
    bounded_comparison,
    damping_comparison,
    joints,
    limits_and_rest,
    motion,
    norms,
    range_comparison,
    save,
    speed_limits,
    work_impulse,
)

__all__ = [
    "animate",
    "bounded_comparison",
    "damping_comparison",
    "joints",
    "limits_and_rest",
    "motion",
    "norms",
    "range_comparison",
    "save",
    "speed_limits",
    "work_impulse",
]
