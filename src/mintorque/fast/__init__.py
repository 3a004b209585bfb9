"""The compiled path: Numba kernels for planar and URDF arms, a rollout per call, batches on all cores."""

from mintorque.fast.simulate import CompiledStep, run_batch, simulate_fast, supports

__all__ = ["CompiledStep", "run_batch", "simulate_fast", "supports"]
