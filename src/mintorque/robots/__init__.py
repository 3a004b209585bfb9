"""Robot models: the interface and the arms that implement it."""

from mintorque.robots.base import Robot
from mintorque.robots.planar import PAPER_TORQUE_LIMITS, SEED_Q0_DEG, PlanarArm

__all__ = ["PAPER_TORQUE_LIMITS", "SEED_Q0_DEG", "PlanarArm", "Robot"]
