"""Window policies: the preview window p_k chosen at every step from the state and the task.

A policy is linear in five features φ_k and rounded to a whole number of samples:

    p_k = clip(round(θ · φ_k), p_min, p_max),
    φ_k = (1, ‖q̇_k‖ T̄, ‖M(q_k + q̇_k T̄) − M(q_k)‖_F / ‖M(q_k)‖_F, min(T_f − t_k, T̄)⁺ / T̄, A),

with T̄ = p_max T_s the longest window, T_f the end of the path and A its peak acceleration.
A fixed window p is the policy θ = (p, 0, 0, 0, 0), p_min = p_max = p; the compiled rollouts
evaluate the same formula inside their loop (`mintorque.fast.kernels.window_policy`).

The adaptive rule (`ADAPTIVE`) is one hand-set θ; the learned policy (`learned()`) is a θ trained
by an evolution strategy (`mintorque.learning.train`) and shipped in `learned.json`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from numba import njit

from mintorque.exceptions import ConfigError
from mintorque.files import read_text
from mintorque.input_limits import MAX_MAGNITUDE, MAX_PREVIEW
from mintorque.robots.base import Array, Robot

FEATURES = ("bias", "joint_travel", "inertia_change", "time_left", "task_accel")


@njit(cache=True)
def window_size(theta: Array, phi: Array, p_min: int, p_max: int) -> int:
    """p = clip(round(θ · φ), p_min, p_max), rounding half up; a non-finite θ · φ gives p_max.

    Compiled, and the one copy: `WindowPolicy.window` calls it from Python, the compiled
    rollouts from their loop (see `mintorque.tasks.line.bang_bang` on the kernels' cache).
    """
    v = 0.0
    for i in range(theta.shape[0]):
        v += theta[i] * phi[i]
    if not math.isfinite(v):
        return p_max
    return min(max(math.floor(v + 0.5), p_min), p_max)


@dataclass(frozen=True)
class WindowPolicy:
    """p_k = clip(round(θ · φ_k), p_min, p_max); see the module docstring for φ_k."""

    name: str
    theta: tuple[float, ...]
    p_min: int = 1
    p_max: int = 200

    def __post_init__(self) -> None:
        theta = tuple(float(v) for v in self.theta)
        if len(theta) != len(FEATURES) or not all(math.isfinite(v) for v in theta):
            raise ConfigError(f"preview policy {self.name!r}: θ needs {len(FEATURES)} finite numbers")
        if not (
            isinstance(self.p_min, int)
            and isinstance(self.p_max, int)
            and 1 <= self.p_min <= self.p_max <= MAX_PREVIEW
        ):
            raise ConfigError(
                f"preview policy {self.name!r}: needs integers 1 ≤ p_min ≤ p_max ≤ {MAX_PREVIEW:,}"
            )
        if not all(abs(v) <= MAX_MAGNITUDE for v in theta):
            raise ConfigError(f"preview policy {self.name!r}: θ must be within ±{MAX_MAGNITUDE:g}")
        object.__setattr__(self, "theta", theta)

    @classmethod
    def fixed(cls, p: int) -> WindowPolicy:
        """The constant window p."""
        return cls(str(p), (float(p), 0.0, 0.0, 0.0, 0.0), p, p)

    @property
    def constant(self) -> bool:
        """Whether p_k never changes (then no feature needs computing)."""
        return self.p_min == self.p_max or not any(self.theta[1:])

    def features(self, robot: Robot, q: Array, qd: Array, t_left: float, accel: float, ts: float) -> Array:
        """φ_k at the state (q_k, q̇_k), with t_left = T_f − t_k and the task's peak acceleration."""
        T = self.p_max * ts
        M = robot.M(q)
        change = np.linalg.norm(robot.M(q + qd * T) - M) / np.linalg.norm(M)
        left = min(max(t_left, 0.0), T) / T
        return np.array([1.0, float(np.linalg.norm(qd)) * T, float(change), left, accel])

    def window(self, phi: Array) -> int:
        """p = clip(round(θ · φ), p_min, p_max) (a non-finite θ · φ gives p_max)."""
        theta = np.asarray(self.theta, dtype=float)
        return int(window_size(theta, np.asarray(phi, dtype=float), self.p_min, self.p_max))

    def choose(self, robot: Robot, q: Array, qd: Array, t_left: float, accel: float, ts: float) -> int:
        """p_k for the state and the task."""
        if self.constant:
            return self.window(np.array([1.0, 0.0, 0.0, 0.0, 0.0]))
        return self.window(self.features(robot, q, qd, t_left, accel, ts))

    def to_json(self) -> str:
        body = {"name": self.name, "features": list(FEATURES), "theta": list(self.theta)}
        return json.dumps({**body, "p_min": self.p_min, "p_max": self.p_max}, indent=2) + "\n"

    @classmethod
    def from_json(cls, text: str, source: str = "policy") -> WindowPolicy:
        """Parse a policy file; raise ConfigError with one line when it is not one."""
        try:
            data = json.loads(text)
            return cls(str(data["name"]), tuple(data["theta"]), int(data["p_min"]), int(data["p_max"]))
        except (ValueError, KeyError, TypeError, OverflowError, RecursionError) as error:
            raise ConfigError(f"{source}: not a window policy ({type(error).__name__}: {error})") from None


#: the adaptive rule, θ = (20, 150, 300, 40, 0) on [20, 200]: see `adaptive_rule` for the reasoning
ADAPTIVE = WindowPolicy("adaptive", (20.0, 150.0, 300.0, 40.0, 0.0), 20, 200)


def adaptive_rule() -> WindowPolicy:
    """The adaptive window: p_k = clip(20 + 150 ‖q̇_k‖T̄ + 300 ΔM_k + 40 min(T_f − t_k, T̄)⁺/T̄, 20, 200).

    The preview approximates the next torque by freezing q̇ over T = p T_s (q_{k+} = q_k + q̇_k T,
    h_{k+} a finite difference over T): the longer the window, the more is approximated. A long
    window only pays when the arm is about to change a lot: fast joints (‖q̇‖ T̄, the joint travel
    over the longest window) or an inertia that changes over the window (ΔM_k, the previewed
    relative change of M), which is when the instantaneous scheme's myopia builds the self-motion
    that makes it diverge. When the joints are slow, M barely changes and the path is ending
    (min(T_f − t_k, T̄)⁺/T̄ → 0: past T_f there is nothing left to anticipate), the window shrinks.
    It never goes below the floor p_min = 20 (20 ms), so the scheme keeps a real preview and does
    not degenerate into the instantaneous one.
    """
    return ADAPTIVE


LEARNED_FILE = "learned.json"


def load_policy(path: str | Path) -> WindowPolicy:
    """A policy written by `mintorque train-preview`."""
    path = Path(path)
    return WindowPolicy.from_json(read_text(path, "a policy file"), str(path))


def is_policy_file(path: Path) -> bool:
    """Whether the file is a window policy (one that `train-preview` may replace)."""
    try:
        WindowPolicy.from_json(read_text(path, "a policy file"), str(path))
    except ConfigError:
        return False
    return True


def learned() -> WindowPolicy:
    """The trained policy shipped with the package."""
    text = resources.files("mintorque.schemes").joinpath(LEARNED_FILE).read_text()
    policy = WindowPolicy.from_json(text, f"mintorque/schemes/{LEARNED_FILE}")
    return WindowPolicy("learned", policy.theta, policy.p_min, policy.p_max)


def named_policy(name: str | int) -> WindowPolicy:
    """The window of `[control] preview`: an integer p, "adaptive" or "learned"."""
    if isinstance(name, int) and not isinstance(name, bool):
        if name < 1:
            raise ConfigError(f"control.preview: must be an integer ≥ 1, got {name}")
        return WindowPolicy.fixed(name)
    if name == "adaptive":
        return ADAPTIVE
    if name == "learned":
        return learned()
    raise ConfigError(f'control.preview: an integer ≥ 1, "adaptive" or "learned", got {name!r}')
