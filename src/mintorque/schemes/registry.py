"""The schemes: a weighting and whether one future step is previewed. The seed's six, the
torque-range weighted pair (MTNB, Hollerbach and Suh 1987, and its preview form MBPB), and PTR
(peak torque reduction, Li, Goldenberg and Zu 1997), whose unknown is the torque applied now,
chosen to make the next sample's MTNB torque least (`mintorque.schemes.ptr`)."""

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
    #: PTR: the unknown is τ_k, and the cost the next sample's torque (`mintorque.schemes.ptr`)
    next_torque: bool = False

    @property
    def summary(self) -> str:
        cost = "ω_k ‖τ_k‖²_W + ω_k+1 ‖τ_k+1‖²_W (one step previewed)" if self.preview else "‖τ_k‖²_W"
        if self.next_torque:
            cost = "‖τ_k+1‖²_W over τ_k within the torque limits (the next sample's MTNB torque)"
        weight = self.weighting.label
        if self.weighting.needs_torque_limits:
            weight += " = diag(1 / (τmax − τmin)²)"
        return f"{self.name:<7} {self.title}: min {cost}, W = {weight}"


METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method("MTN", Weighting.I, False, "minimum torque norm"),
        Method("MTIWN", Weighting.Minv, False, "minimum inverse-inertia weighted torque norm"),
        Method("MTSIWN", Weighting.Minv2, False, "minimum squared inverse-inertia weighted torque norm"),
        Method("MBP", Weighting.I, True, "model-based preview"),
        Method("MBIWP", Weighting.Minv, True, "model-based inverse-inertia weighted preview"),
        Method("MBSIWP", Weighting.Minv2, True, "model-based squared inverse-inertia weighted preview"),
        Method("MTNB", Weighting.B, False, "minimum torque-range weighted torque norm"),
        Method("MBPB", Weighting.B, True, "model-based torque-range weighted preview"),
        Method("PTR", Weighting.B, False, "peak torque reduction", next_torque=True),
    )
}

#: the schemes whose step is the general solution in closed form (all but PTR)
CLOSED_FORM: dict[str, Method] = {name: m for name, m in METHODS.items() if not m.next_torque}

#: the seed's panel order: rows by weighting, instantaneous then preview
SEED_ORDER = ("MTN", "MBP", "MTIWN", "MBIWP", "MTSIWN", "MBSIWP")
#: the torque-range weighted schemes (they need torque limits), in the same order
RANGE_ORDER = ("MTNB", "MBPB")
#: the closed-form schemes
ALL_ORDER = SEED_ORDER + RANGE_ORDER
#: PTR, whose unknown is the torque: it keeps the torque limits itself
PTR = "PTR"
#: the multi-step previews that `mintorque bench` and `mintorque frontier` report, (label, method,
#: p, N): the seed's previewed 0.1 s (p = 100 at T_s = 1 ms) split into N steps of p = 50, 25, 12
MULTI_STEP = (("MBP-N2", "MBP", 50, 2), ("MBP-N4", "MBP", 25, 4), ("MBP-N8", "MBP", 12, 8))
#: the receding horizons (method "RH", W = I) they report, (label, knots H of 25 ms)
HORIZONS = (("RH", 20), ("RH-long", 40))


def method(name: str) -> Method:
    """Look a scheme up by name (case-insensitive)."""
    try:
        return METHODS[name.upper()]
    except KeyError:
        raise KeyError(f"unknown scheme {name!r} (known: {', '.join(METHODS)})") from None
