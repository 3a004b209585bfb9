"""A Gymnasium environment whose action is the preview window: `mintorque/PreviewWindow-v0`.

An episode is one closed-loop run of MBP (W = I) on a random line task of the seed's 3R arm
(random well-conditioned start, direction, length and acceleration from the stream (seed, "train")
of `mintorque.learning.tasks`), as the compiled rollout runs it (to round-off; the agent sees φ as
float32, clipped to [0, 10⁶]) with a choice-head window
policy (`mintorque.schemes.window`, `choices` = `CHOICES`, `every` = `interval`):

    at k = 0, interval, 2 interval, …   observe φ_k without its bias (T̄ = max(CHOICES) T_s),
                                        the action a picks p_k = CHOICES[a];
    for the next `interval` samples     the MBP step with x_d, ẋ_d, ẍ_d(t_k) and ẍ_d(t_k + p_k T_s).

The observation is (‖q̇_k‖ T̄, ‖M(q_k + q̇_k T̄) − M(q_k)‖_F / ‖M(q_k)‖_F, min(T_f − t_k, T̄)⁺ / T̄, A,
‖(I − J⁺J) q̇_k‖ T̄, min(t_k / T_f, 1)) as float32. The reward of an interval is

    r = −(Σ_{its samples} ‖τ_k‖² T_s) / c_ref,

with c_ref the same task's cost with the fixed window p = 100 (one compiled rollout at reset),
so that an episode's return is minus its cost ratio to p = 100; at the end of the path
−`speed_weight` ‖q̇_N‖ is added (‖q̇‖ at the last sample, the batch rollouts' `final_joint_speed`),
and a run that diverges ends the episode with the reward −`divergence_penalty`.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from mintorque.fast.batch import BatchControl, run_batch
from mintorque.fast.simulate import CompiledStep
from mintorque.learning.tasks import TaskSet, random_tasks
from mintorque.robots.base import Array
from mintorque.robots.planar import PlanarArm
from mintorque.schemes.scheme import Scheme
from mintorque.schemes.window import FEATURES, WindowPolicy
from mintorque.simulation.loop import diverging, sample_count
from mintorque.simulation.plants import integrate

ENV_ID = "mintorque/PreviewWindow-v0"
#: the windows p an action picks (the choice head's candidates)
CHOICES = (10, 20, 50, 100, 150, 200)
#: samples a window is held (the policy's `every`)
INTERVAL = 25
#: the fixed window whose cost every episode's cost is divided by
REFERENCE_WINDOW = 100
#: the largest observation (a diverging run's features are clipped to it)
OBSERVATION_BOUND = 1e6


class PreviewWindowEnv(gym.Env[np.ndarray, np.int64]):
    """One MBP run per episode; the action picks the window for the next `interval` samples.

    `tasks`, when given, is the pool each episode's task is drawn from (uniformly); by default
    every episode draws a new task from the stream (d, "train"), d from the environment's seed.
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (gymnasium's class attribute)

    def __init__(
        self,
        interval: int = INTERVAL,
        speed_weight: float = 0.05,
        divergence_penalty: float = 10.0,
        method: str = "MBP",
        tasks: TaskSet | None = None,
    ) -> None:
        if not (isinstance(interval, int) and interval >= 1):
            raise ValueError(f"interval must be an integer ≥ 1, got {interval!r}")
        self.robot = PlanarArm.seed()
        self.method = method
        self.scheme = Scheme(method)
        self.step_fn = CompiledStep(self.robot, self.scheme)
        #: φ's computation, T̄ = max(CHOICES) T_s (the choice-head policy's p_max)
        self.features = WindowPolicy("features", (0.0,), 1, max(CHOICES))
        self.interval = interval
        self.speed_weight, self.divergence_penalty = speed_weight, divergence_penalty
        self.pool = tasks
        self.action_space = spaces.Discrete(len(CHOICES))
        self.observation_space = spaces.Box(
            0.0, OBSERVATION_BOUND, shape=(len(FEATURES) - 1,), dtype=np.float32
        )

    def phi(self) -> np.ndarray:
        """φ_k at the current sample, with its bias (float64)."""
        t_left = self.task.duration - self.k * self.scheme.ts
        return self.features.features(
            self.robot, self.q, self.qd, t_left, self.task.accel, self.scheme.ts, self.task.duration
        )

    def _observe(self) -> np.ndarray:
        phi = self.phi()
        if not np.all(np.isfinite(phi)):
            return np.zeros(len(FEATURES) - 1, dtype=np.float32)
        return np.clip(phi[1:], 0.0, OBSERVATION_BOUND).astype(np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        """A new task; `options={"task": (TaskSet, i)}` plays task i of a given set instead."""
        super().reset(seed=seed)
        if options is not None and "task" in options:
            tasks, i = options["task"]
        elif self.pool is not None:
            tasks, i = self.pool, int(self.np_random.integers(0, len(self.pool)))
        else:
            draw = int(self.np_random.integers(0, 2**31 - 1))
            tasks, i = random_tasks(1, draw, "train", self.robot), 0
        self.task = tasks.task(i)
        self.q: Array = np.array(tasks.q0[i], dtype=float)
        self.qd: Array = np.zeros(self.robot.n)
        self.k, self.samples = 0, sample_count(self.task, self.scheme.ts)
        fixed = run_batch(
            self.robot,
            self.q[None, :],
            np.asarray(tasks.direction[i])[None, :],
            np.array([tasks.length[i]]),
            np.array([tasks.accel[i]]),
            BatchControl(method=self.method, preview=REFERENCE_WINDOW),
        )
        self.reference_cost = float(fixed["torque_norm_sq_integral"][0])
        self.cost, self.speed = 0.0, 0.0
        return self._observe(), {"reference_cost": self.reference_cost}

    def step(self, action: np.int64) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Hold p = CHOICES[action] for `interval` samples (fewer at the end of the path)."""
        p, ts = CHOICES[int(action)], self.scheme.ts
        cost = 0.0
        for _ in range(self.interval):
            if self.k >= self.samples:
                break
            if diverging(self.q, self.qd):
                return self._diverged(cost)
            try:
                step = self.step_fn(self.q, self.qd, self.task.reference(self.k * ts, p * ts), p)
            except np.linalg.LinAlgError:
                return self._diverged(cost)
            if not (np.all(np.isfinite(step.tau)) and np.all(np.isfinite(step.qdd))):
                return self._diverged(cost)
            cost += float(step.tau @ step.tau) * ts
            self.speed = float(np.linalg.norm(self.qd))
            self.q, self.qd = integrate(self.q, self.qd, step.qdd, ts)
            self.k += 1
        self.cost += cost
        reward = -cost / self.reference_cost
        done = self.k >= self.samples
        info: dict[str, Any] = {"diverged": False, "window": p}
        if done:
            reward -= self.speed_weight * self.speed
            info |= {"cost": self.cost, "cost_ratio": self.cost / self.reference_cost}
        return self._observe(), reward, done, False, info

    def _diverged(self, cost: float) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.cost += cost
        info = {"diverged": True, "cost": self.cost, "cost_ratio": self.divergence_penalty}
        return np.zeros(len(FEATURES) - 1, dtype=np.float32), -self.divergence_penalty, True, False, info


def register() -> None:
    """Register `mintorque/PreviewWindow-v0` with Gymnasium (idempotent)."""
    if ENV_ID not in gym.registry:
        gym.register(ENV_ID, entry_point="mintorque.learning.env:PreviewWindowEnv")


register()
