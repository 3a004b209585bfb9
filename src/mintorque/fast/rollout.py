# Numba infers these kernels' types from their arguments; annotations would not be checked.
# mypy: disable-error-code="no-untyped-def"
"""Whole rollouts, compiled: the closed loop of a scheme on the ideal plant, and batches of them.

One rollout per arm kind and joint count: the task (a line or a table), the window (fixed, a
policy, a look-ahead) and the limits (kept or measured) are records of one type each, whose kind
is read at run time. Compiled functions are cached on disk (`mintorque.compiled`).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import prange

from mintorque.compiled import kernel
from mintorque.fast.bounds import FAILED, RELAXED
from mintorque.fast.kept import limits_step, limits_workspace
from mintorque.fast.reference import TASK, task_reference
from mintorque.fast.step import GAINS, control_step, evaluate_terms, make_workspace, position_size, task_size
from mintorque.fast.windows import choose_window, window_row
from mintorque.metrics import METRIC_NAMES
from mintorque.simulation.loop import DIVERGENCE_SPEED

#: what a rollout records at each sample (no rows when it records nothing); for a pose task x and
#: xd hold (p, r) and `orient` the orientation error ‖log(R_d Rᵀ)‖
Logs = namedtuple("Logs", ["t", "q", "qd", "qdd", "tau", "x", "xd", "stage", "orient"])

#: the columns of a rollout's metrics row, before the n per-joint peaks: the metrics of
#: `mintorque.metrics`, in its order, then what the loop counts
COLUMNS = (*METRIC_NAMES, "diverged", "samples", "preview_sum", "preview_min", "preview_max", "relaxed_steps")
PEAK_TAU = COLUMNS.index("peak_torque_norm")
SUM_TAU2 = COLUMNS.index("torque_norm_sq_integral")
SUM_TAU = COLUMNS.index("impulse")
WORK = COLUMNS.index("work")
PEAK_SPEED = COLUMNS.index("peak_joint_speed")
FINAL_SPEED = COLUMNS.index("final_joint_speed")
PEAK_ERR = COLUMNS.index("peak_tracking_error")
ORIENT_ERR = COLUMNS.index("peak_orientation_error")
SPEED_RATIO = COLUMNS.index("peak_speed_ratio")
TORQUE_RATIO = COLUMNS.index("peak_torque_ratio")
MARGIN = COLUMNS.index("min_position_margin")
RELAXED_STEPS = COLUMNS.index("relaxed_steps")
DIVERGED = COLUMNS.index("diverged")
SAMPLES = COLUMNS.index("samples")
PREVIEW_SUM = COLUMNS.index("preview_sum")
PREVIEW_MIN = COLUMNS.index("preview_min")
PREVIEW_MAX = COLUMNS.index("preview_max")
N_SCALAR_METRICS = len(COLUMNS)

# the kernels written from the layouts (a kernel reads module globals, not attributes)
task_row, gains_row = TASK.row, GAINS.row


def empty_logs(n: int, m: int) -> Logs:
    """Logs of no rows: a rollout that records nothing."""
    e1, en, em = np.empty(0), np.empty((0, n)), np.empty((0, m))
    return Logs(
        e1, en, en.copy(), en.copy(), en.copy(), em, em.copy(), np.empty(0, dtype=np.int64), e1.copy()
    )


@kernel(inline="always")
def _start(metrics, limits, ntok):
    """Zero the metrics row (its running minima at inf); whether the arm has a velocity, a torque
    and a position limit."""
    for c in range(metrics.shape[0]):
        metrics[c] = 0.0
    metrics[PREVIEW_MIN] = math.inf
    metrics[MARGIN] = math.inf
    has_speed, has_torque, has_range = False, False, False
    for i in range(len(ntok)):
        has_speed |= math.isfinite(limits.velocity[i])
        has_torque |= math.isfinite(limits.torque[i])
        has_range |= math.isfinite(limits.lower[i]) or math.isfinite(limits.upper[i])
    return has_speed, has_torque, has_range


@kernel(inline="always")
def _speed(q, qd, ntok):
    """‖q̇‖, or nan when q or q̇ is not finite (a diverged run)."""
    speed2 = 0.0
    finite = True
    for i in range(len(ntok)):
        speed2 += qd[i] * qd[i]
        if not (math.isfinite(q[i]) and math.isfinite(qd[i])):
            finite = False
    return math.sqrt(speed2) if finite else math.nan


@kernel(inline="always")
def _finite(qdd, tau, ntok):
    """Whether the step's answer is finite."""
    for i in range(len(ntok)):  # noqa: SIM110 (a loop the compiler unrolls, not a generator)
        if not (math.isfinite(qdd[i]) and math.isfinite(tau[i])):
            return False
    return True


@kernel(inline="always")
def _accumulate(metrics, q, qd, speed, stage, pw, limits, ws, ts, npos):
    """Add a sample's state (q, q̇, ‖q̇‖), its step's answer (τ, x, the task error), the stage that
    gave it and its window pw to the metrics row; returns the orientation error (0 but for a pose)."""
    tau, x, xr = ws.tau, ws.now.x, ws.xr
    n, m = tau.shape[0], xr.shape[0]
    tau2 = 0.0
    work = 0.0
    for i in range(n):
        tau2 += tau[i] * tau[i]
        work += abs(tau[i] * qd[i])
        if abs(tau[i]) > metrics[N_SCALAR_METRICS + i]:
            metrics[N_SCALAR_METRICS + i] = abs(tau[i])
        # the limit metrics; an undefined limit (inf) gives a ratio 0 and a margin inf
        metrics[SPEED_RATIO] = max(metrics[SPEED_RATIO], abs(qd[i]) / limits.velocity[i])
        metrics[TORQUE_RATIO] = max(metrics[TORQUE_RATIO], abs(tau[i]) / limits.torque[i])
        margin = min(q[i] - limits.lower[i], limits.upper[i] - q[i])
        metrics[MARGIN] = min(metrics[MARGIN], margin)
    if stage >= RELAXED:
        metrics[RELAXED_STEPS] += 1
    tau_norm = math.sqrt(tau2)
    err2 = 0.0
    for i in range(npos):
        err2 += (xr[i] - x[i]) ** 2
    err = math.sqrt(err2)
    orient2 = 0.0
    for i in range(npos, m):  # a pose task's orientation error, from the control step
        orient2 += ws.err[i] * ws.err[i]
    orient = math.sqrt(orient2)
    metrics[ORIENT_ERR] = max(metrics[ORIENT_ERR], orient)
    metrics[PEAK_TAU] = max(metrics[PEAK_TAU], tau_norm)
    metrics[SUM_TAU2] += tau2 * ts
    metrics[SUM_TAU] += tau_norm * ts
    metrics[WORK] += work * ts
    metrics[PEAK_SPEED] = max(metrics[PEAK_SPEED], speed)
    metrics[FINAL_SPEED] = speed
    metrics[PEAK_ERR] = max(metrics[PEAK_ERR], err)
    metrics[PREVIEW_SUM] += pw
    metrics[PREVIEW_MIN] = min(metrics[PREVIEW_MIN], pw)
    metrics[PREVIEW_MAX] = max(metrics[PREVIEW_MAX], pw)
    return orient


@kernel(inline="always")
def _record(logs, k, t, q, qd, ws, stage, orient, npos):
    """Write sample k (at t) into the logs."""
    logs.t[k] = t
    for i in range(q.shape[0]):
        logs.q[k, i] = q[i]
        logs.qd[k, i] = qd[i]
        logs.qdd[k, i] = ws.qdd[i]
        logs.tau[k, i] = ws.tau[i]
    for i in range(ws.xr.shape[0]):
        logs.x[k, i] = ws.now.x[i]
        logs.xd[k, i] = ws.xr[i]
    logs.stage[k] = stage
    if npos < ws.xr.shape[0]:
        logs.orient[k] = orient


@kernel(inline="always")
def _finish(metrics, kept, diverged, limited, npos, m):
    """The counts, and nan for the limit metrics of a kind of limit the arm has not (or of no sample)."""
    has_speed, has_torque, has_range = limited
    metrics[DIVERGED] = 1.0 if diverged else 0.0
    metrics[SAMPLES] = kept
    nan = math.nan
    if kept == 0 or not has_speed:
        metrics[SPEED_RATIO] = nan
    if kept == 0 or not has_torque:
        metrics[TORQUE_RATIO] = nan
    if kept == 0 or not has_range:
        metrics[MARGIN] = nan
    if kept == 0 or npos == m:  # a position task has no orientation error
        metrics[ORIENT_ERR] = nan


@kernel
def rollout(q0, task, gains, window, arm, limits, logs, metrics, ntok):
    """The closed loop of a scheme (`Gains`, `Window`) on an arm record from rest at q0 along a
    `Task` (for a pose task x_d = (p_d, r_d)), for its samples of T_s, with the arm's limits
    kept (`Bounds`, or PTR's `PTRLimits`) or measured (`Limits`): `mintorque.fast.kept`.

    Fills `metrics` (see the column constants) and, when `logs` has rows, the `Logs` (`stage`: the
    stage of each step, `mintorque.fast.bounds`). Returns the number of samples kept (fewer than
    the task's when the run diverged). The window p_k is the window's (`choose_window`); q, q̇ are
    integrated exactly over each sample at constant q̈_k.
    """
    preview = gains.preview
    n = len(ntok)
    N = gains.steps if preview else 0
    ts = task.ts
    ws = make_workspace(arm, n, N)
    m = task_size(arm)
    nz, mz = (N + 1) * n, (N + 1) * m
    npos = position_size(arm)
    lw = limits_workspace(limits, arm, n, N)
    limited = _start(metrics, limits, ntok)
    q = q0.copy()
    qd = np.zeros(n)
    qdd = ws.qdd
    record = logs.t.shape[0] > 0
    pk = window.p
    kept = 0
    diverged = False
    for k in range(task.samples):
        speed = _speed(q, qd, ntok)
        if not speed <= DIVERGENCE_SPEED:
            diverged = True
            break
        if preview:
            pk = choose_window(window, k, pk, q, qd, task, gains, arm, ws, ntok)
        T = pk * ts if preview else 0.0
        task_reference(task, k, T, pk if preview else 0, ws)
        stage = FAILED
        if control_step(q, qd, T, gains, arm, ws, ntok):
            stage = limits_step(limits, q, qd, ws, lw, (nz, mz), task, k, arm, ntok)
        if stage == FAILED or not _finite(ws.qdd, ws.tau, ntok):
            diverged = True
            break
        orient = _accumulate(metrics, q, qd, speed, stage, pk if preview else 0, limits, ws, ts, npos)
        if record:
            _record(logs, k, k * ts, q, qd, ws, stage, orient, npos)
        for i in range(n):
            q[i] += qd[i] * ts + 0.5 * qdd[i] * ts * ts
            qd[i] += qdd[i] * ts
        kept = k + 1
    _finish(metrics, kept, diverged, limited, npos, m)
    return kept


@kernel
def start_kinematics(Q0, arm, X, JJ, ntok):
    """X[b] = f(Q0[b]) and JJ[b] = J(Q0[b]) for the B start configurations of a batch."""
    B, n = Q0.shape
    ws = make_workspace(arm, n, 0)
    still = np.zeros(n)
    for bi in range(B):
        evaluate_terms(Q0[bi], still, arm, ws, ntok)
        X[bi] = ws.now.x
        JJ[bi] = ws.now.J


@kernel(parallel=True)
def batch(Q0, tasks, gains, window, arm, limits, logs, out, ntok):
    """Rollouts b = 0 … B−1 in parallel, one row of `out` (metrics) each; `logs` has no rows.

    `tasks` and `gains` hold one value per rollout in each field (columns of B, `Layout.columns`);
    one window for all rollouts whose `p` holds one value per rollout (each rollout with its own
    scratch); one `Bounds` record for all.
    """
    for bi in prange(Q0.shape[0]):
        task = task_row(tasks, bi)
        g = gains_row(gains, bi)
        rollout(Q0[bi], task, g, window_row(window, bi), arm, limits, logs, out[bi], ntok)
