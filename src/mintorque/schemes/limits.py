# Numba infers these kernels' types from their arguments; annotations would not be checked.
# mypy: disable-error-code="no-untyped-def"
"""The joint accelerations a step may choose so that the next samples can stay within the limits.

With the schemes' integration over one sample T (= T_s),

    q_{k+1} = q_k + T q̇_k + ½ T² q̈_k,     q̇_{k+1} = q̇_k + T q̈_k,

each joint's q̈_k is bounded, following A. Del Prete, "Joint position and velocity bounds in
discrete-time acceleration/torque control of robot manipulators", IEEE RA-L 3(1):281–288, 2018:

    velocity     (−q̇max − q̇_k) / T ≤ q̈_k ≤ (q̇max − q̇_k) / T
    position     2 (q_lo − q_k − T q̇_k) / T² ≤ q̈_k ≤ 2 (q_hi − q_k − T q̇_k) / T²
    viability    the joint can still stop before q_hi braking at a from the next sample,
                 q̇_{k+1}² ≤ 2 a (q_hi − q_{k+1}) whenever q̇_{k+1} ≥ 0, i.e.
                 q̈_k ≤ (−2 q̇_k − a T + √(a² T² − 4 a T q̇_k + 8 a (q_hi − q_k))) / (2 T),
                 and the mirror image for q_lo:
                 q̈_k ≥ (−2 q̇_k + a T − √(a² T² + 4 a T q̇_k + 8 a (q_k − q_lo))) / (2 T).

A state is viable when it is within its limits and q̇² ≤ 2 a d toward the nearer limit it moves
to (d its distance); then q̈_k = ∓a (braking) meets the viability bound, whose square root is real.
Beyond that (the root is not real) the bound is −a (or +a): brake as hard as the arm counts on.
Without a braking deceleration (a = inf) the viability bound is the position bound.
"""

from __future__ import annotations

import math

from mintorque.compiled import kernel


@kernel(fastmath=False, inline="always")
def viable_bound(qd, d, a, T):
    """The viability bound on q̈_k toward an upper limit d = q_hi − q_k away, braking at a:
    (−B + √disc) / (2T), B = 2 q̇_k + a T, disc = a² T² − 4 a T q̇_k + 8 a d; −a where disc < 0.

    Written without cancellation: where B > 0 as (disc − B²) / (√disc + B) with
    disc − B² = 8 a (d − T q̇_k) − 4 q̇_k², and for a T ≥ 1 with a divided out of every term, so
    that a braking deceleration of 1e100 gives the position bound 2 (d − T q̇_k) / T² it tends to,
    not round-off (or an overflow) of a T − a T."""
    if a * T >= 1.0:  # every term over a: disc / a² = T² − 4 T q̇ / a + 8 d / a, B / a = u
        u = T + 2.0 * qd / a
        disc = T * T - 4.0 * T * qd / a + 8.0 * d / a
        if not disc >= 0.0:
            return -a
        root = math.sqrt(disc)
        if u > 0.0:
            return (8.0 * (d - T * qd) - 4.0 * qd * qd / a) / (root + u) / (2.0 * T)
        return a * (root - u) / (2.0 * T)
    B = 2.0 * qd + a * T
    disc = a * a * T * T - 4.0 * a * T * qd + 8.0 * a * d
    if not disc >= 0.0:
        return -a
    root = math.sqrt(disc)
    if B > 0.0:
        return (8.0 * a * (d - T * qd) - 4.0 * qd * qd) / (root + B) / (2.0 * T)
    return (root - B) / (2.0 * T)


@kernel(fastmath=False, inline="always")
def acceleration_bounds(q, qd, ts, lower, upper, velocity, braking, lo, hi):
    """lo ≤ q̈_k ≤ hi per joint from the velocity, position and viability bounds above (±inf where
    a joint has none of them); lo > hi only where the state is not viable. The bound toward q_lo
    is the mirror image of the one toward q_hi (`viable_bound` of −q̇_k and q_k − q_lo)."""
    T = ts
    for i in range(q.shape[0]):
        v, a = velocity[i], braking[i]
        low, high = -math.inf, math.inf
        if math.isfinite(v):
            low = (-v - qd[i]) / T
            high = (v - qd[i]) / T
        q_next = q[i] + T * qd[i]  # the position after one sample at q̈ = 0
        if math.isfinite(upper[i]):
            high = min(high, 2.0 * (upper[i] - q_next) / (T * T))
            if math.isfinite(a):
                high = min(high, viable_bound(qd[i], upper[i] - q[i], a, T))
        if math.isfinite(lower[i]):
            low = max(low, 2.0 * (lower[i] - q_next) / (T * T))
            if math.isfinite(a):
                low = max(low, -viable_bound(-qd[i], q[i] - lower[i], a, T))
        lo[i], hi[i] = low, high
