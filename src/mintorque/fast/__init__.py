"""The compiled path: Numba kernels for planar and URDF arms, a rollout per call, batches on all cores."""

from mintorque.fast.batch import BatchControl, run_batch
from mintorque.fast.simulate import CompiledStep, simulate_fast, supports

__all__ = ["BatchControl", "CompiledStep", "run_batch", "simulate_fast", "supports"]
