"""Many rollouts at once: `run_batch` runs B line tasks of one arm on all cores through the
compiled batch and returns their metrics as columns.

The settings of the rollouts are one `BatchControl`: each of its fields is one value for all B
rollouts or one per rollout, checked here as the experiment file's are (`mintorque.experiment`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from mintorque.exceptions import ConfigError
from mintorque.fast import rollout
from mintorque.fast.linalg import RANGE_WEIGHT
from mintorque.fast.ptr import PTRLimits
from mintorque.fast.reference import TASK
from mintorque.fast.rollout import N_SCALAR_METRICS
from mintorque.fast.simulate import (
    _start_kinematics,
    arm_record,
    check_lines,
    joint_token,
    limits_record,
    metric_columns,
    range_weights,
    window_record,
)
from mintorque.fast.step import GAINS, Gains
from mintorque.input_limits import MAX_PREVIEW, MAX_PREVIEW_STEPS, MAX_SAMPLES, check_weights
from mintorque.robots.base import Array, Robot
from mintorque.schemes.registry import method as lookup_method
from mintorque.schemes.scheme import SEED_KD, SEED_KP, SEED_KV, SEED_PREVIEW, SEED_TS, Scheme
from mintorque.schemes.window import Lookahead, WindowPolicy, require_ideal_plant
from mintorque.simulation.loop import RANK_TOLERANCE, check_start


@dataclass(frozen=True)
class BatchControl:
    """The control of B rollouts, each field one value for all or one per rollout: the method, its
    damping d, window p (steps: N of a multi-step preview), weights (w_k, w_k+1), gains, T_s, the
    hold at the end and gravity compensation. `window`, one policy for all, makes the preview
    window change from step to step; `bounded` keeps the robot's limits in every rollout. A batch
    of PTR (`method = "PTR"`) runs it in every rollout, with K_V = kv I."""

    method: Sequence[str] | str = "MBP"
    damping: Array | float = 0.0
    preview: Array | int = SEED_PREVIEW
    preview_steps: Array | int = 1
    weights: tuple[float, float] | Array = (1.0, 1.0)
    kp: Array | float = SEED_KP
    kd: Array | float = SEED_KD
    ts: Array | float = SEED_TS
    hold: Array | float = 0.0
    gravity_compensation: Array | bool = False
    window: WindowPolicy | Lookahead | None = None
    bounded: bool = False
    #: PTR's K_V = kv I, one value for all rollouts (a batch runs PTR in all of them or in none)
    kv: float = SEED_KV

    def methods(self, B: int) -> list[str]:
        """The method of each rollout, each one known."""
        methods = [self.method] * B if isinstance(self.method, str) else list(self.method)
        if len(methods) != B:
            raise ConfigError(f"method: needs one value or {B}")
        for name in methods:
            try:
                lookup_method(name)
            except KeyError as error:
                raise ConfigError(f"method: {error.args[0]}") from None
        return methods

    def ptr(self, B: int) -> bool:
        """Whether the rollouts run PTR: all of them or none, and then without `bounded` (it keeps
        the torque limits itself)."""
        ptr = [lookup_method(name).next_torque for name in self.methods(B)]
        if any(ptr) and not all(ptr):
            raise ConfigError("method: a batch runs PTR in all its rollouts or in none")
        if any(ptr) and self.bounded:
            raise ConfigError("bounded: not for PTR, which keeps the torque limits itself")
        if any(ptr) and not (math.isfinite(self.kv) and self.kv >= 0):
            raise ConfigError(f"kv: must be finite and non-negative, got {self.kv}")
        return any(ptr)

    def limits(self, robot: Robot, B: int) -> Any:
        """The rollouts' limits record (`limits_record`): measured, kept, or PTR's."""
        if self.ptr(B):
            return limits_record(robot, scheme=Scheme("PTR", kv=self.kv))
        return limits_record(robot, self.bounded)

    def windows(self, B: int) -> np.ndarray:
        """p of each rollout (a changing window's p_max: its value at rest and the longest preview)."""
        preview = self.preview
        if self.window is not None and not self.window.constant:
            require_ideal_plant("a changing window", self.bounded, ideal=True)
            preview = self.window.p_max
        p = column("preview", preview, B, np.int64)
        if not (p >= 1).all():
            raise ConfigError(f"preview: invalid value in rollout {int(np.argmin(p >= 1))}")
        if (p > MAX_PREVIEW).any():
            raise ConfigError(f"preview: must be ≤ {MAX_PREVIEW:,}, got {int(p.max())}")
        return p

    def gains(self, robot: Robot, B: int, p: np.ndarray) -> Gains:
        """The `Gains` columns of the B rollouts of windows p (`windows`), every value checked."""
        methods = self.methods(B)
        infos = [lookup_method(name) for name in methods]
        weight = np.array([i.weighting.value for i in infos], dtype=np.int64)
        is_preview = np.array([i.preview for i in infos], dtype=np.bool_)
        steps = _step_counts(self.preview_steps, B)
        if (is_preview & (steps * p > MAX_PREVIEW)).any():
            raise ConfigError(f"preview_steps: N p must be ≤ {MAX_PREVIEW:,} samples previewed")
        w = check_weights(self.weights, "weights")
        w = np.broadcast_to(w, (B, 2)) if w.ndim == 1 else w
        if w.shape != (B, 2):
            raise ConfigError(f"weights: needs one pair or {B}, got shape {w.shape}")
        d = _checked("damping", self.damping, B, lambda v: v >= 0)
        kp = _checked("kp", self.kp, B, lambda v: v >= 0)
        kd = _checked("kd", self.kd, B, lambda v: v >= 0)
        wb = np.ones((B, robot.n))
        ranged = weight == RANGE_WEIGHT
        if ranged.any():
            wb[ranged] = range_weights(Scheme(methods[int(np.argmax(ranged))]), robot)
        compensated = column("gravity_compensation", self.gravity_compensation, B, bool)
        return GAINS.columns(
            weight=weight,
            preview=is_preview,
            d=d,
            wk=np.array(w[:, 0]),  # copies: a view of one pair is read-only
            wk1=np.array(w[:, 1]),
            kp=kp,
            kd=kd,
            gobj=np.where(compensated, 0.0, 1.0),
            steps=steps,
            wb=wb,
        )


def column(name: str, value: Any, size: int, dtype: type) -> np.ndarray:
    """`value` as `size` values of `dtype`: one value repeated, or one per rollout."""
    try:
        # a copy: the kernels see one array type (writable, contiguous) whatever the caller passed
        array: np.ndarray = np.array(value, dtype=dtype)
    except (OverflowError, ValueError, TypeError):
        raise ConfigError(f"{name}: needs numbers that fit a {np.dtype(dtype).name}, got {value!r}") from None
    if array.ndim == 0:
        return np.full(size, array, dtype=dtype)
    if array.shape != (size,):
        raise ConfigError(f"{name}: needs one value or {size}, got shape {array.shape}")
    return array


def _checked(name: str, value: Any, size: int, valid: Any) -> np.ndarray:
    """A float `column`, finite and `valid` in every rollout."""
    array = column(name, value, size, float)
    if not np.all(np.isfinite(array)):
        raise ConfigError("batch: every number must be finite")
    ok = valid(array)
    if not ok.all():
        raise ConfigError(f"{name}: invalid value in rollout {int(np.argmin(ok))}")
    return array


def _step_counts(value: Any, B: int) -> np.ndarray:
    """N of each rollout's multi-step preview, a whole number 1 … MAX_PREVIEW_STEPS."""
    given = column("preview_steps", value, B, float)
    whole = np.isfinite(given) & (given == np.round(given))
    if not np.all(whole & (given >= 1) & (given <= MAX_PREVIEW_STEPS)):
        raise ConfigError(f"preview_steps: must be whole numbers 1 … {MAX_PREVIEW_STEPS}")
    return given.astype(np.int64)


def _directions(robot: Robot, direction: Any, B: int) -> np.ndarray:
    """Each rollout's unit direction u (B × m; a pose task's position part, its orientation held)."""
    m = robot.position_rows
    try:
        u = np.array(np.broadcast_to(np.asarray(direction, dtype=float), (B, m)), order="C")  # a copy
    except ValueError:
        raise ConfigError(
            f"direction: needs one {m}-vector or {B}, got shape {np.shape(direction)}"
        ) from None
    if u.shape != (B, m) or not np.all(np.isfinite(u)):
        raise ConfigError(f"direction: needs a finite {m}-vector per rollout")
    scale = np.abs(u).max(axis=1)
    if not np.all(scale > 0):
        raise ConfigError(f"direction: needs a non-zero {m}-vector per rollout")
    u /= scale[:, None]  # scaled first, so that neither 1e308 nor 1e-200 over- or underflows
    u /= np.linalg.norm(u, axis=1)[:, None]
    if robot.pose:  # x_d = (x0, r0) + s (u, 0)
        u = np.hstack((u, np.zeros((B, robot.m - m))))
    return u


def _sample_counts(L: Array, A: Array, ts: Array, hold: Array) -> np.ndarray:
    """N + 1 of each rollout, N = round(T_f / T_s) + round(hold / T_s), T_f = 2 √(L / A)."""
    with np.errstate(over="ignore", divide="ignore"):
        count = 2.0 * np.sqrt(L / A) / ts + hold / ts + 1
    too_long = ~(count <= MAX_SAMPLES)
    if too_long.any():
        i = int(np.argmax(too_long))
        raise ConfigError(f"ts: rollout {i} would have {count[i]:.3g} samples; the limit is {MAX_SAMPLES:,}")
    return np.round(2.0 * np.sqrt(L / A) / ts).astype(np.int64) + np.round(hold / ts).astype(np.int64) + 1


def _check_starts(robot: Robot, q0: Array) -> Array:
    """x0 = f(q0) of each rollout, refused where J(q0) loses rank."""
    x0, J = _start_kinematics(robot, q0)
    sigma = np.linalg.svd(J, compute_uv=False)
    singular = sigma[:, -1] <= RANK_TOLERANCE * sigma[:, 0]
    if singular.any():
        check_start(robot, q0[int(np.argmax(singular))])  # raises with the full message
    return x0


def run_batch(
    robot: Robot,
    q0: Array,
    direction: Array,
    length: Array | float,
    accel: Array | float,
    control: BatchControl | None = None,
    threads: int | None = None,
) -> dict[str, np.ndarray]:
    """Run B rollouts of line tasks on all cores (or `threads`) and return their metrics as columns.

    q0 is B × n (rad), direction B × m (normalised here; the position's m for a pose task, whose
    orientation is held at the start's); length and accel are one value for all rollouts or one
    per rollout, and so is each field of `control` (default `BatchControl()`: MBP, the seed's
    settings). Returns the SPEC metrics plus `samples`, preview_mean, _min and _max, and
    (bounded or PTR) `relaxed_steps`.
    """
    if control is not None and not isinstance(control, BatchControl):
        raise TypeError(
            f"run_batch: control must be a BatchControl (method, damping, preview, … are its fields), "
            f"got {type(control).__name__}"
        )
    control = control or BatchControl()
    arm = arm_record(robot)
    q0 = np.array(np.atleast_2d(np.asarray(q0, dtype=float)), order="C")  # writable and contiguous
    B, n = q0.shape
    if n != robot.n:
        raise ConfigError(f"q0: needs {robot.n} angles per rollout, got {n}")
    if not np.all(np.isfinite(q0)):
        raise ConfigError("batch: every number must be finite")
    u = _directions(robot, direction, B)
    L = _checked("length", length, B, lambda v: v > 0)
    A = _checked("accel", accel, B, lambda v: v > 0)
    p = control.windows(B)
    gains = control.gains(robot, B, p)
    ts = _checked("ts", control.ts, B, lambda v: v > 0)
    hold = _checked("hold", control.hold, B, lambda v: v >= 0)
    x0 = _check_starts(robot, q0)
    check_lines(robot, x0, u, L)
    samples = _sample_counts(L, A, ts, hold)
    table = np.zeros((B, 0, robot.m))
    lines = {"line": np.ones(B, dtype=bool), "x0": x0, "u": u, "L": L, "A": A, "Tf": 2.0 * np.sqrt(L / A)}
    tasks = TASK.columns(**lines, x=table, xd=table, xdd=table, ts=ts, samples=samples)
    window = window_record(control.window, p)
    limits = control.limits(robot, B)
    records = (tasks, gains, window, arm, limits)
    out = np.zeros((B, N_SCALAR_METRICS + n))
    previous = numba.get_num_threads()
    if threads is not None:
        available = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
        numba.set_num_threads(max(1, min(threads, available)))
    try:
        rollout.batch(q0, *records, rollout.empty_logs(n, robot.m), out, joint_token(robot))
    finally:
        numba.set_num_threads(previous)
    return metric_columns(out, n, control.bounded or isinstance(limits, PTRLimits))
