"""The six schemes of the seed: a weighting and whether one future step is previewed."""

from __future__ import annotations

from dataclasses import dataclass

from mintorque.schemes.objectives import Weighting


@dataclass(frozen=True)
class Method:
    """A scheme's name, its torque weighting W and whether it previews the next step."""

    name: str
    weighting: Weighting
    preview: bool
    title: str

    @property
    def summary(self) -> str:
        cost = "ω_k ‖τ_k‖²_W + ω_k+1 ‖τ_k+1‖²_W (one step previewed)" if self.preview else "‖τ_k‖²_W"
        return f"{self.name:<7} {self.title}: min {cost}, W = {self.weighting.label}"


METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method("MTN", Weighting.I, False, "minimum torque norm"),
        Method("MTIWN", Weighting.Minv, False, "minimum inverse-inertia weighted torque norm"),
        Method("MTSIWN", Weighting.Minv2, False, "minimum squared inverse-inertia weighted torque norm"),
        Method("MBP", Weighting.I, True, "model-based preview"),
        Method("MBIWP", Weighting.Minv, True, "model-based inverse-inertia weighted preview"),
        Method("MBSIWP", Weighting.Minv2, True, "model-based squared inverse-inertia weighted preview"),
    )
}

#: the seed's panel order: rows by weighting, instantaneous then preview
SEED_ORDER = ("MTN", "MBP", "MTIWN", "MBIWP", "MTSIWN", "MBSIWP")


def method(name: str) -> Method:
    """Look a scheme up by name (case-insensitive)."""
    try:
        return METHODS[name.upper()]
    except KeyError:
        raise KeyError(f"unknown scheme {name!r} (known: {', '.join(METHODS)})") from None
