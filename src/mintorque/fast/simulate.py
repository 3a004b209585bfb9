"""The compiled path behind the same interface as the reference: `simulate_fast` and `CompiledStep`."""

from __future__ import annotations

import functools
import weakref
from collections.abc import Callable
from typing import Any

import numpy as np

from mintorque.exceptions import ConfigError, WorkspaceError
from mintorque.fast import chain, planar, ptr, rollout, step
from mintorque.fast.bounds import RELAXED, Bounds
from mintorque.fast.chain import Chain, chain_record
from mintorque.fast.kept import bounds_record, ptr_record
from mintorque.fast.planar import Planar
from mintorque.fast.ptr import PTRLimits
from mintorque.fast.reference import Task as TaskRecord
from mintorque.fast.reference import line_task, table_task
from mintorque.fast.rollout import (
    DIVERGED,
    N_SCALAR_METRICS,
    PREVIEW_MAX,
    PREVIEW_MIN,
    PREVIEW_SUM,
    SAMPLES,
    Logs,
)
from mintorque.fast.step import GAINS, WORKSPACE, Gains
from mintorque.fast.windows import LOOKAHEAD, POLICY, WINDOW, Fixed, Window
from mintorque.metrics import METRIC_NAMES
from mintorque.robots.base import Array, Robot
from mintorque.robots.limits import Limits, joint_limits
from mintorque.robots.pinocchio import PinocchioArm
from mintorque.robots.planar import REACH_TOLERANCE, PlanarArm
from mintorque.schemes import objectives
from mintorque.schemes.bounded import BoundedStep
from mintorque.schemes.ptr import torque_max
from mintorque.schemes.scheme import Scheme, Step
from mintorque.schemes.window import Lookahead, WindowPolicy, require_ideal_plant
from mintorque.simulation.loop import check_run, check_size
from mintorque.simulation.run import Origin, Run
from mintorque.tasks.base import Task
from mintorque.tasks.line import LineTask
from mintorque.tasks.pose import PoseTask
from mintorque.tasks.reference import TaskReference

ArmRecord = Planar | Chain


#: the most joints for which the kernels are compiled with n as a constant (loops unrolled)
UNROLL_JOINTS = 12


def joint_token(robot: Robot) -> Any:
    """What the kernels read n from (`len(token)`): a tuple of n values, so that n is a
    compile-time constant and every small loop is unrolled (7 joints: MBP 4.6 µs against 5.5 µs
    rolled); beyond `UNROLL_JOINTS` an array, as the unrolled code would grow as n³ and take
    minutes to compile."""
    return (0.0,) * robot.n if robot.n <= UNROLL_JOINTS else np.zeros(robot.n)


def supports(robot: Robot) -> bool:
    """Whether the compiled path has kernels for this robot: planar arms, and Pinocchio models
    whose joints are all revolute or prismatic (every URDF arm mintorque loads)."""
    try:
        arm_record(robot)
    except TypeError:
        return False
    return True


@functools.singledispatch
def arm_record(robot: Robot) -> ArmRecord:
    """The kernels' arm record: a `Planar` (masses, lengths, com, inertias, gravity) for a planar
    arm, a `Chain` (the model's tree, placements and inertias) for a Pinocchio arm: one adapter
    per kind of robot, registered below.

    Raises TypeError for a robot the compiled path has no terms for.
    """
    raise TypeError(f"the compiled path has no kernels for {type(robot).__name__}")


@arm_record.register
def _(robot: PlanarArm) -> Planar:
    return Planar(
        np.asarray(robot.masses, dtype=float),
        np.asarray(robot.lengths, dtype=float),
        np.asarray(robot.com, dtype=float),
        np.asarray(robot.inertias, dtype=float),
        np.asarray(robot.gravity_vector, dtype=float),
    )


#: each live Pinocchio arm's `Chain`, built once (its model's tree walked in Python)
_CHAINS: dict[int, Chain] = {}


@arm_record.register
def _(robot: PinocchioArm) -> Chain:
    key = id(robot)
    if key not in _CHAINS:
        _CHAINS[key] = chain_record(robot)
        weakref.finalize(robot, _CHAINS.pop, key, None)
    return _CHAINS[key]


def task_record(task: Task, scheme: Scheme, samples: int) -> TaskRecord:
    """The kernels' task over a run of `samples` samples: a line's (its bang-bang profile computed
    in the loop), any other task's table at t_k = k T_s over the samples and the longest preview
    past them."""
    ts = scheme.ts
    if isinstance(task, LineTask):
        x0, u = np.asarray(task.x0, dtype=float), np.asarray(task.direction, dtype=float)
        return line_task(x0, u, task.length, task.profile.accel, ts, samples)
    if isinstance(task, PoseTask) and isinstance(task.position, LineTask):
        # x_d = (x0, r_d) + s(t) (u, 0): the orientation rows held
        line = task.position
        x0 = np.concatenate((np.asarray(line.x0, dtype=float), task.rotation))
        u = np.concatenate((np.asarray(line.direction, dtype=float), np.zeros(3)))
        return line_task(x0, u, line.length, line.profile.accel, ts, samples)
    longest = scheme.window.p_max if scheme.window is not None else scheme.preview
    x, xd, xdd = task.sampled(ts, samples + scheme.previewed * int(longest) + 1)
    return table_task(x, xd, xdd, float(task.duration), float(task.accel), ts, samples)


def limits_record(
    robot: Robot, bounded: bool = False, scheme: Scheme | None = None
) -> Limits | Bounds | PTRLimits:
    """The kernels' limits of a robot: measured, or kept each step when `bounded`, or kept by PTR's
    step for a PTR `scheme` (its torque limits, required, with its W_B and K_V)."""
    limits = joint_limits(robot)
    if scheme is not None and scheme.info.next_torque:
        torque_max(robot)  # a finite torque limit on every joint
        return ptr_record(limits, range_weights(scheme, robot), scheme.kv)
    if (
        bounded
        and not np.isfinite(
            np.concatenate((limits.lower, limits.upper, limits.velocity, limits.torque))
        ).any()
    ):
        raise ConfigError("control.bounded: the robot has no torque, velocity or position limits to keep")
    return bounds_record(limits, bounded)


def window_record(window: WindowPolicy | Lookahead | None, p: Any) -> Fixed | Window:
    """The kernels' window: `Fixed` at p (one value, or one per rollout), or a `Window` with a
    policy's network, head and interval, or a look-ahead's candidates, when it changes the window
    from step to step."""
    if window is None or window.constant:
        return Fixed(int(p) if np.ndim(p) == 0 else np.array(p, dtype=np.int64))
    none = np.zeros(0, dtype=np.int64)
    fields = dict(p=p, params=np.zeros(0), dims=none, choices=none, every=1, horizon=0, hidden=np.zeros(0))
    if isinstance(window, Lookahead):
        fields.update(kind=LOOKAHEAD, choices=window.choices, every=window.every, horizon=window.horizon)
        fields.update(p_min=0, p_max=0)
    else:
        dims = np.array(window.dims, dtype=np.int64)
        fields.update(
            kind=POLICY, params=window.params, dims=dims, choices=window.choices, every=window.every
        )
        fields.update(p_min=window.p_min, p_max=window.p_max, hidden=np.zeros(2 * int(dims.max())))
    if np.ndim(p) == 0:
        return WINDOW.make(**fields)
    record = WINDOW.make(**{**fields, "p": 0})  # a batch's: one p per rollout
    return record._replace(p=np.array(p, dtype=np.int64))


def range_weights(scheme: Scheme, robot: Robot) -> np.ndarray:
    """wb = s_min / s_i of each joint (s = τmax − τmin) for the torque-range weighting W_B = diag(wb²),
    ones otherwise (`mintorque.schemes.objectives.range_weights`)."""
    span = scheme.torque_span(robot)
    return np.ones(robot.n) if span is None else objectives.range_weights(span)


def gains_record(scheme: Scheme, robot: Robot) -> Gains:
    """The kernels' `Gains` of a scheme on a robot."""
    return GAINS.make(
        weight=scheme.info.weighting.value,
        preview=scheme.info.preview,
        d=scheme.damping,
        wk=scheme.weights[0],
        wk1=scheme.weights[1],
        kp=scheme.kp,
        kd=scheme.kd,
        gobj=0.0 if scheme.gravity_compensation else 1.0,
        steps=scheme.preview_steps,
        wb=range_weights(scheme, robot),
    )


def simulate_fast(
    robot: Robot,
    task: Task,
    scheme: Scheme,
    q0: Array,
    hold: float = 0.0,
    progress: Callable[[int], None] | None = None,
    bounded: bool = False,
) -> Run:
    """`mintorque.simulation.simulate`, run by the compiled kernels (see `supports`); with
    `bounded`, the scheme keeps the robot's limits each step (`mintorque.schemes.bounded`)."""
    if scheme.window is not None and scheme.info.preview:
        require_ideal_plant("a changing window", bounded, ideal=True)
    arm = arm_record(robot)
    q0 = np.array(check_run(robot, task, q0, hold))  # a copy: writable and contiguous, one type
    K, n, m = check_size(robot, task, scheme.ts, hold), robot.n, robot.m
    t = np.empty(K)
    q, qd, qdd, tau = (np.empty((K, n)) for _ in range(4))
    x, x_d = np.empty((K, m)), np.empty((K, m))
    metrics = np.zeros(N_SCALAR_METRICS + n)
    stage = np.zeros(K, dtype=np.int64)
    orientation = np.empty(K if robot.pose else 0)
    logs = Logs(t, q, qd, qdd, tau, x, x_d, stage, orientation)
    window = window_record(scheme.window, scheme.preview)
    records = (
        task_record(task, scheme, K),
        gains_record(scheme, robot),
        window,
        arm,
        limits_record(robot, bounded, scheme),
    )
    kept = rollout.rollout(q0, *records, logs, metrics, joint_token(robot))
    if progress is not None:
        progress(kept)
    columns = metric_columns(metrics[None, :], n, bounded or scheme.info.next_torque)
    stats: dict[str, object] = {k: float(columns[k][0]) for k in WINDOW_STATS}
    # the metrics the kernel accumulated, as `Run.metrics` names them (a run of no sample: from the series)
    names = (*METRIC_NAMES, *(f"peak_torque_j{i + 1}" for i in range(n)))
    computed: dict[str, float | bool] = {name: float(columns[name][0]) for name in names}
    computed["diverged"] = bool(columns["diverged"][0])
    relaxed = np.flatnonzero(stage[:kept] >= RELAXED)
    if len(relaxed):
        stats["relaxed_steps"] = relaxed.tolist()
    origin, diverged = Origin.of(scheme, bounded=bounded), bool(metrics[DIVERGED])
    P = robot.position_rows  # the run records the positions, and a pose task's orientation error
    series = (t[:kept], q[:kept], qd[:kept], qdd[:kept], tau[:kept], x[:kept, :P], x_d[:kept, :P])
    rotation = orientation[:kept] if robot.pose else None
    run = Run(robot, task, origin, scheme.ts, *series, diverged, dict(stats), scheme, rotation)
    run.computed = computed if kept else None
    return run


#: the window's statistics of a run, `_window_stats`
WINDOW_STATS = ("preview_mean", "preview_min", "preview_max")


def _window_stats(out: Array) -> dict[str, Array]:
    """preview_mean, preview_min, preview_max from the kernels' metric rows (one value per row)."""
    kept = out[:, SAMPLES]
    with np.errstate(invalid="ignore", divide="ignore"):
        return {
            "preview_mean": np.where(kept > 0, out[:, PREVIEW_SUM] / kept, np.nan),
            "preview_min": np.where(kept > 0, out[:, PREVIEW_MIN], np.nan),
            "preview_max": np.where(kept > 0, out[:, PREVIEW_MAX], np.nan),
        }


def metric_columns(out: Array, n: int, bounded: bool) -> dict[str, np.ndarray]:
    """The named columns of the kernels' metric rows (one row per rollout): the metrics of
    `mintorque.metrics`, `diverged`, `samples`, the window's statistics and (bounded) `relaxed_steps`."""
    columns: dict[str, np.ndarray] = {name: out[:, i] for i, name in enumerate(METRIC_NAMES)}
    for i in range(n):
        columns[f"peak_torque_j{i + 1}"] = out[:, N_SCALAR_METRICS + i]
    columns["diverged"] = out[:, DIVERGED] > 0
    columns["samples"] = out[:, SAMPLES].astype(np.int64)
    columns.update(_window_stats(out))
    if bounded:
        columns["relaxed_steps"] = out[:, rollout.RELAXED_STEPS].astype(np.int64)
    return columns


def _start_kinematics(robot: Robot, q0: Array) -> tuple[Array, Array]:
    """x0 = f(q0) (B × m) and J(q0) (B × m × n) of many start configurations at once."""
    if not isinstance(robot, PlanarArm):
        B, n = q0.shape
        x0, J = np.empty((B, robot.m)), np.empty((B, robot.m, n))
        rollout.start_kinematics(q0, arm_record(robot), x0, J, joint_token(robot))
        return x0, J
    theta = np.cumsum(q0, axis=1)
    lengths = np.asarray(robot.lengths)
    c, s = np.cos(theta) * lengths, np.sin(theta) * lengths
    x0 = np.stack((c.sum(axis=1), s.sum(axis=1)), axis=1)
    # J[:, k] = Σ_{j ≥ k} l_j e⊥(θ_j): reversed cumulative sums
    Jx = -np.cumsum(s[:, ::-1], axis=1)[:, ::-1]
    Jy = np.cumsum(c[:, ::-1], axis=1)[:, ::-1]
    return x0, np.stack((Jx, Jy), axis=1)


def check_lines(robot: Robot, x0: Array, u: Array, L: Array) -> None:
    """Vectorised workspace check of many lines x0 + s u, 0 ≤ s ≤ L: against the annulus of a
    planar arm, against `Robot.unreachable` at both ends for others (whose test is a ball, which
    a segment leaves only if an end does)."""
    if not isinstance(robot, PlanarArm):
        for ends in (x0, x0 + L[:, None] * u):
            i = robot.unreachable(ends)
            if i is not None:
                raise WorkspaceError(
                    f"rollout {i}: the line leaves the reachable workspace of the {robot.describe()}"
                )
        return
    r_min, r_max = robot.reach
    end = x0 + L[:, None] * u
    outer = np.maximum(np.linalg.norm(x0, axis=1), np.linalg.norm(end, axis=1))
    s_star = np.clip(-(x0 * u).sum(axis=1), 0.0, L)
    inner = np.linalg.norm(x0 + s_star[:, None] * u, axis=1)
    tol = REACH_TOLERANCE * r_max
    bad = (outer >= r_max - tol) | ((r_min > 0) & (inner <= r_min + tol))
    if bad.any():
        i = int(np.argmax(bad))
        raise WorkspaceError(
            f"rollout {i}: the line leaves the reachable workspace of the {robot.describe()}"
        )


class CompiledStep:
    """A scheme's control step run by the compiled kernel, for a loop of one's own (see `supports`).

    `CompiledStep(robot, scheme)(q, qd, ref)` returns the same `Step` as `scheme.step(robot, q, qd, ref)`
    (to round-off); the records the kernel reads are built once, here.

    The step is the scheme's own, unbounded: `bounded=True` (or a `BoundedScheme` for `scheme`) is
    refused with a `ConfigError`. PTR's step keeps the torque limits (it is its own, too) and reads
    the task at the next sample: `step(q, qd, ref, ahead=ref_k+1)`, or `step.on(task)` in a loop.
    A step that keeps the arm's limits is the reference one,
    `BoundedScheme.of(scheme, robot).on(robot)`; a whole bounded run is compiled by
    `simulate_fast(..., bounded=True)` and `run_batch` (`BatchControl(bounded=True)`).
    """

    def __init__(self, robot: Robot, scheme: Scheme, *, bounded: bool = False) -> None:
        if bounded or not isinstance(scheme, Scheme):
            self._refuse(scheme)
        self.robot, self.scheme = robot, scheme
        record = arm_record(robot)
        self._token = joint_token(robot)
        n = robot.n
        sizes = step.workspace_sizes(record, n, scheme.previewed)
        buf = np.zeros(WORKSPACE.size(**sizes))
        # q̈ and τ are read from the workspace: views of its fields `qdd` and `tau`
        self._qdd, self._tau = (buf[WORKSPACE.offset(f, **sizes) :][:n] for f in ("qdd", "tau"))
        # the records packed into a few arrays: a call from Python costs time per argument
        self._kernel: Any
        self._args: tuple[Any, ...]
        gains = GAINS.pack(gains_record(scheme, robot))
        arrays = chain.pack(record) if isinstance(record, Chain) else (planar.pack(record),)
        if scheme.info.next_torque:  # PTR: MTNB's step, then its own, with its limits and workspace
            limits = limits_record(robot, scheme=scheme)
            self._kernel = ptr.packed_ptr_step
            self._args = (gains, arrays, buf, limits, ptr.new_ptr_workspace(n, robot.m))
        elif isinstance(record, Chain):
            self._kernel, self._args = step.chain_step, (gains, *arrays, buf)
        else:
            self._kernel, self._args = step.planar_step, (gains, *arrays, buf)

    def on(self, task: Task) -> Callable[[Array, Array, TaskReference], Step]:
        """The step as a closed loop calls it, (q, q̇, ref) → `Step`, along `task`: the step itself,
        or for PTR an adaptor that counts its calls (sample k = 0, 1, …) and gives the step the
        task's reference at t_k+1 = (k + 1) T_s."""
        if not self.scheme.info.next_torque:
            return self
        k = 0

        def ptr_step(q: Array, qd: Array, ref: TaskReference) -> Step:
            nonlocal k
            k += 1
            x, xd, xdd = task.desired(k * self.scheme.ts)
            return self(q, qd, ref, ahead=TaskReference(x, xd, xdd, xdd))

        return ptr_step

    @staticmethod
    def _refuse(scheme: object) -> None:
        """CompiledStep's answer to a bounded step, or to a scheme that is no `Scheme`."""
        from mintorque.schemes.bounded import BoundedScheme

        if isinstance(scheme, Scheme | BoundedScheme):
            raise ConfigError(
                "CompiledStep: the compiled single step has no bounded mode; for a step that keeps the "
                "arm's limits use BoundedScheme.of(scheme, robot).on(robot), or simulate_fast(..., "
                "bounded=True) for a compiled bounded run"
            )
        raise TypeError(f"CompiledStep: scheme must be a mintorque Scheme, got {type(scheme).__name__}")

    def __call__(
        self,
        q: Array,
        qd: Array,
        ref: TaskReference,
        p: int | None = None,
        ahead: TaskReference | None = None,
    ) -> Step:
        """The step with the window p (default: the scheme's); ref.xdd_preview is ẍ_d(t_k + j p T_s),
        j = 1 … N (`Task.reference(t_k, p T_s, N)`). PTR's step needs `ahead`, the reference at
        t_k+1 (its x, xd and xdd), and returns a `BoundedStep` (its stage: "qp" or "relaxed")."""
        T = self.scheme.horizon if p is None else p * self.scheme.ts
        c = np.ascontiguousarray
        refs = (
            c(ref.x, dtype=float),
            c(ref.xd, dtype=float),
            c(ref.xdd, dtype=float),
            c(np.reshape(ref.xdd_preview, (max(self.scheme.previewed, 1), -1)), dtype=float),
        )
        q, qd = c(q, dtype=float), c(qd, dtype=float)
        if self.scheme.info.next_torque:
            if ahead is None:
                raise TypeError("CompiledStep: PTR's step needs ahead=, the task's reference at t_k+1")
            after = (c(ahead.x, dtype=float), c(ahead.xd, dtype=float), c(ahead.xdd, dtype=float))
            stage = self._kernel(q, qd, refs, (*after, float(self.scheme.ts)), *self._args, self._token)
            if stage == ptr.FAILED:
                raise np.linalg.LinAlgError("the PTR step's factors or QP failed")
            name = "relaxed" if stage == ptr.RELAXED else "qp"
            return BoundedStep(self._qdd.copy(), self._tau.copy(), name)
        if not self._kernel(q, qd, refs, T, *self._args, self._token):
            raise np.linalg.LinAlgError("the step's Q or A Q⁻¹ Aᵀ is not positive definite")
        return Step(self._qdd.copy(), self._tau.copy())
