"""The closed loop: the scheme chooses q̈_k and τ_k from the state, the plant advances.

With the ideal plant (the default) the next state is the schemes' own integration,

    q_{k+1} = q_k + q̇_k T_s + ½ q̈_k T_s²,     q̇_{k+1} = q̇_k + q̈_k T_s;

with a physics engine as the plant, τ_k is applied for one sample and the state is read back.
Samples k = 0 … N, N = round(T_f / T_s), plus round(hold / T_s) samples at rest after the path.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol

import numpy as np

from mintorque.exceptions import ConfigError, SingularityError
from mintorque.input_limits import check_hold, check_series, samples_of
from mintorque.robots.base import Array, Robot
from mintorque.schemes.ptr import PeakTorqueReduction
from mintorque.schemes.scheme import Scheme, Step
from mintorque.schemes.window import Lookahead, require_ideal_plant
from mintorque.simulation.plants import IdealPlant, Plant, integrate
from mintorque.simulation.run import Origin, Run
from mintorque.tasks.base import Task
from mintorque.tasks.reference import TaskReference

#: a joint speed above this (rad/s) counts as divergence
DIVERGENCE_SPEED = 1e4


def diverging(q: Array, qd: Array) -> bool:
    """Whether a run stops here as diverged: q or q̇ not finite, or ‖q̇‖ > DIVERGENCE_SPEED."""
    return not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and np.linalg.norm(qd) <= DIVERGENCE_SPEED)


class Controller(Protocol):
    """What chooses each sample's command, beside the `Plant` that applies it: the state
    (q_k, q̇_k) and the task's reference at t_k give the `Step` (q̈_k, τ_k)."""

    def __call__(self, q: Array, qd: Array, ref: TaskReference, /) -> Step: ...


def finished(controller: object, run: Run) -> Run:
    """The run as its controller reports it: a controller with a `finish(run) -> Run` method (a
    receding horizon's: its origin, solves and solve time) rewrites the run the loop made."""
    finish = getattr(controller, "finish", None)
    return finish(run) if callable(finish) else run


#: smallest σ_min(J)/σ_max(J) accepted at the start configuration
RANK_TOLERANCE = 1e-6


def sample_count(task: Task, ts: float, hold: float = 0.0) -> int:
    """Number of samples of a run, N + 1 with N = round(T_f / T_s) + round(hold / T_s).

    Refused (ConfigError) above `mintorque.input_limits.MAX_SAMPLES`, before anything is allocated.
    """
    return samples_of(task.duration, ts, hold)


def check_start(robot: Robot, q0: Array) -> None:
    """Raise if the start configuration is non-finite or J(q0) loses rank."""
    if q0.shape != (robot.n,):
        raise ConfigError(f"robot.q0_deg: needs {robot.n} angles, got {q0.size}")
    if robot.m > robot.n:
        raise SingularityError(
            f"robot: a task of {robot.m} rows needs at least {robot.m} joints; "
            f"the {robot.describe()} has {robot.n}"
        )
    if not np.all(np.isfinite(q0)):
        raise ConfigError(f"robot.q0_deg: must be finite, got {np.degrees(q0).tolist()}")
    sigma = np.linalg.svd(robot.J(q0), compute_uv=False)
    if sigma[-1] <= RANK_TOLERANCE * sigma[0]:
        raise SingularityError(
            f"robot.q0_deg: the task Jacobian loses rank at the start configuration "
            f"{np.round(np.degrees(q0), 6).tolist()} deg (σ_min/σ_max = {sigma[-1] / sigma[0]:.2e})"
        )
    check_inertia(robot, q0)


#: smallest λ_min/λ_max of M(q0) accepted: below it the arm has a joint that moves (almost) nothing
INERTIA_TOLERANCE = 1e-12


def check_inertia(robot: Robot, q0: Array) -> None:
    """Raise if M(q0) or g(q0) is not finite (the model's numbers overflow), or M(q0) is not positive
    definite (λ_min ≤ INERTIA_TOLERANCE λ_max): a joint that moves no mass or inertia has no torque
    to minimise and M⁻¹ does not exist."""
    M, g = np.asarray(robot.M(q0)), np.asarray(robot.g(q0))
    if not (np.all(np.isfinite(M)) and np.all(np.isfinite(g))):
        raise ConfigError(
            "robot: M(q0) or g(q0) is not finite: the model's masses, lengths, inertias or gravity overflow"
        )
    scale = float(np.max(np.abs(M)))
    values, vectors = np.linalg.eigh(M / scale) if scale > 0 else (np.zeros(robot.n), np.eye(robot.n))
    if not values[0] > INERTIA_TOLERANCE * values[-1]:
        ratio = max(values[0], 0.0) / values[-1] if values[-1] > 0 else 0.0
        joint = int(np.argmax(np.abs(vectors[:, 0])))
        names = getattr(robot, "joint_names", ())
        shown = repr(names[joint]) if len(names) > joint else str(joint + 1)
        raise ConfigError(
            f"robot: the mass matrix M(q0) is singular (λ_min/λ_max = {ratio:.0e}"
            f"): joint {shown} moves no mass or inertia; each joint needs mass or inertia after it"
        )


def check_run(robot: Robot, task: Task, q0: Array, hold: float) -> Array:
    """The checks before any run: the start configuration, the hold time and the line's reach.

    Returns q0 as a float array; raises a one-line MintorqueError on bad input.
    """
    q0 = np.asarray(q0, dtype=float)
    check_start(robot, q0)
    check_hold(hold)
    task.check_reachable(robot)
    return q0


def check_first_step(robot: Robot, task: Task, scheme: Scheme, q0: Array) -> None:
    """Raise if the scheme's first step at rest at q0 does not solve in double precision or its
    torque overflows (‖τ_0‖² not finite): values that are each finite but whose products are not
    (masses × accelerations, the damping D M, gravity × mass, an arm of 1e-150 m)."""
    ref = task.reference(0.0, scheme.horizon, max(scheme.previewed, 1))
    with np.errstate(all="ignore"):
        try:
            step = scheme.local().step(robot, q0, np.zeros(robot.n), ref)
            tau, qdd = np.asarray(step.tau), np.asarray(step.qdd)
            finite = bool(np.all(np.isfinite(qdd)) and math.isfinite(float(tau @ tau)))
        except (np.linalg.LinAlgError, ValueError, ZeroDivisionError, OverflowError):
            finite = False
    if not finite:
        raise ConfigError(
            "the first control step overflows double precision: the experiment's values (masses, "
            "lengths, gravity, accelerations, gains, damping) are each finite but too far apart"
        )


def check_size(robot: Robot, task: Task, ts: float, hold: float) -> int:
    """The samples of a run, refused when they or their time series exceed the input limits, or
    when the task's motion is shorter than half a sample (T_f < T_s / 2: no sample would see it)."""
    samples = sample_count(task, ts, hold)
    if round(task.duration / ts) == 0:
        raise ConfigError(
            f"task: its motion lasts {task.duration:.3g} s, less than half a sample (control.ts = {ts:g} s), "
            "so no sample would follow it; make it longer or slower, or lower control.ts"
        )
    check_series(samples, robot.n, robot.m)
    return samples


def simulate(
    robot: Robot,
    task: Task,
    scheme: Scheme,
    q0: Array,
    hold: float = 0.0,
    progress: Callable[[int], None] | None = None,
    plant: Plant | None = None,
    controller: Controller | None = None,
) -> Run:
    """Run the closed loop of `scheme` on `robot` along `task` from rest at q0.

    `plant` defaults to the ideal one; `controller(q, q̇, ref)` to `scheme.step` on `robot` (the
    compiled step, `CompiledStep`, gives the same result; a bounded scheme's is `BoundedScheme.on`,
    a receding horizon's `RecedingController`), or for PTR to `PeakTorqueReduction.on`. A
    controller with a `finish` method has the last word on the run (`finished`).
    """
    q0 = check_run(robot, task, q0, hold)
    plant = plant or IdealPlant()
    if controller is None and scheme.info.next_torque:  # PTR reads the task at the next sample
        controller = PeakTorqueReduction.of_scheme(scheme, robot).on(robot, task)
    step_fn = controller or (lambda q, qd, ref: scheme.step(robot, q, qd, ref))
    variable = scheme.window is not None and scheme.info.preview
    if variable:  # a controller of its own: the bounded or the compiled step
        require_ideal_plant("a changing window", controller is not None, isinstance(plant, IdealPlant))
    windows: list[int] = []
    every, p_k = scheme.window.every if variable and scheme.window else 1, scheme.window_steps
    ts, K, n = scheme.ts, check_size(robot, task, scheme.ts, hold), robot.n
    if variable and isinstance(scheme.window, Lookahead):  # its rollouts grow with the samples²
        scheme.window.check_run(task.duration, ts, hold, n, reference=True)
    t = np.arange(K) * ts
    q_log, qd_log, qdd_log, tau_log = (np.empty((K, n)) for _ in range(4))
    P = robot.position_rows  # x and x_d record the positions; a pose task its orientation error
    x_log, xd_log = np.empty((K, P)), np.empty((K, P))
    orientation = np.empty(K) if robot.pose else None
    plant.reset(q0)
    diverged, k = False, 0
    relaxed: list[int] = []
    # a run that overflows is reported as diverged, not warned about
    with np.errstate(all="ignore"):
        for k in range(K):
            q, qd = plant.state()
            if diverging(q, qd):
                diverged = True
                break
            try:
                if variable:
                    if k % every == 0:  # the window's p_k, held for `every` samples
                        p_k = _window_choice(robot, scheme, task, q, qd, k, K, p_k)
                    ref = task.reference(t[k], p_k * ts, max(scheme.previewed, 1))
                    step = scheme.step(robot, q, qd, ref, p_k)
                else:
                    p_k = scheme.window_steps
                    ref = task.reference(t[k], scheme.horizon, max(scheme.previewed, 1))
                    step = step_fn(q, qd, ref)
            except (np.linalg.LinAlgError, ValueError):  # a singular or non-finite step (SciPy: ValueError)
                diverged = True
                break
            if not (np.all(np.isfinite(step.qdd)) and np.all(np.isfinite(step.tau))):
                diverged = True
                break
            if getattr(step, "relaxed", False):  # a bounded scheme that had to relax the task
                relaxed.append(k)
            q_log[k], qd_log[k], qdd_log[k], tau_log[k] = q, qd, step.qdd, step.tau
            windows.append(p_k)
            x_log[k], xd_log[k] = robot.f(q)[:P], ref.x[:P]
            if orientation is not None:
                orientation[k] = np.linalg.norm(robot.task_error(q, ref.x)[P:])
            plant.advance(step.tau, step.qdd, ts)
            if progress is not None:
                progress(1)
        else:
            k = K
    extra = {**window_stats(windows), **({"relaxed_steps": relaxed} if relaxed else {})}
    series = (t[:k], q_log[:k], qd_log[:k], qdd_log[:k], tau_log[:k], x_log[:k], xd_log[:k])
    origin = Origin.of(scheme, plant.name)
    rotation = None if orientation is None else orientation[:k]
    return finished(step_fn, Run(robot, task, origin, ts, *series, diverged, extra, scheme, rotation))


def _window_choice(
    robot: Robot, scheme: Scheme, task: Task, q: Array, qd: Array, k: int, samples: int, p: int
) -> int:
    """p_k of a changing window at sample k: a `Lookahead`'s, or the policy's for the time left."""
    if isinstance(scheme.window, Lookahead):
        return lookahead_choice(robot, scheme, task, q, qd, k, samples, p)
    t_k = k * scheme.ts
    return scheme.window_at(robot, q, qd, task.duration - t_k, task.accel, task.duration)


def lookahead_choice(
    robot: Robot, scheme: Scheme, task: Task, q: Array, qd: Array, k: int, samples: int, p: int
) -> int:
    """p_k of a `Lookahead` window (the NumPy reference of `mintorque.fast.windows.lookahead_window`):
    argmin over c ∈ {p} ∪ choices of Σ_{j=k}^{k+H−1} ‖τ_j(c) − γ g_j‖²_W T_s (the scheme's own W,
    γ = 1 when it compensates gravity, else 0), the loop run on from (q_k, q̇_k) with the fixed window c on
    the ideal plant; a candidate that diverges or fails costs inf."""
    window = scheme.window
    assert isinstance(window, Lookahead)
    ts, weighting, span = scheme.ts, scheme.info.weighting, scheme.torque_span(robot)
    end = samples if window.horizon == 0 else min(samples, k + window.horizon)
    best, pick = math.inf, p
    for c in [p, *(c for c in window.choices if c != p)]:
        q2, qd2, cost = q.copy(), qd.copy(), 0.0
        for j in range(k, end):
            if diverging(q2, qd2):
                cost = math.inf
                break
            try:
                step = scheme.step(
                    robot, q2, qd2, task.reference(j * ts, c * ts, max(scheme.previewed, 1)), c
                )
            except (np.linalg.LinAlgError, ValueError):
                cost = math.inf
                break
            u = step.tau - robot.g(q2) if scheme.gravity_compensation else step.tau
            cost += float(u @ weighting.W(robot.M(q2), span) @ u) * ts
            if not cost < best:
                break
            q2, qd2 = integrate(q2, qd2, step.qdd, ts)
        if cost < best:
            best, pick = cost, c
    return pick


def window_stats(windows: list[int]) -> dict[str, float]:
    """preview_mean, preview_min and preview_max of the windows p_k of a run's samples."""
    if not windows:
        return {"preview_mean": float("nan"), "preview_min": float("nan"), "preview_max": float("nan")}
    return {
        "preview_mean": float(np.mean(windows)),
        "preview_min": float(min(windows)),
        "preview_max": float(max(windows)),
    }
