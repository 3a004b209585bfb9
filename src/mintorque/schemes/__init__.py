"""The schemes (the seed's six and the torque-range weighted pair): substitutions into one
equality-constrained LQ solution."""

from mintorque.schemes.lq import LQProblem, solve
from mintorque.schemes.objectives import TorqueStage, Weighting, torque_objective, torque_span
from mintorque.schemes.registry import (
    ALL_ORDER,
    CLOSED_FORM,
    METHODS,
    RANGE_ORDER,
    SEED_ORDER,
    Method,
    method,
)
from mintorque.schemes.scheme import SEED_KD, SEED_KP, SEED_PREVIEW, SEED_TS, Scheme, Step

__all__ = [
    "ALL_ORDER",
    "CLOSED_FORM",
    "METHODS",
    "RANGE_ORDER",
    "SEED_KD",
    "SEED_KP",
    "SEED_ORDER",
    "SEED_PREVIEW",
    "SEED_TS",
    "LQProblem",
    "Method",
    "Scheme",
    "Step",
    "TorqueStage",
    "Weighting",
    "method",
    "solve",
    "torque_objective",
    "torque_span",
]
