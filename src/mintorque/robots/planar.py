"""Planar serial arm with revolute joints and relative (DH) joint angles.

Link i has mass m_i, length l_i, its centre of mass at distance c_i from joint i along the link
and moment of inertia I_i about its centre of mass (the seed: uniform rods, c_i = l_i/2,
I_i = m_i l_i²/12). With absolute angles θ_i = q_1 + … + q_i and e(θ) = (cos θ, sin θ),
e⊥(θ) = (−sin θ, cos θ), a point at distance a along link i is

    p = Σ_{j<i} l_j e(θ_j) + a e(θ_i),     ∂p/∂q_k = Σ_{j=k..i} a_j e⊥(θ_j),
    ∂²p/∂q_k∂q_l = −Σ_{j=max(k,l)..i} a_j e(θ_j),

with a_j = l_j for j < i and a_i = a. From these, M = Σ_i m_i J_ciᵀ J_ci + I_i 1_iᵀ 1_i
(1_i has ones in its first i entries), ∂M/∂q from the point Hessians, and S from the Christoffel
symbols of M.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from mintorque.exceptions import ConfigError
from mintorque.robots.base import Array, Robot, matvec
from mintorque.robots.limits import check_pairs, check_values

#: the seed's 3R arm: start configuration and the original paper's torque limits
SEED_Q0_DEG = (-45.0, 135.0, -135.0)
PAPER_TORQUE_LIMITS = (54.0, 24.0, 6.0)
#: the velocity (rad/s) and position (deg) limits of the seed's 3R in its bounded runs: the paper
#: gives torque limits only; these are mintorque's, chosen to be active on the long path
SEED_VELOCITY_LIMITS = (2.5, 2.5, 2.5)
SEED_POSITION_LIMITS_DEG = ((-170.0, 170.0), (-145.0, 145.0), (-145.0, 145.0))
#: a point within this share of the outer radius of the annulus's edge counts as out of reach
REACH_TOLERANCE = 1e-9


def _per_link(name: str, value: float | Sequence[float], links: int) -> tuple[float, ...]:
    values = [float(value)] * links if isinstance(value, int | float) else [float(v) for v in value]
    if len(values) != links:
        raise ConfigError(f"robot.{name}: {len(values)} values given for {links} links")
    return tuple(values)


@dataclass(frozen=True)
class PlanarArm(Robot):
    """Planar n-link arm; the task is the end-effector position x = f(q) ∈ R². Its model takes
    stacks of states (q: K × n gives M: K × n × n, …)."""

    stacks = True

    masses: tuple[float, ...]
    lengths: tuple[float, ...]
    com: tuple[float, ...] = ()
    inertias: tuple[float, ...] = ()
    gravity_vector: tuple[float, float] = (0.0, 0.0)
    torque_limits: tuple[float, ...] | None = None
    velocity_limits: tuple[float, ...] | None = None
    position_limits: tuple[tuple[float, float], ...] | None = None
    acceleration_limits: tuple[float, ...] | None = None
    _lever: Array = field(init=False, repr=False, compare=False)
    _tril: Array = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        links = len(self.masses)
        if links < 2:
            raise ConfigError(
                f"robot.links: a planar arm needs at least 2 links for its 2-D position task, got {links}"
            )
        if len(self.lengths) != links:
            raise ConfigError(f"robot.length: {len(self.lengths)} values given for {links} links")
        com = self.com or tuple(0.5 * l for l in self.lengths)
        inertias = self.inertias or tuple(
            m * l**2 / 12.0 for m, l in zip(self.masses, self.lengths, strict=True)
        )
        object.__setattr__(self, "com", tuple(float(c) for c in com))
        object.__setattr__(self, "inertias", tuple(float(i) for i in inertias))
        for name, values in (
            ("mass", self.masses),
            ("length", self.lengths),
            ("com", self.com),
            ("inertia", self.inertias),
        ):
            if len(values) != links:
                raise ConfigError(f"robot.{name}: {len(values)} values given for {links} links")
            if not all(np.isfinite(v) for v in values):
                raise ConfigError(f"robot.{name}: values must be finite, got {list(values)}")
            if any(v < 0 for v in values) or (name in ("mass", "length") and any(v == 0 for v in values)):
                raise ConfigError(f"robot.{name}: values must be positive, got {list(values)}")
        for i, (m, c, inertia) in enumerate(zip(self.masses, self.com, self.inertias, strict=True)):
            if inertia + m * c**2 <= 0:
                raise ConfigError(
                    f"robot.inertia: link {i + 1} has no inertia about its joint (I + m c² = 0), "
                    "so M(q) would be singular"
                )
        for name in ("torque_limits", "velocity_limits", "acceleration_limits"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, check_values(name, getattr(self, name), links, infinite=True))
        if self.position_limits is not None:
            object.__setattr__(self, "position_limits", check_pairs(self.position_limits, links))
        # lever[i, j] = a_j for the centre of mass of link i (row i), end effector in row n
        lever = np.zeros((links + 1, links))
        for i in range(links):
            lever[i, :i] = self.lengths[:i]
            lever[i, i] = self.com[i]
        lever[links, :] = self.lengths
        object.__setattr__(self, "_lever", lever)
        object.__setattr__(self, "_tril", np.tril(np.ones((links, links))))

    @classmethod
    def uniform(
        cls,
        links: int = 3,
        mass: float | Sequence[float] = 10.0,
        length: float | Sequence[float] = 1.0,
        **kwargs: object,
    ) -> PlanarArm:
        """Arm of uniform rods: the seed's 3R with m = 10 kg, l = 1 m by default."""
        return cls(
            masses=_per_link("mass", mass, links),
            lengths=_per_link("length", length, links),
            **kwargs,  # type: ignore[arg-type]
        )

    @classmethod
    def seed(cls) -> PlanarArm:
        """The seed's arm: 3R, m = 10 kg, l = 1 m, horizontal plane, the paper's torque limits."""
        return cls.uniform(3, 10.0, 1.0, torque_limits=PAPER_TORQUE_LIMITS)

    # ------------------------------------------------------------------ sizes
    @property
    def n(self) -> int:  # type: ignore[override]
        return len(self.masses)

    @property
    def m(self) -> int:  # type: ignore[override]
        return 2

    # ------------------------------------------------------------- kinematics
    @staticmethod
    def _angles(q: Array) -> tuple[Array, Array]:
        theta = np.cumsum(q, axis=-1)
        e = np.stack((np.cos(theta), np.sin(theta)), axis=-2)  # 2 × n, columns e(θ_j)
        e_perp = np.stack((-e[..., 1, :], e[..., 0, :]), axis=-2)  # 2 × n, columns e⊥(θ_j)
        return e, e_perp

    def _point_jacobians(self, q: Array) -> Array:
        """∂p/∂q of every lever row: (n + 1) × 2 × n, J[:, k] = Σ_{j ≥ k} a_j e⊥(θ_j)."""
        _, e_perp = self._angles(q)
        return np.einsum("...dj,ij,jk->...idk", e_perp, self._lever, self._tril)

    def _point_hessians(self, q: Array) -> Array:
        """∂²p/∂q_k∂q_l of every lever row: (n + 1) × 2 × n × n, −Σ_{j ≥ max(k,l)} a_j e(θ_j)."""
        e, _ = self._angles(q)
        n = self.n
        reach = (np.arange(n)[:, None, None] >= np.maximum.outer(np.arange(n), np.arange(n))).astype(
            float
        )  # reach[j, k, l] = 1 if j ≥ max(k, l)
        return -np.einsum("...dj,ij,jkl->...idkl", e, self._lever, reach)

    def f(self, q: Array) -> Array:
        """x = Σ_j l_j e(θ_j)."""
        e, _ = self._angles(q)
        return e @ np.asarray(self.lengths)

    def J(self, q: Array) -> Array:
        """J[:, k] = Σ_{j ≥ k} l_j e⊥(θ_j)."""
        return self._point_jacobians(q)[..., self.n, :, :]

    def h(self, q: Array, qd: Array) -> Array:
        """h = J̇ q̇ = −Σ_j l_j e(θ_j) θ̇_j², θ̇_j = q̇_1 + … + q̇_j."""
        e, _ = self._angles(q)
        theta_dot = np.cumsum(qd, axis=-1)
        return -matvec(e, np.asarray(self.lengths) * theta_dot**2)

    def joint_positions(self, q: Array) -> Array:
        e, _ = self._angles(q)
        points = np.cumsum(e.T * np.asarray(self.lengths)[:, None], axis=0)
        return np.vstack((np.zeros(2), points))

    # ---------------------------------------------------------------- dynamics
    def M(self, q: Array) -> Array:
        """M = Σ_i m_i J_ciᵀ J_ci + I_i 1_iᵀ 1_i."""
        Jc = self._point_jacobians(q)[..., : self.n, :, :]
        M = np.einsum("i,...idk,...idl->...kl", np.asarray(self.masses), Jc, Jc)
        ones = self._tril  # row i is 1_i
        return M + np.einsum("i,ik,il->kl", np.asarray(self.inertias), ones, ones)

    def dM(self, q: Array) -> Array:
        """∂M/∂q: dM[a, b, c] = ∂M_ab/∂q_c = Σ_i m_i (H_i[:, a, c]·J_ci[:, b] + J_ci[:, a]·H_i[:, b, c])."""
        Jc = self._point_jacobians(q)[..., : self.n, :, :]
        Hc = self._point_hessians(q)[..., : self.n, :, :, :]
        half = np.einsum("i,...idac,...idb->...abc", np.asarray(self.masses), Hc, Jc)
        return half + np.swapaxes(half, -3, -2)

    def S(self, q: Array, qd: Array) -> Array:
        """S_ik = Σ_j Γ_ijk q̇_j, Γ_ijk = ½ (∂M_ik/∂q_j + ∂M_ij/∂q_k − ∂M_jk/∂q_i)."""
        dM = self.dM(q)  # dM[..., a, b, c] = ∂M_ab/∂q_c
        gamma = 0.5 * (np.swapaxes(dM, -1, -2) + dM - np.moveaxis(dM, -1, -3))  # gamma[..., i, j, k]
        return np.einsum("...ijk,...j->...ik", gamma, qd)

    def g(self, q: Array) -> Array:
        """g = −Σ_i m_i J_ciᵀ g₀ for the gravity vector g₀ in the plane of motion."""
        Jc = self._point_jacobians(q)[..., : self.n, :, :]
        return -np.einsum("i,...idk,d->...k", np.asarray(self.masses), Jc, np.asarray(self.gravity_vector))

    # ---------------------------------------------------------------- workspace
    @property
    def reach(self) -> tuple[float, float]:
        """Inner and outer radius of the reachable annulus around the base."""
        total = float(sum(self.lengths))
        return max(0.0, 2.0 * max(self.lengths) - total), total

    def unreachable(self, points: Array) -> int | None:
        r_min, r_max = self.reach
        radius = np.linalg.norm(np.atleast_2d(points), axis=1)
        tol = REACH_TOLERANCE * r_max
        bad = (radius >= r_max - tol) | ((r_min > 0) & (radius <= r_min + tol))
        return int(np.argmax(bad)) if bad.any() else None

    def describe(self) -> str:
        masses = ", ".join(f"{m:g}" for m in self.masses)
        lengths = ", ".join(f"{l:g}" for l in self.lengths)
        return f"planar {self.n}R arm, masses [{masses}] kg, lengths [{lengths}] m"
