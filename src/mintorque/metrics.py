"""Metrics of a run, over its samples k, in SI units.

peak_torque_norm          max_k ‖τ_k‖
torque_norm_sq_integral   Σ_k ‖τ_k‖² T_s
impulse                   Σ_k ‖τ_k‖ T_s
work                      Σ_k Σ_i |τ_k,i q̇_k,i| T_s   (absolute work, nothing regenerated)
peak_joint_speed          max_k ‖q̇_k‖
final_joint_speed         ‖q̇‖ at the last sample
peak_tracking_error       max_k ‖x_d(t_k) − f(q_k)‖
peak_torque_j<i>          max_k |τ_k,i|
diverged                  the run stopped on a non-finite or too fast state
"""

from __future__ import annotations

import numpy as np

from mintorque.robots.base import Array

METRIC_NAMES = (
    "peak_torque_norm",
    "torque_norm_sq_integral",
    "impulse",
    "work",
    "peak_joint_speed",
    "final_joint_speed",
    "peak_tracking_error",
)


#: what each column is called in tables and on axes, and its unit
LABELS: dict[str, tuple[str, str]] = {
    "peak_torque_norm": ("peak ‖τ‖", "N·m"),
    "torque_norm_sq_integral": ("Σ‖τ‖² Ts", "N²m²s"),
    "impulse": ("impulse", "N·m·s"),
    "work": ("work", "J"),
    "peak_joint_speed": ("peak ‖q̇‖", "rad/s"),
    "final_joint_speed": ("final ‖q̇‖", "rad/s"),
    "peak_tracking_error": ("track err", "m"),
    "samples": ("samples run", ""),
    "peak_deviation_from_ideal": ("peak deviation from the ideal plant", "m"),
    "relaxed_steps": ("steps with the task relaxed", ""),
}


def metric_label(name: str, unit: str | None = None) -> str:
    """'label [unit]' of a column (its own unit, or `unit` if given); the name itself if unknown."""
    if name not in LABELS:
        return name
    label, own = LABELS[name]
    shown = own if unit is None else unit
    return f"{label} [{shown}]" if shown else label


def compute_metrics(
    tau: Array, qd: Array, x: Array, x_d: Array, ts: float, diverged: bool
) -> dict[str, float | bool]:
    """The metrics of the table above from the sampled τ, q̇, x and x_d (K × ·)."""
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
    }
    out.update({f"peak_torque_j{i + 1}": float(np.abs(tau[:, i]).max()) for i in range(n)})
    out["diverged"] = bool(diverged)
    return out
