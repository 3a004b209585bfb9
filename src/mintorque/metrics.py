"""Metrics of a run, over its samples k, in SI units.

peak_torque_norm          max_k ‖τ_k‖
torque_norm_sq_integral   Σ_k ‖τ_k‖² T_s
impulse                   Σ_k ‖τ_k‖ T_s
work                      Σ_k Σ_i |τ_k,i q̇_k,i| T_s   (absolute work, nothing regenerated)
peak_joint_speed          max_k ‖q̇_k‖
final_joint_speed         ‖q̇‖ at the last sample
peak_tracking_error       max_k ‖x_d(t_k) − f(q_k)‖   (the position's rows: m for a pose task too)
peak_orientation_error    max_k ‖log(R_dᵀ R_k)‖   (rad; a pose task only, NaN for a position task)
peak_speed_ratio          max_k,i |q̇_k,i| / q̇max_i       (over the joints with a velocity limit)
peak_torque_ratio         max_k,i |τ_k,i| / τmax_i        (over the joints with a torque limit)
min_position_margin       min_k,i min(q_k,i − q_lo,i, q_hi,i − q_k,i)   (rad; negative when violated)
peak_torque_j<i>          max_k |τ_k,i|
diverged                  the run stopped on a non-finite or too fast state
"""

from __future__ import annotations

import numpy as np

from mintorque.robots.base import Array
from mintorque.robots.limits import Limits

METRIC_NAMES = (
    "peak_torque_norm",
    "torque_norm_sq_integral",
    "impulse",
    "work",
    "peak_joint_speed",
    "final_joint_speed",
    "peak_tracking_error",
    "peak_orientation_error",
    "peak_speed_ratio",
    "peak_torque_ratio",
    "min_position_margin",
)
#: the metrics of the joint limits (`limit_metrics`)
JOINT_LIMIT_METRICS = METRIC_NAMES[-3:]
#: the metrics that are NaN (an empty cell) for a run without such a quantity: a joint limit's
#: for an arm without that limit, the orientation error for a position task
LIMIT_METRICS = ("peak_orientation_error", *JOINT_LIMIT_METRICS)


#: what each column is called in tables and on axes, and its unit
LABELS: dict[str, tuple[str, str]] = {
    "peak_torque_norm": ("peak ‖τ‖", "N·m"),
    "torque_norm_sq_integral": ("Σ‖τ‖² Ts", "N²m²s"),
    "impulse": ("impulse", "N·m·s"),
    "work": ("work", "J"),
    "peak_joint_speed": ("peak ‖q̇‖", "rad/s"),
    "final_joint_speed": ("final ‖q̇‖", "rad/s"),
    "peak_tracking_error": ("track err", "m"),
    "peak_orientation_error": ("orient err", "rad"),
    "peak_speed_ratio": ("peak |q̇|/q̇max", ""),
    "peak_torque_ratio": ("peak |τ|/τmax", ""),
    "min_position_margin": ("min margin to q limits", "rad"),
    "samples": ("samples run", ""),
    "peak_deviation_from_ideal": ("peak deviation from the ideal plant", "m"),
    "relaxed_steps": ("steps with the task relaxed", ""),
    "cost_ratio": ("cost / optimum", ""),
}


def metric_label(name: str, unit: str | None = None) -> str:
    """'label [unit]' of a column (its own unit, or `unit` if given); the name itself if unknown."""
    if name not in LABELS:
        return name
    label, own = LABELS[name]
    shown = own if unit is None else unit
    return f"{label} [{shown}]" if shown else label


def compute_metrics(
    tau: Array,
    qd: Array,
    x: Array,
    x_d: Array,
    ts: float,
    diverged: bool,
    q: Array | None = None,
    limits: Limits | None = None,
    orientation: Array | None = None,
) -> dict[str, float | bool]:
    """The metrics of the table above from the sampled τ, q̇, x and x_d (K × ·, the positions), q
    with the arm's `limits` for the limit metrics (NaN without), and for a pose task the
    `orientation` error ‖log(R_dᵀ R_k)‖ of each sample (K; None: a position task, NaN)."""
    n = tau.shape[1]
    if len(tau) == 0:
        out: dict[str, float | bool] = {name: float("nan") for name in METRIC_NAMES}
        out.update({f"peak_torque_j{i + 1}": float("nan") for i in range(n)})
        out["diverged"] = True
        return out
    tau_norm = np.linalg.norm(tau, axis=1)
    speed = np.linalg.norm(qd, axis=1)
    out = {
        "peak_torque_norm": float(tau_norm.max()),
        "torque_norm_sq_integral": float(np.sum(tau_norm**2) * ts),
        "impulse": float(np.sum(tau_norm) * ts),
        "work": float(np.sum(np.abs(tau * qd)) * ts),
        "peak_joint_speed": float(speed.max()),
        "final_joint_speed": float(speed[-1]),
        "peak_tracking_error": float(np.linalg.norm(x_d - x, axis=1).max()),
        "peak_orientation_error": float("nan") if orientation is None else float(np.max(orientation)),
        **limit_metrics(q, qd, tau, limits),
    }
    out.update({f"peak_torque_j{i + 1}": float(np.abs(tau[:, i]).max()) for i in range(n)})
    out["diverged"] = bool(diverged)
    return out


def limit_metrics(q: Array | None, qd: Array, tau: Array, limits: Limits | None) -> dict[str, float]:
    """peak_speed_ratio, peak_torque_ratio and min_position_margin over the joints that have the
    limit; NaN where no joint has it (or no q or limits are given)."""
    out = dict.fromkeys(JOINT_LIMIT_METRICS, float("nan"))
    if limits is None or q is None:
        return out
    for name, values, limit in (
        ("peak_speed_ratio", qd, limits.velocity),
        ("peak_torque_ratio", tau, limits.torque),
    ):
        has = np.isfinite(limit)
        if has.any():
            out[name] = float((np.abs(values[:, has]) / limit[has]).max())
    margin = np.minimum(q - limits.lower, limits.upper - q)
    has = np.isfinite(limits.lower) | np.isfinite(limits.upper)
    if has.any():
        out["min_position_margin"] = float(margin[:, has].min())
    return out
