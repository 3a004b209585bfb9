"""A receding-horizon scheme's settings (method "RH"): its weighting, horizon, re-solves, SQP
iterations and terminal condition, checked here; its solver is `mintorque.optimum.receding`."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from mintorque.exceptions import ConfigError
from mintorque.schemes.objectives import Weighting
from mintorque.schemes.scheme import SEED_KD, SEED_KP, SEED_TS, Scheme

#: the method of a receding-horizon run
RECEDING = "RH"
#: most knots a horizon may have (the QP is dense, O((H n)³)); its linearisation's memory, which
#: grows with H² and the arm, is bounded too: `mintorque.input_limits.MAX_HORIZON_BYTES`
MAX_KNOTS = 200
#: most SQP iterations per solve
MAX_ITERATIONS = 1000
#: the longest spacing Δ between knots, s
MAX_SPACING = 10.0
TERMINALS = ("free", "rest")
#: its line in `mintorque methods`
SUMMARY = (
    f"{RECEDING:<7} receding horizon: min Σ_j ‖τ_j‖²_W Δ over H knots Δ apart, re-solved every m samples "
    "(Gauss–Newton SQP), W = I, M⁻¹ or M⁻²"
)


@dataclass(frozen=True)
class RecedingHorizon:
    """The receding-horizon controller's settings: W (`weighting`), H = `knots` knots Δ = `spacing`
    seconds apart, a new plan every `resolve_every` control samples (default round(Δ / T_s)),
    `iterations` Gauss–Newton SQP iterations per solve (`first_iterations` for the first), the
    `terminal` condition "free" or "rest", damping d (the torque measured from τ_D = −d M q̇),
    K_P = kp I, K_D = kd I, T_s = ts, `gravity_compensation` (the objective measures τ − g) and
    `torque_bounds` (|τ_j,i| ≤ τmax_i at every knot and every sample, the robot's torque limits)."""

    weighting: Weighting = Weighting.I
    knots: int = 20
    spacing: float = 0.025
    resolve_every: int | None = None
    iterations: int = 1
    first_iterations: int = 10
    terminal: str = "free"
    damping: float = 0.0
    kp: float = SEED_KP
    kd: float = SEED_KD
    ts: float = SEED_TS
    gravity_compensation: bool = False
    torque_bounds: bool = False

    def __post_init__(self) -> None:
        weighting = self.weighting
        if isinstance(weighting, str):
            try:
                weighting = Weighting.parse(weighting)
            except ValueError as error:
                raise ConfigError(f"control.weighting: {error}") from None
        if weighting not in (Weighting.I, Weighting.Minv, Weighting.Minv2):
            raise ConfigError(f"control.weighting: must be I, Minv or Minv2, got {self.weighting!r}")
        object.__setattr__(self, "weighting", weighting)
        for name in ("spacing", "damping", "kp", "kd", "ts"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise ConfigError(f"control.{name}: must be a finite number, got {value!r}")
            positive = name in ("spacing", "ts")
            if value < 0 or (positive and value == 0):
                raise ConfigError(
                    f"control.{name}: must be {'positive' if positive else 'non-negative'}, got {value}"
                )
            object.__setattr__(self, name, float(value))
        if self.spacing > MAX_SPACING:
            raise ConfigError(f"control.spacing: must be at most {MAX_SPACING:g} s, got {self.spacing:g}")
        if self.spacing < self.ts * (1 - 1e-9):
            raise ConfigError(f"control.spacing: must be at least ts = {self.ts:g} s, got {self.spacing:g}")
        _integer("knots", self.knots, 2, MAX_KNOTS)
        _integer("iterations", self.iterations, 1, MAX_ITERATIONS)
        _integer("first_iterations", self.first_iterations, 1, MAX_ITERATIONS)
        every = max(1, round(self.spacing / self.ts)) if self.resolve_every is None else self.resolve_every
        _integer("resolve_every", every, 1, 10**9)
        object.__setattr__(self, "resolve_every", int(every))
        if int(every) * self.ts > self.knots * self.spacing * (1 + 1e-9):
            raise ConfigError(
                f"control.resolve_every: {every} samples outlast the horizon of {self.knots} × "
                f"{self.spacing * 1e3:g} ms"
            )
        if self.terminal not in TERMINALS:
            raise ConfigError(f"control.terminal: must be 'free' or 'rest', got {self.terminal!r}")
        for name in ("gravity_compensation", "torque_bounds"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"control.{name}: must be true or false, got {getattr(self, name)!r}")

    @property
    def every(self) -> int:
        """m, the control samples between two solves."""
        return int(self.resolve_every)  # type: ignore[arg-type]

    @property
    def rest(self) -> bool:
        return self.terminal == "rest"

    def scheme(self) -> Scheme:
        """The instantaneous scheme of the same gains, sample time and compensation: its
        `task_rhs` is the b_k of the correction, and the closed loop runs through it."""
        method = {Weighting.I: "MTN", Weighting.Minv: "MTIWN", Weighting.Minv2: "MTSIWN"}[self.weighting]
        return Scheme(
            method,
            damping=self.damping,
            kp=self.kp,
            kd=self.kd,
            ts=self.ts,
            gravity_compensation=self.gravity_compensation,
        )

    def label(self) -> str:
        """E.g. 'RH W=M⁻¹ H=20×25ms rest'."""
        parts = [RECEDING, f"W={self.weighting.label}", f"H={self.knots}×{self.spacing * 1e3:g}ms"]
        if self.every != max(1, round(self.spacing / self.ts)):
            parts.append(f"m={self.every}")
        if self.iterations != 1:
            parts.append(f"it={self.iterations}")
        parts.append(self.terminal)
        if self.damping:
            parts.append(f"D={self.damping:g}I")
        if self.gravity_compensation:
            parts.append("τ−g")
        if self.torque_bounds:
            parts.append("bounded")
        return " ".join(parts)


def _integer(name: str, value: Any, low: int, high: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or not low <= value <= high:
        raise ConfigError(f"control.{name}: must be an integer from {low} to {high}, got {value!r}")
