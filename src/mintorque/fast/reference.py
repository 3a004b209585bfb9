# Numba infers these kernels' types from their arguments; annotations would not be checked.
# mypy: disable-error-code="no-untyped-def"
"""The task as a rollout reads it, compiled: one record for every task, x_d(t_k) at the run's samples.

A line, x_d = x0 + s(t) u with s the bang-bang profile of length L and peak acceleration A, is
computed in the loop (`line` set, its tables empty); any other task is its table of x_d, ẋ_d, ẍ_d
at t_k = k T_s (rows long enough for the previews, zero past the table). Which one is a runtime
flag, not a type, so that one rollout serves both.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mintorque.compiled import kernel
from mintorque.fast.layout import Layout
from mintorque.tasks.line import bang_bang

#: the task of a run of `samples` samples of T_s = ts: a line (x0, u, L, A) or a table (x, xd, xdd
#: of K rows), its duration T_f and peak acceleration A (what the window policies read)
TASK = Layout(
    "Task",
    ("m", "K"),
    line=((), "bool_"),
    x0=("m",),
    u=("m",),
    L=(),
    A=(),
    x=("K", "m"),
    xd=("K", "m"),
    xdd=("K", "m"),
    Tf=(),
    ts=(),
    samples=((), "int64"),
)
Task = TASK.record


def line_task(x0: np.ndarray, u: np.ndarray, L: float, A: float, ts: float, samples: int) -> Any:
    """The record of the line x0 + s(t) u (its duration T_f = 2 √(L / A))."""
    m = len(x0)
    empty = np.zeros((0, m))
    Tf = 2.0 * np.sqrt(float(L) / float(A))
    return TASK.make(
        line=True, x0=x0, u=u, L=L, A=A, x=empty, xd=empty, xdd=empty, Tf=Tf, ts=ts, samples=samples
    )


def table_task(
    x: np.ndarray, xd: np.ndarray, xdd: np.ndarray, Tf: float, A: float, ts: float, samples: int
) -> Any:
    """The record of a sampled task: x_d, ẋ_d, ẍ_d at t_k = k T_s (rows k)."""
    zero = np.zeros(x.shape[1])
    return TASK.make(
        line=False, x0=zero, u=zero, L=0.0, A=A, x=x, xd=xd, xdd=xdd, Tf=Tf, ts=ts, samples=samples
    )


@kernel(inline="always")
def reference_at(task, k, x, xd, xdd):
    """x = x_d, xd = ẋ_d and xdd = ẍ_d at t_k = k T_s (past a table's end: its last point, at rest)."""
    if task.line:
        s, sd, sdd = bang_bang(k * task.ts, task.L, task.A)
        for i in range(x.shape[0]):
            x[i] = task.x0[i] + s * task.u[i]
            xd[i] = sd * task.u[i]
            xdd[i] = sdd * task.u[i]
        return
    last = task.x.shape[0] - 1
    row = min(k, last)
    for i in range(x.shape[0]):
        x[i] = task.x[row, i]
        xd[i] = task.xd[row, i] if k <= last else 0.0
        xdd[i] = task.xdd[row, i] if k <= last else 0.0


@kernel(inline="always")
def task_reference(task, k, T, pk, ws):
    """Fill the workspace's x_d, ẋ_d, ẍ_d at t_k = k T_s (`reference_at`) and row j − 1 of
    xdd_prev with ẍ_d at t_k + j T (= t_{k + j pk}), j = 1 … its rows."""
    xdd_prev = ws.xdd_prev
    reference_at(task, k, ws.xr, ws.xdr, ws.xddr)
    if task.line:
        t = k * task.ts
        for j in range(xdd_prev.shape[0]):
            sdd_prev = bang_bang(t + (j + 1) * T, task.L, task.A)[2]
            for i in range(xdd_prev.shape[1]):
                xdd_prev[j, i] = sdd_prev * task.u[i]
        return
    last = task.x.shape[0] - 1
    for j in range(xdd_prev.shape[0]):
        ahead = k + (j + 1) * pk
        for i in range(xdd_prev.shape[1]):
            xdd_prev[j, i] = task.xdd[ahead, i] if ahead <= last else 0.0
