"""The planar model against Pinocchio's algorithms, and the Pinocchio MBP step of the benchmark."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given

from mintorque import PlanarArm, Scheme, TaskReference
from mintorque.bench import pinocchio_mbp_step
from mintorque.robots.pinocchio import PinocchioArm, planar_model
from strategies import arm_states, regular_angles, speeds


@given(arm_states())
def test_planar_model_equals_pinocchio(state: tuple) -> None:
    """n = 2 … 6, random masses, lengths, centres of mass, inertias, gravity: M, S q̇, g, J, h, f."""
    arm, q, qd = state
    pin_arm = PinocchioArm.from_planar(arm)
    np.testing.assert_allclose(arm.M(q), pin_arm.M(q), atol=1e-10)
    np.testing.assert_allclose(arm.S(q, qd) @ qd, pin_arm.S(q, qd) @ qd, atol=1e-10)
    np.testing.assert_allclose(arm.g(q), pin_arm.g(q), atol=1e-10)
    np.testing.assert_allclose(arm.J(q), pin_arm.J(q), atol=1e-10)
    np.testing.assert_allclose(arm.h(q, qd), pin_arm.h(q, qd), atol=1e-10)
    np.testing.assert_allclose(arm.f(q), pin_arm.f(q), atol=1e-10)
    np.testing.assert_allclose(arm.joint_positions(q), pin_arm.joint_positions(q), atol=1e-10)


@given(regular_angles(), speeds(3))
def test_pinocchio_mbp_step_equals_the_scheme(q: np.ndarray, qd: np.ndarray) -> None:
    arm = PlanarArm.seed()
    model, frame = planar_model(arm)
    rng = np.random.default_rng(0)
    ref = TaskReference(arm.f(q), *rng.normal(size=(3, 2)))
    scheme = Scheme("MBP")
    want = scheme.step(arm, q, qd, ref)
    qdd, tau = pinocchio_mbp_step(model, model.createData(), frame, q, qd, ref, scheme)
    np.testing.assert_allclose(qdd, want.qdd, rtol=1e-8, atol=1e-8 * (1 + np.abs(want.qdd).max()))
    np.testing.assert_allclose(tau, want.tau, rtol=1e-8, atol=1e-8 * (1 + np.abs(want.tau).max()))


@given(speeds(7))
def test_pinocchio_mbp_step_equals_the_scheme_on_the_panda(qd: np.ndarray) -> None:
    from mintorque.robots.urdf import PANDA_Q0_DEG, panda

    arm = panda()
    q = np.radians(PANDA_Q0_DEG) + 0.1 * qd
    ref = TaskReference(arm.f(q), *np.random.default_rng(1).normal(size=(3, 3)))
    scheme = Scheme("MBP", gravity_compensation=True)
    want = scheme.step(arm, q, qd, ref)
    got = pinocchio_mbp_step(
        arm.model,
        arm.model.createData(),
        arm.frame,
        q,
        qd,
        ref,
        scheme,
        axes=(0, 1, 2),
    )
    for a, b in zip(got, (want.qdd, want.tau), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-8, atol=1e-8 * (1 + np.abs(b).max()))


def test_pinocchio_arm_runs_a_scheme() -> None:
    """Any Robot works in the reference loop: the seed's MBP run through Pinocchio's terms."""
    from mintorque import LineTask, simulate

    arm = PlanarArm.seed()
    q0 = np.radians([-45.0, 135.0, -135.0])
    task = LineTask.seed("short", arm.f(q0))
    a = simulate(arm, task, Scheme("MBP"), q0).metrics()
    b = simulate(PinocchioArm.from_planar(arm), task, Scheme("MBP"), q0).metrics()
    for key, value in a.items():
        assert b[key] == pytest.approx(value, rel=1e-9, abs=0, nan_ok=True), key
