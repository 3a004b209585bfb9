"""The largest inputs mintorque accepts, checked before anything is allocated.

Each is far above every real use and far below what would exhaust a machine:

    MAX_MAGNITUDE       1e150     any real number given (its square and products stay finite)
    MAX_SAMPLES         2e6       samples of one run (T_f / T_s + hold / T_s + 1): 33 min at 1 kHz
    MAX_SERIES_BYTES    1 GiB     the time series of one run (samples × (4 n + 2 m) × 8 bytes)
    MAX_OPTIMUM_SAMPLES 2e4       samples of a whole-trajectory optimum (its NLP grows with them)
    MAX_JOINTS          100       joints of an arm (planar links, URDF joints)
    MAX_PREVIEW         1e6       the preview window p, in samples, and the whole preview N p
    MAX_PREVIEW_STEPS   32        previewed steps N of a multi-step preview (z has (N + 1) n entries)
    MAX_SUBSTEPS        1000      physics-engine steps per control sample
    MAX_PLANT_STEPS     1e8       physics-engine steps of one run (samples × substeps)
    MAX_ROLLOUTS        1e9       rollouts of one sweep
    MAX_AXIS_VALUES     1e5       values of one grid axis, and choices of one random key
    MAX_CHUNK           1e5       rollouts per sweep chunk
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mintorque.exceptions import ConfigError

MAX_MAGNITUDE = 1e150
MAX_SAMPLES = 2_000_000
MAX_SERIES_BYTES = 2**30
MAX_OPTIMUM_SAMPLES = 20_000
MAX_JOINTS = 100
MAX_PREVIEW = 1_000_000
MAX_PREVIEW_STEPS = 32
MAX_SUBSTEPS = 1000
MAX_PLANT_STEPS = 100_000_000
MAX_ROLLOUTS = 1_000_000_000
MAX_AXIS_VALUES = 100_000
MAX_CHUNK = 100_000
#: seeds of random streams: what NumPy's generators take
MAX_SEED = 2**63 - 1


def samples_of(duration: float, ts: float, hold: float = 0.0) -> int:
    """Samples of a run, N + 1 with N = round(T_f / T_s) + round(hold / T_s), refused above MAX_SAMPLES.

    The count is checked in floating point before it becomes an integer, so an absurd T_s or hold
    is a one-line error, never an overflow or an allocation.
    """
    if not (math.isfinite(ts) and ts > 0):
        raise ConfigError(f"control.ts: must be positive and finite, got {ts}")
    check_hold(hold)
    path, rest = duration / ts, hold / ts
    count = path + rest + 1
    if not (math.isfinite(count) and count <= MAX_SAMPLES):
        shown = f"{count:.3g}" if math.isfinite(count) else "too many"
        culprit = "control.hold" if rest > path else "control.ts (or the task's duration)"
        raise ConfigError(
            f"{culprit}: the run would have {shown} samples (T_f = {duration:.6g} s, hold = {hold:.6g} s, "
            f"T_s = {ts:.6g} s); the limit is {MAX_SAMPLES:,}"
        )
    return round(path) + round(rest) + 1


def check_hold(hold: float) -> None:
    """Refuse a hold time (s at rest after the path) that is negative or not finite."""
    if not (math.isfinite(hold) and hold >= 0):
        raise ConfigError(f"control.hold: must be non-negative and finite, got {hold}")


def check_weights(weights: Any, key: str = "control.weights") -> np.ndarray:
    """The weights (ω_k, ω_k+1) of the torques at k and k+1 as floats: one pair (shape 2), or one
    pair per rollout (B × 2); refused unless every pair is two positive finite numbers."""
    wanted = "must be two positive finite numbers (ω_k, ω_k+1)"
    try:
        w = np.asarray(weights, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{key}: {wanted}, got {weights!r}") from None
    if w.ndim == 1 and w.shape != (2,):
        raise ConfigError(f"{key}: {wanted}, got {w.tolist()}")
    if w.ndim not in (1, 2) or w.shape[-1] != 2:
        raise ConfigError(f"{key}: {wanted}, got shape {w.shape}")
    bad = ~(np.isfinite(w) & (w > 0)).all(axis=-1)
    if bad.any():
        if w.ndim == 1:
            raise ConfigError(f"{key}: {wanted}, got {w.tolist()}")
        i = int(np.argmax(bad))
        raise ConfigError(f"{key}: {wanted}, got {w[i].tolist()} in rollout {i}")
    return w


def check_substeps(substeps: int) -> None:
    """Refuse physics-engine steps per control sample below 1 or above MAX_SUBSTEPS."""
    if substeps < 1:
        raise ConfigError(f"control.substeps: must be ≥ 1, got {substeps}")
    if substeps > MAX_SUBSTEPS:
        raise ConfigError(f"control.substeps: must be ≤ {MAX_SUBSTEPS:,}, got {substeps}")


def check_series(samples: int, joints: int, task_dim: int) -> None:
    """Refuse a run whose time series would take more than MAX_SERIES_BYTES."""
    size = samples * (4 * joints + 2 * task_dim) * 8
    if size > MAX_SERIES_BYTES:
        raise ConfigError(
            f"control.ts: the time series of {samples:,} samples of {joints} joints would take "
            f"{size / 2**30:.1f} GiB; the limit is {MAX_SERIES_BYTES / 2**30:.0f} GiB"
        )


def check_plant_steps(samples: int, substeps: int) -> None:
    """Refuse a physics-engine run of more than MAX_PLANT_STEPS engine steps (substeps themselves are
    bounded by MAX_SUBSTEPS in the experiment schema)."""
    if samples * substeps > MAX_PLANT_STEPS:
        raise ConfigError(
            f"control.substeps: {samples:,} samples × {substeps} substeps = {samples * substeps:,} "
            f"engine steps; the limit is {MAX_PLANT_STEPS:,}"
        )
