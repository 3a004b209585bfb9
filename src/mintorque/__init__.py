"""mintorque: torque-optimal redundancy resolution of robot arms.

The six local schemes of the seed (MTN, MTIWN, MTSIWN and their short-preview versions MBP,
MBIWP, MBSIWP), each a set of substitutions (Q, r, A, b) into one closed-form solution of

    min_z ½ zᵀ Q z + rᵀ z   subject to   A z = b.

The names below are loaded on first use, so that the command line starts (and answers Ctrl-C)
before NumPy and the models are imported.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

_HOMES = {
    "METHODS": "mintorque.schemes",
    "Arm": "mintorque.robots",
    "CircleTask": "mintorque.tasks",
    "LineTask": "mintorque.tasks",
    "Task": "mintorque.tasks",
    "TrajectoryTask": "mintorque.tasks",
    "WaypointsTask": "mintorque.tasks",
    "PlanarArm": "mintorque.robots",
    "Robot": "mintorque.robots",
    "Run": "mintorque.simulation",
    "Scheme": "mintorque.schemes",
    "Step": "mintorque.schemes",
    "TaskReference": "mintorque.tasks",
    "simulate": "mintorque.simulation",
}

__all__ = [
    "METHODS",
    "Arm",
    "CircleTask",
    "LineTask",
    "PlanarArm",
    "Robot",
    "Run",
    "Scheme",
    "Step",
    "Task",
    "TaskReference",
    "TrajectoryTask",
    "WaypointsTask",
    "__version__",
    "simulate",
]

if TYPE_CHECKING:
    from mintorque.robots import Arm, PlanarArm, Robot
    from mintorque.schemes import METHODS, Scheme, Step
    from mintorque.simulation import Run, simulate
    from mintorque.tasks import CircleTask, LineTask, Task, TaskReference, TrajectoryTask, WaypointsTask


def __getattr__(name: str) -> Any:
    if name in _HOMES:
        value = getattr(importlib.import_module(_HOMES[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'mintorque' has no attribute {name!r}")
