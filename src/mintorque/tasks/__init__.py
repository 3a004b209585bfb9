"""Tasks: desired end-effector motions."""

from mintorque.tasks.line import SEED_ACCEL, SEED_DIRECTION, SEED_LENGTHS, BangBang, LineTask
from mintorque.tasks.reference import TaskReference

__all__ = ["SEED_ACCEL", "SEED_DIRECTION", "SEED_LENGTHS", "BangBang", "LineTask", "TaskReference"]
