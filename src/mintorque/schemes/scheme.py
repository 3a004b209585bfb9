"""A scheme: the substitutions (Q, r, A, b) into the general solution, then one solve.

Task-level feedback, common to all schemes:

    b_k = ẍ_d(t_k) + K_D (ẋ_d(t_k) − J_k q̇_k) + K_P (x_d(t_k) − f(q_k)) − h_k

with x_d − f(q) the robot's `task_error` (for a pose task its orientation rows are log(R_d Rᵀ)).

Instantaneous (MTN, MTIWN, MTSIWN): z = q̈_k, A = J_k, b = b_k and one torque stage
τ_k = M_k q̈_k + n_k, which gives Q = M², r = M n (W = I); Q = M, r = n (W = M⁻¹);
Q = I, r = M⁻¹ n (W = M⁻²).

Preview (MBP, MBIWP, MBSIWP): z = (q̈_k, q̈_{k+1}), T = p T_s, q_{k+} = q_k + q̇_k T,
M_{k+} = M(q_{k+}), J_{k+} = J(q_{k+}), S_{k+} = S(q_{k+}, q̇_k), g_{k+} = g(q_{k+}),
h_{k+} = (J_{k+} − J_k) q̇_k / T, and

    A = [[J_k, 0], [J_{k+} − J_k, J_{k+}]],    b = (b_k, ẍ_d(t_k + T) − h_{k+}),
    τ_k ≈ Φ₀ z + e₀,  Φ₀ = [M_k, 0],             e₀ = n_k,
    τ_{k+1} ≈ Φ₁ z + e₁,  Φ₁ = [T S_{k+}, M_{k+}], e₁ = S_{k+} q̇_k + g_{k+}.

Multi-step preview (N = `preview_steps` ≥ 1; N = 1 is the above): z = (q̈_k, q̈_{k+1}, …, q̈_{k+N}),
each previewed state extrapolated as the seed does for one, q_j = q_k + j T q̇_k (j = 0 … N), with
M_j, J_j, S_j = S(q_j, q̇_k), g_j there, and the previewed velocity q̇_j = q̇_k + T Σ_{i<j} q̈_{k+i}
(J̇_j ≈ (J_j − J_{j−1}) / T). Row block j ≥ 1 of A and stage j of the objective are

    A_j = [J_j − J_{j−1}, …, J_j − J_{j−1}, J_j, 0, …],   b_j = ẍ_d(t_k + j T) − (J_j − J_{j−1}) q̇_k / T,
    Φ_j = [T S_j, …, T S_j, M_j, 0, …],                 e_j = S_j q̇_k + g_j,

the first j blocks of each row the repeated ones, weighted ω_{k+1} ‖·‖²_{W_j}.

Damping in the null space, D = d I: the torque is measured from τ_D = −D M q̇, i.e.
S → S + D M in every e_j and Φ_j. Gravity compensation (for arms whose torque interface adds g(q)
itself): the torque is measured from g, i.e. g → 0 in e₀ and e₁. Only q̈_k is applied; the
torque returned is the real one, τ_k = M_k q̈_k + S_k q̇_k + g_k.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mintorque.exceptions import ConfigError
from mintorque.input_limits import MAX_PREVIEW, MAX_PREVIEW_STEPS, check_weights
from mintorque.robots.base import Array, Robot, matvec
from mintorque.schemes.lq import LQProblem, solve
from mintorque.schemes.objectives import TorqueStage, range_span, torque_objective
from mintorque.schemes.registry import Method, method
from mintorque.schemes.window import Lookahead, WindowPolicy
from mintorque.tasks.reference import TaskReference

#: the seed's task gains K_P = 10 I, K_D = I, sample time T_s = 1 ms and window p = 100: the
#: defaults of every scheme, experiment, batch and optimum
SEED_KP = 10.0
SEED_KD = 1.0
SEED_TS = 1e-3
SEED_PREVIEW = 100
#: PTR's velocity-level task gain K_V = kv I (s⁻¹): the seed's K_P / K_D
SEED_KV = SEED_KP / SEED_KD


@dataclass(frozen=True)
class Step:
    """The result of one control step: the joint acceleration to apply and its real torque."""

    qdd: Array
    tau: Array


@dataclass(frozen=True)
class Scheme:
    """A scheme of `mintorque.schemes.METHODS` with its damping d, preview window p, weights (ω_k, ω_{k+1}),
    task gains K_P = kp I, K_D = kd I and sample time T_s = ts; with `gravity_compensation`
    the objective measures τ − g(q) instead of τ. With a `window` policy the preview window
    changes from step to step (p_k, see :mod:`mintorque.schemes.window`); `preview` is then its p_max."""

    method: str = "MBP"
    damping: float = 0.0
    preview: int = SEED_PREVIEW
    weights: tuple[float, float] = (1.0, 1.0)
    kp: float = SEED_KP
    kd: float = SEED_KD
    ts: float = SEED_TS
    gravity_compensation: bool = False
    window: WindowPolicy | Lookahead | None = None
    #: N, the previewed steps of a preview scheme (1: the seed's one step of length T)
    preview_steps: int = 1
    #: PTR only: K_V = kv I of its velocity-level task J q̇_k+1 = ẋ_d + K_V (x_d − f(q_k+1))
    kv: float = SEED_KV
    info: Method = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        try:
            info = method(self.method)
        except KeyError as error:
            raise ConfigError(f"control.method: {error.args[0]}") from None
        object.__setattr__(self, "method", info.name)
        object.__setattr__(self, "info", info)
        for name in ("damping", "kp", "kd", "ts", "kv"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ConfigError(f"control.{name}: must be finite, got {value}")
            if value < 0 or (name == "ts" and value == 0):
                sign = "positive" if name == "ts" else "non-negative"
                raise ConfigError(f"control.{name}: must be {sign}, got {value}")
        if isinstance(self.preview, bool) or int(self.preview) != self.preview or self.preview < 1:
            raise ConfigError(f"control.preview: must be an integer ≥ 1, got {self.preview}")
        object.__setattr__(self, "preview", int(self.preview))
        N = self.preview_steps
        if not isinstance(N, int | np.integer) or isinstance(N, bool) or not 1 <= N <= MAX_PREVIEW_STEPS:
            raise ConfigError(f"control.preview_steps: must be an integer 1 … {MAX_PREVIEW_STEPS}, got {N}")
        object.__setattr__(self, "preview_steps", int(N))
        if self.window is not None:
            if self.window.constant:  # a constant policy is the fixed window
                object.__setattr__(self, "preview", self.window.fixed_window)
                object.__setattr__(self, "window", None)
            else:
                object.__setattr__(self, "preview", self.window.p_max)
        if self.info.preview and self.preview_steps * self.preview > MAX_PREVIEW:
            N, p = self.preview_steps, self.preview
            raise ConfigError(
                f"control.preview_steps: N p = {N} × {p} samples previewed, more than {MAX_PREVIEW:g}"
            )
        wk, wk1 = check_weights(self.weights)
        object.__setattr__(self, "weights", (float(wk), float(wk1)))

    @property
    def window_steps(self) -> int:
        """p, or 0 for an instantaneous scheme (the value reported in metrics)."""
        return self.preview if self.info.preview else 0

    @property
    def previewed(self) -> int:
        """N, the previewed steps (0 for an instantaneous scheme)."""
        return self.preview_steps if self.info.preview else 0

    @property
    def horizon(self) -> float:
        """T = p T_s, the preview time of one previewed step (0 for an instantaneous scheme)."""
        return self.window_steps * self.ts

    @property
    def preview_name(self) -> int | str:
        """p (0 for an instantaneous scheme), or the window policy's name when p changes."""
        if self.window is not None and self.info.preview:
            return self.window.name
        return self.window_steps

    def window_at(
        self, robot: Robot, q: Array, qd: Array, t_left: float, accel: float, duration: float
    ) -> int:
        """p_k at the state (q_k, q̇_k), with T_f − t_k = t_left and T_f = duration (p for a fixed
        window); a policy's p_k is chosen every `window.every` samples, and held between."""
        if self.window is None or not self.info.preview:
            return self.window_steps
        if isinstance(self.window, Lookahead):
            raise ConfigError(
                "control.preview: a look-ahead window is chosen by the loop (it needs the task)"
            )
        return self.window.choose(robot, q, qd, t_left, accel, self.ts, duration)

    def label(self) -> str:
        parts = [self.method]
        if self.info.preview and self.window is not None:
            parts.append(f"p={self.window.name}")
        elif self.info.preview and self.preview != 100:
            parts.append(f"p={self.preview}")
        if self.previewed > 1:
            parts.append(f"N={self.preview_steps}")
        if self.damping:
            parts.append(f"D={self.damping:g}I")
        if self.info.next_torque and self.kv != SEED_KV:
            parts.append(f"K_V={self.kv:g}")
        if self.gravity_compensation:
            parts.append("τ−g")
        return " ".join(parts)

    def torque_span(self, robot: Robot) -> Array | None:
        """τmax − τmin of each joint for the torque-range weighting W_B (None for the other W);
        ConfigError when the robot has no torque limits to make it from."""
        if not self.info.weighting.needs_torque_limits:
            return None
        missing = (
            f"control.method: {self.method} weights each torque by its range and needs "
            "robot.torque_limits (a finite limit for every joint)"
        )
        return range_span(robot.torque_limits, robot.n, self.method, missing)

    def task_rhs(self, robot: Robot, q: Array, qd: Array, ref: TaskReference) -> Array:
        """b_k = ẍ_d + K_D (ẋ_d − J q̇) + K_P e − h, e = x_d − f(q) (`Robot.task_error`); for a
        stack of states too (see `Robot.along`)."""
        J = robot.J(q)
        error = robot.task_error(q, ref.x)
        return ref.xdd + self.kd * (ref.xd - matvec(J, qd)) + self.kp * error - robot.h(q, qd)

    def problem(
        self, robot: Robot, q: Array, qd: Array, ref: TaskReference, p: int | None = None
    ) -> LQProblem:
        """The substitutions (Q, r, A, b) of this scheme at the state (q_k, q̇_k), with the window
        p_k = p (default: the scheme's own p); ref.xdd_preview must be ẍ_d(t_k + j p_k T_s) for
        j = 1 … N (N × m, or m for N = 1; `Task.reference(t_k, T, N)`)."""
        d, weighting = self.damping, self.info.weighting
        span = self.torque_span(robot)

        def W(M: Array) -> Array:
            return weighting.W(M, span)

        M, J = robot.M(q), robot.J(q)
        gamma = 0.0 if self.gravity_compensation else 1.0  # share of gravity in the objective
        Sd = robot.S(q, qd) + d * M
        e0 = Sd @ qd + gamma * robot.g(q)
        b_k = self.task_rhs(robot, q, qd, ref)
        omega_k, omega_k1 = self.weights
        if not self.info.preview:
            Q, r = torque_objective([TorqueStage(M, e0, W(M), omega_k)])
            return LQProblem(Q, r, J, b_k)
        n, N = robot.n, self.preview_steps
        T = (self.window_steps if p is None else p) * self.ts
        ahead = np.reshape(ref.xdd_preview, (N, -1))  # ẍ_d(t_k + j T), j = 1 … N
        m = J.shape[0]
        A = np.zeros(((N + 1) * m, (N + 1) * n))
        A[:m, :n] = J
        b = [b_k]
        stages = [TorqueStage(np.hstack((M, np.zeros((n, N * n)))), e0, W(M), omega_k)]
        J_prev = J
        for j in range(1, N + 1):
            q_j = q + qd * (j * T)
            M_j, J_j = robot.M(q_j), robot.J(q_j)
            Sd_j = robot.S(q_j, qd) + d * M_j
            dJ = J_j - J_prev
            rows = slice(j * m, (j + 1) * m)
            A[rows, : j * n] = np.tile(dJ, j)
            A[rows, j * n : (j + 1) * n] = J_j
            b.append(ahead[j - 1] - dJ @ qd / T)
            Phi = np.hstack((np.tile(T * Sd_j, j), M_j, np.zeros((n, (N - j) * n))))
            stages.append(TorqueStage(Phi, Sd_j @ qd + gamma * robot.g(q_j), W(M_j), omega_k1))
            J_prev = J_j
        Q, r = torque_objective(stages)
        return LQProblem(Q, r, A, np.concatenate(b))

    def local(self) -> Scheme:
        """The closed-form scheme whose step this one's answer is: itself, or for PTR the MTNB whose
        torque is its first guess (`mintorque.schemes.ptr`), with the same gains and T_s."""
        if not self.info.next_torque:
            return self
        return Scheme(
            "MTNB", kp=self.kp, kd=self.kd, ts=self.ts, gravity_compensation=self.gravity_compensation
        )

    def step(self, robot: Robot, q: Array, qd: Array, ref: TaskReference, p: int | None = None) -> Step:
        """q̈_k from the general solution, and the real torque τ_k = M q̈_k + S q̇_k + g."""
        if self.info.next_torque:
            raise ConfigError(
                "Scheme.step: PTR's step needs the task at the next sample; run it through "
                "mintorque.simulation.simulate, or PeakTorqueReduction.on(robot, task) in a loop of one's own"
            )
        z = solve(self.problem(robot, q, qd, ref, p))
        qdd = z[: robot.n]
        return Step(qdd, robot.tau(q, qd, qdd))
