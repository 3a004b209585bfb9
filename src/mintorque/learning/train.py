"""Training the window policy θ with an evolution strategy (CMA-ES, the `cma` package).

Each candidate θ is scored on a fixed batch of random training tasks, all run at once by the
compiled batch rollouts (`mintorque.fast.run_batch`):

    J(θ) = mean_i c_i(θ) / c_i(100) + w_v mean_i ‖q̇_N‖_i + w_d (diverged runs) / B,

with c_i the torque cost Σ‖τ‖² T_s of task i and c_i(100) that of the seed's fixed window p = 100
on the same task, so that every task weighs the same. θ is searched in scaled coordinates
θ = `SCALE` ⊙ x from the adaptive rule, with p clipped to [`P_MIN`, `P_MAX`].
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mintorque.fast.batch import BatchControl, run_batch
from mintorque.learning.tasks import TaskSet, random_tasks
from mintorque.schemes.window import ADAPTIVE, WindowPolicy

SCALE = np.array([100.0, 300.0, 300.0, 100.0, 50.0])
P_MIN, P_MAX = 10, 200
SPEED_WEIGHT = 0.05
DIVERGENCE_WEIGHT = 10.0


@dataclass(frozen=True)
class TrainResult:
    policy: WindowPolicy
    score: float
    baseline: float
    evaluations: int


def score(tasks: TaskSet, policy: WindowPolicy | None, reference: np.ndarray, method: str = "MBP") -> float:
    """J(θ) over the tasks (see the module docstring); `policy` None is the fixed p = 100."""
    r = run_batch(
        tasks.robot,
        tasks.q0,
        tasks.direction,
        tasks.length,
        tasks.accel,
        BatchControl(method=method, window=policy),
    )
    ratio = np.where(r["diverged"], 10.0, r["torque_norm_sq_integral"] / reference)
    speed = np.where(r["diverged"], 0.0, r["final_joint_speed"])
    return float(ratio.mean() + SPEED_WEIGHT * speed.mean() + DIVERGENCE_WEIGHT * r["diverged"].mean())


def train(
    steps: int = 600,
    seed: int = 0,
    tasks: int = 192,
    method: str = "MBP",
    progress: Callable[[int], None] | None = None,
) -> TrainResult:
    """CMA-ES over θ for `steps` candidate evaluations on `tasks` training tasks of stream (seed, train)."""
    import cma

    batch = random_tasks(tasks, seed, "train")
    fixed = run_batch(
        batch.robot,
        batch.q0,
        batch.direction,
        batch.length,
        batch.accel,
        BatchControl(method=method, preview=100),
    )
    reference = fixed["torque_norm_sq_integral"]
    baseline = score(batch, None, reference, method)
    x0 = np.asarray(ADAPTIVE.theta) / SCALE
    es = cma.CMAEvolutionStrategy(x0, 0.3, {"seed": seed + 1, "verbose": -9, "maxfevals": steps})
    evaluations = 0
    while not es.stop() and evaluations < steps:
        xs = es.ask()
        values = []
        for x in xs:
            values.append(
                score(batch, WindowPolicy("learned", tuple(SCALE * x), P_MIN, P_MAX), reference, method)
            )
            evaluations += 1
            if progress is not None:
                progress(1)
        es.tell(xs, values)
    best = es.result.xbest if es.result.xbest is not None else x0
    policy = WindowPolicy("learned", tuple(float(v) for v in SCALE * best), P_MIN, P_MAX)
    return TrainResult(policy, float(es.result.fbest), baseline, evaluations)
