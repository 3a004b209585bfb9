# Numba infers these kernels' types from their arguments; annotations would not be checked.
# mypy: disable-error-code="no-untyped-def"
"""What a rollout keeps of its arm's limits, chosen by the type of its limits record.

- `Limits` (`mintorque.robots.limits`): measured only; the step is the scheme's own closed form.
- `Bounds` (`mintorque.fast.bounds`): the same arrays, kept each step by the bounded step.
- `PTRLimits` (`mintorque.fast.ptr`): the torque limits kept by PTR's step, which replaces the
  scheme's answer (MTNB's, its first guess) by the torque that makes the next one least.

These are the one kind of a rollout that is a type and not a runtime choice: the QP solver is the
largest compiled code of the package (half the compile time of a bounded rollout), and a rollout
that keeps nothing never compiles it.
"""

from __future__ import annotations

import numpy as np
from numba.extending import overload

from mintorque.fast.bounds import CLOSED_FORM, Bounds, bound_workspace, bounded_step
from mintorque.fast.ptr import PTRLimits, ptr_step, ptr_workspace
from mintorque.fast.step import task_size
from mintorque.robots.limits import Limits


def bounds_record(limits: Limits, keep: bool) -> Limits | Bounds:
    """The kernels' record of a robot's limits: kept each step (`Bounds`) or only measured."""
    arrays = (np.array(a, dtype=float, order="C") for a in limits)
    return Bounds(*arrays) if keep else Limits(*arrays)


def ptr_record(limits: Limits, wb: np.ndarray, kv: float) -> PTRLimits:
    """The kernels' record of PTR's limits: the robot's, the torque-range weights wb and K_V."""
    lower, upper, velocity, torque, braking = (np.array(a, dtype=float, order="C") for a in limits)
    return PTRLimits(lower, upper, velocity, torque, braking, np.array(wb, dtype=float, order="C"), float(kv))


def limits_workspace(limits, arm, n, N):
    """The workspace of the step that keeps the limits (`bound_workspace`, `ptr_workspace`);
    nothing (0) for `Limits`."""
    raise NotImplementedError("compiled only")


def limits_step(limits, q, qd, ws, lw, size, task, k, arm, ntok):
    """The stage of the step at sample k of `task` (ws holding the scheme's answer, size = (nz, mz)
    of its problem): `CLOSED_FORM` for `Limits` (nothing kept), `bounded_step`'s for `Bounds` and
    `ptr_step`'s for `PTRLimits` (q̈ and τ replaced by their answer)."""
    raise NotImplementedError("compiled only")


def _kind(limits):
    return getattr(limits, "instance_class", None)


@overload(limits_workspace, inline="always")
def _limits_workspace(limits, arm, n, N):
    kind = _kind(limits)
    if kind is Limits:
        return lambda limits, arm, n, N: 0
    if kind is Bounds:
        return lambda limits, arm, n, N: bound_workspace(n, task_size(arm), N)
    if kind is PTRLimits:
        return lambda limits, arm, n, N: ptr_workspace(n, task_size(arm))
    return None


@overload(limits_step, inline="always")
def _limits_step(limits, q, qd, ws, lw, size, task, k, arm, ntok):
    kind = _kind(limits)
    if kind is Limits:
        return lambda limits, q, qd, ws, lw, size, task, k, arm, ntok: CLOSED_FORM
    if kind is Bounds:
        return lambda limits, q, qd, ws, lw, size, task, k, arm, ntok: bounded_step(
            limits, q, qd, task.ts, ws, lw, size[0], size[1], ntok
        )
    if kind is PTRLimits:
        return lambda limits, q, qd, ws, lw, size, task, k, arm, ntok: ptr_step(
            limits, q, qd, task.ts, ws, lw, task, k, arm, ntok
        )
    return None
