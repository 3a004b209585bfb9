"""mintorque: torque-optimal redundancy resolution of robot arms.

The six local schemes of the seed (MTN, MTIWN, MTSIWN and their short-preview versions MBP,
MBIWP, MBSIWP), each a set of substitutions (Q, r, A, b) into one closed-form solution of

    min_z ½ zᵀ Q z + rᵀ z   subject to   A z = b.
"""

from mintorque.robots import PlanarArm, Robot
from mintorque.schemes import METHODS, Scheme, Step
from mintorque.simulation import Run, simulate
from mintorque.tasks import LineTask, TaskReference

__version__ = "0.1.0"

__all__ = [
    "METHODS",
    "LineTask",
    "PlanarArm",
    "Robot",
    "Run",
    "Scheme",
    "Step",
    "TaskReference",
    "__version__",
    "simulate",
]
