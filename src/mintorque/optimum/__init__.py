"""The whole-trajectory optimum (CasADi + IPOPT): the bound the local schemes are measured against.

    min Σ_k ‖τ_k‖²_W T_s   over q̈_0 … q̈_N,   subject to the integration, q_0 = q0, q̇_0 = 0
    and J_k q̈_k = b_k at every sample (the local schemes' own constraint, feedback included).

See :mod:`mintorque.optimum.trajectory` for the transcription, :mod:`mintorque.optimum.model` for
the planar arm's model in CasADi symbols and :mod:`mintorque.optimum.chain_model` for a URDF arm's;
:mod:`mintorque.optimum.receding` plans over a receding horizon of the same problem instead.
"""

from mintorque.optimum.chain_model import symbolic_chain, symbolic_model
from mintorque.optimum.model import SymbolicArm, symbolic_arm, weighted_norm_sq
from mintorque.optimum.receding import RecedingController, RecedingHorizon
from mintorque.optimum.trajectory import (
    CONVERGED,
    FEASIBILITY_TOL,
    IPOPT_DEFAULTS,
    Attempt,
    InitialGuess,
    OptimumError,
    OptimumResult,
    TrajectoryNLP,
    TrajectoryProblem,
    constraint_violation,
    multistart,
    residuals,
    run_cost,
    solve,
    weighted_cost,
)

__all__ = [
    "CONVERGED",
    "FEASIBILITY_TOL",
    "IPOPT_DEFAULTS",
    "Attempt",
    "InitialGuess",
    "OptimumError",
    "OptimumResult",
    "RecedingController",
    "RecedingHorizon",
    "SymbolicArm",
    "TrajectoryNLP",
    "TrajectoryProblem",
    "constraint_violation",
    "multistart",
    "residuals",
    "run_cost",
    "solve",
    "symbolic_arm",
    "symbolic_chain",
    "symbolic_model",
    "weighted_cost",
    "weighted_norm_sq",
]
