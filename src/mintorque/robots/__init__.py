"""Robot models: the interface, the arms that implement it, and `Arm`, their constructors."""

from mintorque.robots.arm import Arm
from mintorque.robots.base import Robot
from mintorque.robots.planar import PAPER_TORQUE_LIMITS, SEED_Q0_DEG, PlanarArm

__all__ = ["PAPER_TORQUE_LIMITS", "SEED_Q0_DEG", "Arm", "PlanarArm", "Robot"]
