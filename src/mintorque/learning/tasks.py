"""Random line tasks for the seed's 3R arm: the episodes the window policies are trained and judged on."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mintorque.robots.base import Array
from mintorque.robots.planar import PlanarArm
from mintorque.tasks.line import LineTask

#: stream of the random tasks: training and evaluation never share one
SPLITS = {"train": 0, "evaluate": 1}
#: ranges of the random lines: length (m) and peak acceleration (m/s²)
LENGTH_RANGE = (0.1, 0.4)
ACCEL_RANGE = (0.5, 2.0)
#: a start whose task Jacobian has σ_min/σ_max below this is redrawn
CONDITION_FLOOR = 0.1
#: a line that comes closer than this to the rim of the reach (m) is redrawn
MARGIN = 0.05


@dataclass(frozen=True)
class TaskSet:
    """B random line tasks of the seed's arm: starts q0 (B × 3), directions u, lengths L, accelerations A."""

    robot: PlanarArm
    q0: Array
    direction: Array
    length: Array
    accel: Array

    def __len__(self) -> int:
        return len(self.length)

    def task(self, i: int) -> LineTask:
        return LineTask.from_start(
            self.robot.f(self.q0[i]), list(self.direction[i]), self.length[i], self.accel[i]
        )


def random_tasks(count: int, seed: int = 0, split: str = "train", robot: PlanarArm | None = None) -> TaskSet:
    """`count` reachable random lines from well-conditioned random starts, from the stream (seed, split)."""
    robot = robot or PlanarArm.seed()
    rng = np.random.default_rng([seed, SPLITS[split]])
    _, r_max = robot.reach
    rows: list[tuple[Array, Array, float, float]] = []
    while len(rows) < count:
        q0 = rng.uniform(-np.pi, np.pi, robot.n)
        q0[0] = rng.uniform(0.0, 2.0 * np.pi)
        sigma = np.linalg.svd(robot.J(q0), compute_uv=False)
        if sigma[-1] < CONDITION_FLOOR * sigma[0]:
            continue
        angle = rng.uniform(0.0, 2.0 * np.pi)
        u = np.array([np.cos(angle), np.sin(angle)])
        L, A = rng.uniform(*LENGTH_RANGE), rng.uniform(*ACCEL_RANGE)
        x0 = robot.f(q0)
        s = np.linspace(0.0, L, 50)
        radius = np.linalg.norm(x0[None, :] + s[:, None] * u[None, :], axis=1)
        if radius.max() > r_max - MARGIN:
            continue
        rows.append((q0, u, float(L), float(A)))
    return TaskSet(
        robot,
        np.array([r[0] for r in rows]),
        np.array([r[1] for r in rows]),
        np.array([r[2] for r in rows]),
        np.array([r[3] for r in rows]),
    )
