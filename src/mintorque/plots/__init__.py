"""Figures of runs, in the seed's layout."""

from mintorque.plots.figures import damping_comparison, joints, motion, norms, save, work_impulse

__all__ = ["damping_comparison", "joints", "motion", "norms", "save", "work_impulse"]
