"""The six schemes: substitutions into one equality-constrained LQ solution."""

from mintorque.schemes.lq import LQProblem, solve
from mintorque.schemes.objectives import TorqueStage, Weighting, torque_objective
from mintorque.schemes.registry import METHODS, SEED_ORDER, Method, method
from mintorque.schemes.scheme import SEED_KD, SEED_KP, SEED_PREVIEW, SEED_TS, Scheme, Step

__all__ = [
    "METHODS",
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
]
