"""The robot interface every model implements.

A robot is a description of the arm plus the quantities of its dynamic and kinematic model,
named as in the seed:

    τ = M(q) q̈ + S(q, q̇) q̇ + g(q),      n(q, q̇) = S(q, q̇) q̇ + g(q)
    x = f(q),   ẋ = J(q) q̇,   ẍ = J(q) q̈ + h(q, q̇),   h = J̇(q, q̇) q̇

S is the Christoffel factorisation of the Coriolis and centrifugal terms,
S_ik = Σ_j Γ_ijk q̇_j, Γ_ijk = ½ (∂M_ik/∂q_j + ∂M_ij/∂q_k − ∂M_jk/∂q_i), so that Ṁ − 2S is
skew-symmetric.

A pose task (`pose` true) adds the orientation of the frame: x = (p, r) ∈ R⁶ with r the rotation
vector of the frame's rotation R (r = log R), J the 6-row frame Jacobian (linear rows, then the
angular velocity ω: ẋ = J q̇ means (ṗ, ω), not (ṗ, ṙ)), h = J̇ q̇ of both, and the task error
e = (p_d − p, log(R_d Rᵀ)) (`task_error`) in place of x_d − f(q).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.floating[Any]]


def matvec(A: Array, x: Array) -> Array:
    """A x, or A_k x_k for each k of a stack (A: K × r × c, x: K × c); `A @ x` would read a stack
    of vectors as one matrix."""
    return A @ x if x.ndim == 1 else np.einsum("...ij,...j->...i", A, x)


class Robot(ABC):
    """A manipulator with n joints and an m-dimensional task: a position, or a pose (see the module)."""

    #: number of joints
    n: int
    #: dimension of the task x = f(q)
    m: int
    #: symmetric joint torque limits (N·m), one per joint, or None when the arm has none
    torque_limits: tuple[float, ...] | None = None
    #: joint velocity limits (rad/s), one per joint (inf for a joint without one), or None
    velocity_limits: tuple[float, ...] | None = None
    #: joint position limits (lower, upper), one pair per joint (±inf for a joint without), or None
    position_limits: tuple[tuple[float, float], ...] | None = None
    #: the deceleration (rad/s²) each joint counts on to stop before a position limit, or None
    acceleration_limits: tuple[float, ...] | None = None
    #: whether the model takes a stack of states: q, q̇, q̈ of K × n give every quantity with a
    #: leading axis of K (see :meth:`along`)
    stacks: bool = False

    @abstractmethod
    def M(self, q: Array) -> Array:
        """Inertia matrix M(q), n × n, symmetric positive definite."""

    @abstractmethod
    def S(self, q: Array, qd: Array) -> Array:
        """Coriolis factor S(q, q̇), n × n, Christoffel: S_ik = Σ_j Γ_ijk q̇_j."""

    @abstractmethod
    def g(self, q: Array) -> Array:
        """Gravity torque g(q), n."""

    @abstractmethod
    def f(self, q: Array) -> Array:
        """Forward kinematics of the task, x = f(q) ∈ R^m."""

    @abstractmethod
    def J(self, q: Array) -> Array:
        """Task Jacobian J(q) = ∂f/∂q, m × n."""

    @abstractmethod
    def h(self, q: Array, qd: Array) -> Array:
        """Drift of the task acceleration, h(q, q̇) = J̇(q, q̇) q̇ ∈ R^m."""

    @property
    def prismatic(self) -> tuple[bool, ...]:
        """Which joints are prismatic (their coordinate in m, not rad): none of a revolute arm's."""
        return (False,) * self.n

    @property
    def position_rows(self) -> int:
        """The task's rows that are a position: all m of them, or 3 for a pose task."""
        return self.m

    @property
    def pose(self) -> bool:
        """Whether the task's last three rows are the frame's orientation (see the module)."""
        return self.position_rows < self.m

    def task_error(self, q: Array, x_d: Array) -> Array:
        """The task error e(q, x_d) the feedback acts on: x_d − f(q) for a position task."""
        return np.asarray(x_d) - self.f(q)

    def n_vec(self, q: Array, qd: Array) -> Array:
        """Nonlinear torque n(q, q̇) = S(q, q̇) q̇ + g(q)."""
        return matvec(self.S(q, qd), qd) + self.g(q)

    def tau(self, q: Array, qd: Array, qdd: Array) -> Array:
        """Inverse dynamics τ = M(q) q̈ + S(q, q̇) q̇ + g(q)."""
        return matvec(self.M(q), qdd) + self.n_vec(q, qd)

    def along(self, quantity: Callable[..., Array], *series: Array) -> Array:
        """quantity(s_1[k], s_2[k], …) at every sample k of the series (each K × …), stacked K × …:
        one call on the whole series when the model `stacks` (and `quantity` is written with
        stack-safe products such as :func:`matvec`), else one call per sample."""
        if self.stacks:
            return np.asarray(quantity(*series))
        return np.array([quantity(*sample) for sample in zip(*series, strict=True)])

    @abstractmethod
    def joint_positions(self, q: Array) -> Array:
        """Positions of the base, every joint and the end effector, (n + 1) × m, for drawing."""

    @abstractmethod
    def unreachable(self, points: Array) -> int | None:
        """Index of the first task point outside the reachable workspace, or None."""

    @abstractmethod
    def describe(self) -> str:
        """One line that names the arm."""
