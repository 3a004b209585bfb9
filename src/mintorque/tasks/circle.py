"""Circular arcs through the start point, with the lines' bang-bang profile along the arc.

Around the centre c, through x0 (radius r = ‖x0 − c‖), sweeping `angle` radians (its sign is the
sense: counter-clockwise in the plane for planar arms; about the unit `normal` for 3-D arms, by
the right-hand rule), with the arc length s(t) the bang-bang profile of length L = r |angle| and
peak acceleration A (`mintorque.tasks.line`):

    φ(t) = sign(angle) s(t) / r,     x_d(t) = c + R(φ(t)) (x0 − c),
    ẋ_d = φ̇ E (x_d − c),             ẍ_d = φ̈ E (x_d − c) − φ̇² (x_d − c),

E the 90° rotation of the plane (E w = n × w about the normal in 3-D, where x0 − c ⟂ n), so ẍ_d
carries the tangential and the centripetal acceleration. After T_f = 2 √(L/A) the end point,
ẋ_d = ẍ_d = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mintorque.exceptions import ConfigError
from mintorque.robots.base import Array
from mintorque.tasks.line import BangBang, BangBangTask, bang_bang, unit_vector

#: a radius below this (relative to ‖x0‖, at least 1 m) is zero: the centre is the start point
ZERO_RADIUS = 1e-9
#: how far from perpendicular to the normal x0 − c may be (relative to r): room for a centre
#: typed to a few digits; the rotation is exact about the axis through c along the normal
PERPENDICULAR_TOL = 1e-6


@dataclass(frozen=True)
class CircleTask(BangBangTask):
    """The arc x_d(t) = c + R(φ(t)) (x0 − c), φ = sign(angle) s(t) / r (the module's equations)."""

    x0: tuple[float, ...]
    center: tuple[float, ...]
    angle: float
    profile: BangBang
    normal: tuple[float, ...] | None = None
    name: str = "circle"

    def __post_init__(self) -> None:
        m = len(self.x0)
        if len(self.center) != m:
            raise ConfigError(f"task.center: needs {m} components for this robot, got {len(self.center)}")
        if not all(math.isfinite(v) for v in self.center):
            raise ConfigError(f"task.center: must be finite, got {list(self.center)}")
        if not (math.isfinite(self.angle) and self.angle != 0):
            raise ConfigError(f"task.angle: must be non-zero and finite (radians), got {self.angle}")
        v = np.asarray(self.x0) - np.asarray(self.center)
        if not np.linalg.norm(v) > 0:
            raise ConfigError("task.center: the circle's radius is zero (the centre is the start point)")
        if m == 3:
            if self.normal is None:
                raise ConfigError("task.normal: a circle in space needs the axis it turns about")
            n = unit_vector(np.asarray(self.normal), "task.normal")
            if abs(float(n @ v)) > PERPENDICULAR_TOL * float(np.linalg.norm(v)):
                raise ConfigError(
                    "task.normal: must be perpendicular to x0 − center (the start point lies on the circle), "
                    f"got a component {float(n @ v):.3g} m along it"
                )
            if n.shape != (3,):
                raise ConfigError(f"task.normal: needs 3 components (an axis in space), got {n.size}")
            object.__setattr__(self, "normal", tuple(float(c) for c in n))
        elif self.normal is not None:
            raise ConfigError("task.normal: only for 3-D tasks; a planar circle turns in its plane")

    @classmethod
    def from_start(
        cls, x0: Array, center: list[float], angle: float, accel: float, normal: list[float] | None = None
    ) -> CircleTask:
        if not (math.isfinite(angle) and angle != 0):
            raise ConfigError(f"task.angle: must be non-zero and finite (radians), got {angle}")
        x0_, c = tuple(float(v) for v in x0), tuple(float(v) for v in center)
        if len(c) != len(x0_):
            raise ConfigError(f"task.center: needs {len(x0_)} components for this robot, got {len(c)}")
        if normal is not None and len(normal) != 3:
            raise ConfigError(f"task.normal: needs 3 components (an axis in space), got {len(normal)}")
        radius = float(np.linalg.norm(np.asarray(x0_) - np.asarray(c)))
        if not (radius > ZERO_RADIUS * max(1.0, float(np.linalg.norm(x0_))) and math.isfinite(radius)):
            raise ConfigError("task.center: the circle's radius is zero (the centre is the start point)")
        length = radius * abs(float(angle))
        if not math.isfinite(length):
            raise ConfigError(f"task.angle: the arc r |angle| = {length:g} m is not finite")
        return cls(x0_, c, float(angle), BangBang(length, accel), None if normal is None else tuple(normal))

    @property
    def radius(self) -> float:
        return float(np.linalg.norm(np.asarray(self.x0) - np.asarray(self.center)))

    def describe(self) -> str:
        return f"an arc of {math.degrees(self.angle):.1f}° of radius {self.radius:.4f} m ({self.name})"

    def _turn(self, w: Array) -> Array:
        """E w: the 90° rotation of each row w (about the normal in 3-D)."""
        if self.normal is None:
            return np.stack((-w[:, 1], w[:, 0]), axis=1)
        return np.cross(np.asarray(self.normal), w)

    def desired_many(self, t: Array) -> tuple[Array, Array, Array]:
        profile = np.array(
            [bang_bang(float(v), self.profile.length, self.profile.accel) for v in np.ravel(t)]
        )
        profile = profile.reshape(-1, 3)
        sign, r = math.copysign(1.0, self.angle), self.radius
        phi, phid, phidd = (sign * profile[:, i : i + 1] / r for i in range(3))
        c = np.asarray(self.center)
        v = np.asarray(self.x0) - c
        # Rodrigues: R(φ) v = v cos φ + (n × v) sin φ + n (n·v)(1 − cos φ); the last term is
        # the (tolerated, tiny) part of v along the normal, which the rotation keeps
        along = (
            np.zeros_like(v)
            if self.normal is None
            else np.asarray(self.normal) * (np.asarray(self.normal) @ v)
        )
        w = (v - along)[None, :] * np.cos(phi) + self._turn(np.repeat(v[None, :], len(phi), axis=0)) * np.sin(
            phi
        )
        turned = self._turn(w)
        return c + along + w, phid * turned, phidd * turned - phid**2 * w
