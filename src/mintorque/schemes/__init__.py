"""The six schemes: substitutions into one equality-constrained LQ solution."""

from mintorque.schemes.lq import LQProblem, solve
from mintorque.schemes.objectives import TorqueStage, Weighting, torque_objective
from mintorque.schemes.registry import METHODS, SEED_ORDER, Method, method
from mintorque.schemes.scheme import Scheme, Step

__all__ = [
    "METHODS",
    "SEED_ORDER",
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
