# Numba infers these kernels' types from their arguments; annotations would not be checked.
# mypy: disable-error-code="no-untyped-def"
"""The preview window p_k of a rollout, compiled: fixed, chosen by a policy network, or by look-ahead.

A fixed window is a record of its own (`Fixed`), so that a rollout with one never compiles the
policies (their network, their features and the look-ahead's rollouts took 9 of the 32 s of the
3R's first rollout on an empty cache when they were compiled into every rollout); a window that
changes is one record for both kinds (`Window`, `kind` a runtime choice), whose policy or
look-ahead runs only at the samples k = 0, every, 2 every, … (p_k held between).
"""

from __future__ import annotations

import math
from collections import namedtuple
from typing import Any

import numpy as np
from numba.extending import overload

from mintorque.compiled import kernel
from mintorque.fast.layout import Layout
from mintorque.fast.linalg import back_substitute, cholesky, forward_substitute
from mintorque.fast.reference import task_reference
from mintorque.fast.step import control_step, make_workspace, objective_torque, terms
from mintorque.schemes.window import NULL_DAMPING, network_window
from mintorque.simulation.loop import DIVERGENCE_SPEED

#: the kinds of a window that changes
POLICY, LOOKAHEAD = 1, 2
#: a fixed window p (one value per rollout in a batch)
Fixed = namedtuple("Fixed", ["p"])

#: a window that changes: its kind; p, its value at rest (one per rollout in a batch); a policy's network
#: (`params`, `dims`, `choices` of a choice head or empty, p_min, p_max; `hidden` its scratch of
#: 2 max(dims) floats, `mintorque.schemes.window`) or a look-ahead's candidates (`choices`) and
#: `horizon` (samples, 0: to the end of the run); chosen every `every` samples
WINDOW = Layout(
    "Window",
    ("P", "D", "C", "W"),
    kind=((), "int64"),
    p=((), "int64"),
    params=("P",),
    dims=(("D",), "int64"),
    choices=(("C",), "int64"),
    p_min=((), "int64"),
    p_max=((), "int64"),
    every=((), "int64"),
    horizon=((), "int64"),
    hidden=("W",),
)
Window: Any = WINDOW.record


def window_row(window, i):
    """The window of rollout i of a batch, whose `p` holds one value per rollout (a `Window` with a
    scratch of its own)."""
    raise NotImplementedError("compiled only")


def choose_window(window, k, p, q, qd, task, gains, arm, ws, ntok):
    """p_k: a `Fixed` window's p, or at k = 0, every, 2 every, … the `Window`'s policy choice
    (`window_policy`) or look-ahead choice (`lookahead_window`); p (the previous p_k) between."""
    raise NotImplementedError("compiled only")


@overload(window_row, inline="always")
def _window_row(window, i):
    kind = getattr(window, "instance_class", None)
    if kind is Fixed:
        return lambda window, i: Fixed(window.p[i])
    if kind is WINDOW.record:
        return lambda window, i: Window(
            window.kind,
            window.p[i],
            window.params,
            window.dims,
            window.choices,
            window.p_min,
            window.p_max,
            window.every,
            window.horizon,
            np.empty_like(window.hidden),
        )
    return None


@overload(choose_window, inline="always")
def _choose_window(window, k, p, q, qd, task, gains, arm, ws, ntok):
    kind = getattr(window, "instance_class", None)
    if kind is Fixed:
        return lambda window, k, p, q, qd, task, gains, arm, ws, ntok: window.p
    if kind is WINDOW.record:
        return _changing
    return None


def _changing(window, k, p, q, qd, task, gains, arm, ws, ntok):
    if k % window.every != 0:
        return p
    if window.kind == POLICY:
        return window_policy(window, q, qd, k * task.ts, task, arm, ws, ntok)
    return lookahead_window(window, k, p, q, qd, task, gains, arm, ntok)


@kernel(internal=True)
def window_policy(window, q, qd, t, task, arm, ws, ntok):
    """p_k = `network_window`(φ_k), φ_k as in `mintorque.schemes.window`, at t_k = t:

    φ_k = (1, ‖q̇‖ T̄, ‖M(q + q̇ T̄) − M(q)‖_F / ‖M(q)‖_F, min(T_f − t, T̄)⁺ / T̄, A,
           ‖q̇ − Jᵀ (J Jᵀ + λ² I)⁻¹ J q̇‖ T̄, min(t / T_f, 1)),  T̄ = p_max T_s;

    uses the terms (`now`, `ahead`) and the Gram factors (G, LG) of the workspace as scratch (the
    control step refills them).
    """
    M, J, Mp = ws.now.M, ws.now.J, ws.ahead.M
    scratch, q_plus, G, LG = ws.scratch, ws.q_plus, ws.G, ws.LG
    Tf, accel = task.Tf, task.A
    n = len(ntok)
    m = J.shape[0]
    T = window.p_max * task.ts
    speed2 = 0.0
    for i in range(n):
        q_plus[i] = q[i] + qd[i] * T
        speed2 += qd[i] * qd[i]
    terms(q, qd, arm, ws.now, scratch, ntok)
    terms(q_plus, qd, arm, ws.ahead, scratch, ntok)
    num, den = 0.0, 0.0
    for a in range(n):
        for c in range(n):
            dm = Mp[a, c] - M[a, c]
            num += dm * dm
            den += M[a, c] * M[a, c]
    # the self-motion: G[:, :m] = J Jᵀ + λ² I, G[:, m] = J q̇ ← (J Jᵀ + λ² I)⁻¹ J q̇
    for a in range(m):
        s = 0.0
        for i in range(n):
            s += J[a, i] * qd[i]
        G[a, m] = s
        for c in range(a + 1):
            s = NULL_DAMPING if a == c else 0.0
            for i in range(n):
                s += J[a, i] * J[c, i]
            G[a, c] = s
            G[c, a] = s
    null2 = 0.0
    if cholesky(G, LG, m):
        forward_substitute(LG, m, G, m, m + 1)
        back_substitute(LG, m, G, m, m + 1)
        for i in range(n):
            v = qd[i]
            for a in range(m):
                v -= J[a, i] * G[a, m]
            null2 += v * v
    else:
        null2 = math.inf
    phi = ws.phi
    phi[0], phi[1], phi[2] = 1.0, math.sqrt(speed2) * T, math.sqrt(num / den)
    phi[3], phi[4] = min(max(Tf - t, 0.0), T) / T, accel
    phi[5] = math.sqrt(null2) * T
    phi[6] = min(max(t, 0.0) / Tf, 1.0) if Tf > 0.0 else 1.0
    return network_window(
        window.params, window.dims, window.choices, phi, window.hidden, window.p_min, window.p_max
    )


@kernel
def policy_loop(window, Q, QD, T, task, arm, ntok):
    """Σ p_k of `window_policy` at the states (Q[i], QD[i]) at t = T[i], each evaluated in turn:
    what the benchmark times to measure one evaluation of a policy (features and network)."""
    ws = make_workspace(arm, Q.shape[1], 1)
    total = 0
    for i in range(Q.shape[0]):
        total += window_policy(window, Q[i], QD[i], T[i], task, arm, ws, ntok)
    return total


@kernel(internal=True)
def lookahead_window(window, k, p, q, qd, task, gains, arm, ntok):
    """p_k by look-ahead: from (q_k, q̇_k), the closed loop on the model run on with each candidate
    fixed window c (the current p first, then `choices`) for the samples k … k + horizon − 1
    (to the end of the run when horizon = 0); returns the c of least Σ ‖τ_j − γ g_j‖²_W T_s, the
    scheme's own measure (W = M⁻ʷ or W_B, γ = 1 when gravity is compensated, else 0), a diverged or
    failed candidate costing inf (p if every candidate failed)."""
    n = q.shape[0]
    ts, samples = task.ts, task.samples
    ws = make_workspace(arm, n, gains.steps)
    q2, qd2, qdd = np.empty(n), np.empty(n), ws.qdd
    end = samples if window.horizon <= 0 else min(samples, k + window.horizon)
    best, pick = math.inf, p
    for ci in range(-1, window.choices.shape[0]):
        c = p if ci < 0 else window.choices[ci]
        if ci >= 0 and c == p:
            continue
        for i in range(n):
            q2[i], qd2[i] = q[i], qd[i]
        cost = 0.0
        for j in range(k, end):
            speed2 = 0.0
            for i in range(n):
                speed2 += qd2[i] * qd2[i]
            if not speed2 <= DIVERGENCE_SPEED * DIVERGENCE_SPEED:  # nan included
                cost = math.inf
                break
            task_reference(task, j, c * ts, c, ws)
            if not control_step(q2, qd2, c * ts, gains, arm, ws, ntok):
                cost = math.inf
                break
            cost += objective_torque(gains, ws, ntok) * ts
            for i in range(n):
                q2[i] += qd2[i] * ts + 0.5 * qdd[i] * ts * ts
                qd2[i] += qdd[i] * ts
            if not cost < best:  # no better than the best so far: stop early
                break
        if cost < best:
            best, pick = cost, c
    return pick
