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

    MAX_HORIZON_BYTES   4 GiB     the estimated peak memory of building a receding horizon's CasADi
                                  linearisation (`horizon_bytes`): the Panda's 40 knots take 2.8 GB,
                                  the 3R's 200 knots 1.7 GB; on the Panda it admits 45 knots (32 with
                                  torque bounds), where 200 would take about 76 GiB
    MAX_LOOKAHEAD       6e8       joint-samples a look-ahead window (`preview = "lookahead"`) rolls out
                                  in one run (`lookahead_samples` × joints), compiled: 6–18 min at the
                                  0.6–1.8 µs per joint-sample measured on the 3R and the Panda (two
                                  shared cores); a look-ahead to the end of the run costs samples², the
                                  3R's path is 5.1e5, with a 60 s hold 5.7e8 (about 6 min)
    MAX_LOOKAHEAD_REFERENCE 1e6   the same through the NumPy reference loop (`--engine reference`,
                                  `mintorque.simulation.simulate`), about 0.6 ms per joint-sample: the
                                  3R's path (5.1e5) took 5 min

and, beside the readers that check them: an experiment or sweep file at most 1 MiB
(`files.MAX_TOML_BYTES`), other input files 64 MiB (`files.MAX_INPUT_BYTES`), a trajectory file
2e6 + 1 lines (a header and MAX_SAMPLES rows) of at most 1024 bytes, counted before it is parsed
(`tasks.trajectory`), and an --out path 128 bytes below PATH_MAX (`files.PATH_ROOM`).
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
MAX_HORIZON_BYTES = 4 * 2**30
#: bytes per operation of a receding horizon's linearisation at the peak of its building (measured
#: 87–96 B on the 3R and the Panda, 5 to 200 knots)
HORIZON_OPERATION_BYTES = 100
MAX_LOOKAHEAD = 600_000_000
MAX_LOOKAHEAD_REFERENCE = 1_000_000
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


def horizon_bytes(knots: int, joints: int, operations: int, jacobians: int = 1) -> float:
    """The estimated peak memory (bytes) of building a receding horizon's linearisation: H knots of
    an arm of n joints whose model (M, S q̇, g, J, h, the task error) takes G operations at one knot.

    Each of the `jacobians` dense Jacobians (of the residuals and constraints; of the torques too
    with torque bounds) is made by one sweep per unknown (H n of them), each through the knots after
    it (H / 2 of them on average, G operations each): about ½ n G H² operations (measured 0.33–0.45
    of n G H², 0.73–0.76 with the torques' Jacobian), of `HORIZON_OPERATION_BYTES` each.
    """
    return HORIZON_OPERATION_BYTES * 0.5 * float(joints) * float(operations) * float(knots) ** 2 * jacobians


def check_horizon(knots: int, joints: int, operations: int, jacobians: int = 1, low: int = 2) -> None:
    """Refuse a receding horizon whose linearisation would take more than MAX_HORIZON_BYTES to build
    (`horizon_bytes`), naming the most knots (at least `low`) that fit on the same arm."""
    size = horizon_bytes(knots, joints, operations, jacobians)
    if size <= MAX_HORIZON_BYTES:
        return
    per_knot2 = horizon_bytes(1, joints, operations, jacobians)
    fit = math.isqrt(int(MAX_HORIZON_BYTES // per_knot2))
    while horizon_bytes(fit + 1, joints, operations, jacobians) <= MAX_HORIZON_BYTES:
        fit += 1  # isqrt of a floored quotient: never above the largest that fits, maybe below
    advice = f"at most {fit} knots fit on this arm" if fit >= low else f"not even {low} knots fit on this arm"
    raise ConfigError(
        f"control.knots: {knots} knots on {joints} joints would take about {size / 2**30:.3g} GiB to build "
        f"(the horizon's linearisation grows with knots² × joints × the arm's model); the limit is "
        f"{MAX_HORIZON_BYTES / 2**30:.0f} GiB: {advice}"
    )


def lookahead_samples(samples: int, candidates: int, every: int, horizon: int = 0) -> int:
    """The samples a look-ahead window rolls out in a run of `samples` samples: at each decision
    k = 0, every, 2 every, … < samples, each of its `candidates` windows from k to the run's end
    (horizon 0) or for min(horizon, samples − k) samples (a candidate that diverges or can no longer
    win stops sooner: this is the most)."""
    if samples <= 0:
        return 0
    decisions = -(-samples // every)  # ceil

    def tail(start: int, stop: int) -> int:
        """Σ_{d = start}^{stop − 1} (samples − d every)."""
        return (stop - start) * samples - every * (stop * (stop - 1) - start * (start - 1)) // 2

    if horizon <= 0:
        per_candidate = tail(0, decisions)
    else:
        # the decisions with a whole horizon ahead (d every ≤ samples − horizon), then the rest
        full = min(decisions, (samples - horizon) // every + 1) if samples >= horizon else 0
        per_candidate = full * horizon + tail(full, decisions)
    return candidates * per_candidate


def check_lookahead(
    samples: int,
    joints: int,
    candidates: int,
    every: int,
    horizon: int = 0,
    culprit: str = "control.hold",
    reference: bool = False,
) -> None:
    """Refuse a look-ahead window whose rollouts in one run (`lookahead_samples` × joints) exceed
    MAX_LOOKAHEAD, or with `reference` (the NumPy loop) MAX_LOOKAHEAD_REFERENCE; `culprit` is the
    key the one-line error names first."""
    rolled = lookahead_samples(samples, candidates, every, horizon)
    limit = MAX_LOOKAHEAD_REFERENCE if reference else MAX_LOOKAHEAD
    if rolled * joints <= limit:
        return
    reach = "to the end of the run" if horizon <= 0 else f"for up to {horizon:,} samples"
    engine = " of the reference engine" if reference else ""
    raise ConfigError(
        f"{culprit}: the look-ahead window would roll out {rolled:.3g} samples on {joints} joints "
        f"({candidates} candidates every {every} of the run's {samples:,} samples, each {reach}: "
        f"{rolled * joints:.3g} joint-samples, growing with samples²); the limit{engine} is {limit:.3g}: "
        "shorten control.hold or the task, or give a fixed control.preview"
    )
