"""A Gymnasium environment whose action is the preview window: `mintorque/PreviewWindow-v0`.

An episode is one closed-loop run of MBP (W = I) on a random line task of the seed's 3R arm
(random well-conditioned start, direction, length and acceleration, `mintorque.learning.tasks`).
Every environment step applies one window p ∈ `WINDOWS` (a discrete action) for `interval`
samples of T_s; the observation is the window policies' feature vector φ_k without its bias,

    (‖q̇_k‖ T̄, ‖M(q_k + q̇_k T̄) − M(q_k)‖_F / ‖M(q_k)‖_F, min(T_f − t_k, T̄)⁺ / T̄, A),

and the reward is minus the torque cost of those samples, −Σ ‖τ_k‖² T_s, with −`speed_penalty` ‖q̇_N‖²
at the end of the path and −`divergence_penalty` (ending the episode) if the run diverges.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from mintorque.fast.simulate import CompiledStep
from mintorque.learning.tasks import random_tasks
from mintorque.robots.planar import PlanarArm
from mintorque.schemes.scheme import Scheme
from mintorque.schemes.window import WindowPolicy
from mintorque.simulation.loop import DIVERGENCE_SPEED, sample_count

ENV_ID = "mintorque/PreviewWindow-v0"
WINDOWS = (1, 10, 20, 50, 100, 150, 200)


class PreviewWindowEnv(gym.Env[np.ndarray, np.int64]):
    """One MBP run per episode; the action picks the window for the next `interval` samples."""

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (gymnasium's class attribute)

    def __init__(
        self,
        interval: int = 50,
        speed_penalty: float = 10.0,
        divergence_penalty: float = 1e3,
        method: str = "MBP",
    ) -> None:
        self.robot = PlanarArm.seed()
        self.scheme = Scheme(method)
        self.step_fn = CompiledStep(self.robot, self.scheme)
        self.features = WindowPolicy("features", (0.0,), 1, max(WINDOWS))
        self.interval, self.speed_penalty, self.divergence_penalty = (
            interval,
            speed_penalty,
            divergence_penalty,
        )
        self.action_space = spaces.Discrete(len(WINDOWS))
        self.observation_space = spaces.Box(0.0, 1e6, shape=(6,), dtype=np.float32)

    def _observe(self) -> np.ndarray:
        t_left = self.task.duration - self.k * self.scheme.ts
        phi = self.features.features(
            self.robot, self.q, self.qd, t_left, self.task.accel, self.scheme.ts, self.task.duration
        )
        return np.clip(phi[1:], 0.0, 1e6).astype(np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        draw = int(self.np_random.integers(0, 2**31 - 1))
        tasks = random_tasks(1, draw, "train", self.robot)
        self.task = tasks.task(0)
        self.q, self.qd = tasks.q0[0].copy(), np.zeros(self.robot.n)
        self.k, self.samples = 0, sample_count(self.task, self.scheme.ts)
        return self._observe(), {}

    def step(self, action: np.int64) -> tuple[np.ndarray, float, bool, bool, dict]:
        p, ts = WINDOWS[int(action)], self.scheme.ts
        cost = 0.0
        for _ in range(self.interval):
            if self.k >= self.samples:
                break
            t = self.k * ts
            step = self.step_fn(self.q, self.qd, self.task.reference(t, p * ts), p)
            if not (np.all(np.isfinite(step.tau)) and np.all(np.isfinite(step.qdd))):
                return self._observe_safe(), -self.divergence_penalty, True, False, {"diverged": True}
            cost += float(step.tau @ step.tau) * ts
            self.q = self.q + self.qd * ts + 0.5 * step.qdd * ts * ts
            self.qd = self.qd + step.qdd * ts
            self.k += 1
            if not np.isfinite(self.qd).all() or np.linalg.norm(self.qd) > DIVERGENCE_SPEED:
                return self._observe_safe(), -cost - self.divergence_penalty, True, False, {"diverged": True}
        done = self.k >= self.samples
        reward = -cost - (self.speed_penalty * float(self.qd @ self.qd) if done else 0.0)
        return self._observe(), reward, done, False, {"diverged": False, "window": p}

    def _observe_safe(self) -> np.ndarray:
        return np.zeros(6, dtype=np.float32)


def register() -> None:
    """Register `mintorque/PreviewWindow-v0` with Gymnasium (idempotent)."""
    if ENV_ID not in gym.registry:
        gym.register(ENV_ID, entry_point="mintorque.learning.env:PreviewWindowEnv")


register()
