"""The planar model against the seed's closed form, finite differences and a second derivation."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mintorque import PlanarArm
from mintorque.robots.base import Robot, matvec
from strategies import angles, arm_states, arms, speeds

EPS = 1e-6


def seed_M(q: np.ndarray, m: float = 10.0, l: float = 1.0) -> np.ndarray:
    """The seed's closed-form inertia matrix of the 3R arm of uniform rods."""
    c2, c3, c23 = np.cos(q[1]), np.cos(q[2]), np.cos(q[1] + q[2])
    M11 = 4 + 3 * c2 + c3 + c23
    M12 = 5 / 3 + 1.5 * c2 + c3 + 0.5 * c23
    M13 = 1 / 3 + 0.5 * (c3 + c23)
    M22 = 5 / 3 + c3
    M23 = 1 / 3 + 0.5 * c3
    return m * l**2 * np.array([[M11, M12, M13], [M12, M22, M23], [M13, M23, 1 / 3]])


@given(angles(3))
def test_M_is_the_seed_closed_form(q: np.ndarray) -> None:
    np.testing.assert_allclose(PlanarArm.seed().M(q), seed_M(q), atol=1e-12)


@given(arm_states())
def test_M_symmetric_positive_definite(state: tuple) -> None:
    arm, q, _ = state
    M = arm.M(q)
    np.testing.assert_allclose(M, M.T, atol=1e-12)
    assert np.linalg.eigvalsh(M).min() > 0


@given(arm_states())
def test_M_from_kinetic_energy(state: tuple) -> None:
    """½ q̇ᵀ M q̇ equals the kinetic energy summed link by link from finite-difference velocities."""
    arm, q, qd = state
    energy = 0.0
    for i in range(arm.n):
        # centre of mass of link i: joint i plus c_i along the link
        def com(qq: np.ndarray, i: int = i) -> np.ndarray:
            p = arm.joint_positions(qq)
            direction = (p[i + 1] - p[i]) / arm.lengths[i]
            return p[i] + arm.com[i] * direction

        v = (com(q + EPS * qd) - com(q - EPS * qd)) / (2 * EPS)
        omega = qd[: i + 1].sum()
        energy += 0.5 * arm.masses[i] * v @ v + 0.5 * arm.inertias[i] * omega**2
    np.testing.assert_allclose(0.5 * qd @ arm.M(q) @ qd, energy, rtol=1e-7, atol=1e-8)


@given(arm_states())
def test_dM_against_finite_differences(state: tuple) -> None:
    arm, q, _ = state
    dM = arm.dM(q)
    for c in range(arm.n):
        e = np.zeros(arm.n)
        e[c] = EPS
        fd = (arm.M(q + e) - arm.M(q - e)) / (2 * EPS)
        np.testing.assert_allclose(dM[:, :, c], fd, atol=1e-6)


@given(arm_states())
def test_Mdot_minus_2S_is_skew(state: tuple) -> None:
    arm, q, qd = state
    Mdot = (arm.M(q + EPS * qd) - arm.M(q - EPS * qd)) / (2 * EPS)
    N = Mdot - 2 * arm.S(q, qd)
    np.testing.assert_allclose(N, -N.T, atol=1e-6)


@given(arm_states())
def test_S_qd_is_the_lagrangian_coriolis_term(state: tuple) -> None:
    """S q̇ = Ṁ q̇ − ½ ∂(q̇ᵀ M q̇)/∂q, from finite differences of M."""
    arm, q, qd = state
    Mdot = (arm.M(q + EPS * qd) - arm.M(q - EPS * qd)) / (2 * EPS)
    grad = np.empty(arm.n)
    for i in range(arm.n):
        e = np.zeros(arm.n)
        e[i] = EPS
        grad[i] = (qd @ arm.M(q + e) @ qd - qd @ arm.M(q - e) @ qd) / (2 * EPS)
    np.testing.assert_allclose(arm.S(q, qd) @ qd, Mdot @ qd - 0.5 * grad, atol=1e-6)


@given(arm_states())
def test_S_is_sum_of_m_Jt_Jdot(state: tuple) -> None:
    """For point masses and planar rotations the Christoffel S equals Σ_i m_i J_ciᵀ J̇_ci."""
    arm, q, qd = state
    Jc = arm._point_jacobians(q)[: arm.n]
    Jc_dot = (arm._point_jacobians(q + EPS * qd)[: arm.n] - arm._point_jacobians(q - EPS * qd)[: arm.n]) / (
        2 * EPS
    )
    S = np.einsum("i,idk,idl->kl", np.asarray(arm.masses), Jc, Jc_dot)
    np.testing.assert_allclose(arm.S(q, qd), S, atol=1e-6)


@given(arm_states())
def test_J_and_h_against_finite_differences(state: tuple) -> None:
    arm, q, qd = state
    J_fd = np.column_stack([(arm.f(q + EPS * e) - arm.f(q - EPS * e)) / (2 * EPS) for e in np.eye(arm.n)])
    np.testing.assert_allclose(arm.J(q), J_fd, atol=1e-8)
    Jdot = (arm.J(q + EPS * qd) - arm.J(q - EPS * qd)) / (2 * EPS)
    np.testing.assert_allclose(arm.h(q, qd), Jdot @ qd, atol=1e-6)


@given(arm_states())
def test_g_is_the_gradient_of_potential_energy(state: tuple) -> None:
    arm, q, _ = state
    g0 = np.asarray(arm.gravity_vector)

    def potential(qq: np.ndarray) -> float:
        p = arm.joint_positions(qq)
        coms = [p[i] + arm.com[i] * (p[i + 1] - p[i]) / arm.lengths[i] for i in range(arm.n)]
        return -sum(m * g0 @ c for m, c in zip(arm.masses, coms, strict=True))

    grad = [(potential(q + EPS * e) - potential(q - EPS * e)) / (2 * EPS) for e in np.eye(arm.n)]
    np.testing.assert_allclose(arm.g(q), grad, atol=1e-6)


@given(speeds(3), angles(3))
def test_end_effector_is_last_joint_position(qd: np.ndarray, q: np.ndarray) -> None:
    arm = PlanarArm.seed()
    np.testing.assert_allclose(arm.joint_positions(q)[-1], arm.f(q), atol=1e-12)


def test_seed_start_position(arm: PlanarArm, q0: np.ndarray) -> None:
    np.testing.assert_allclose(arm.f(q0), [np.sqrt(2), 1 - np.sqrt(2)], atol=1e-12)


@given(arms(), st.integers(1, 6), st.data())
def test_a_stack_of_states_gives_each_states_model(arm: PlanarArm, K: int, data: st.DataObject) -> None:
    """M, dM, S, g, f, J, h, τ and n of K × n states are those of each state, row by row (a single
    state gives a single state's values, with no stack axis)."""
    values = st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)
    q, qd, qdd = (data.draw(arrays(np.float64, (K, arm.n), elements=values)) for _ in range(3))
    quantities = {
        "M": (arm.M, (q,)),
        "dM": (arm.dM, (q,)),
        "S": (arm.S, (q, qd)),
        "g": (arm.g, (q,)),
        "f": (arm.f, (q,)),
        "J": (arm.J, (q,)),
        "h": (arm.h, (q, qd)),
        "tau": (arm.tau, (q, qd, qdd)),
        "n": (arm.n_vec, (q, qd)),
    }
    for name, (quantity, series) in quantities.items():
        stacked = quantity(*series)
        each = np.array([quantity(*state) for state in zip(*series, strict=True)])
        assert stacked.shape == each.shape, name
        np.testing.assert_allclose(stacked, each, rtol=1e-13, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(arm.along(quantity, *series), each, rtol=1e-13, atol=1e-12, err_msg=name)


def test_along_calls_a_model_that_does_not_stack_once_per_sample() -> None:
    """A robot whose model takes one state at a time (`stacks` false) is evaluated sample by sample."""

    class OneAtATime(PlanarArm):
        stacks = False
        calls = 0

        def g(self, q: np.ndarray) -> np.ndarray:
            assert q.ndim == 1
            type(self).calls += 1
            return super().g(q)

    arm = OneAtATime.uniform(3, gravity_vector=(0.0, -9.81))
    q = np.random.default_rng(1).normal(size=(7, 3))
    assert isinstance(arm, Robot)
    np.testing.assert_allclose(
        arm.along(arm.g, q), PlanarArm.uniform(3, gravity_vector=(0.0, -9.81)).g(q), rtol=1e-14
    )
    assert OneAtATime.calls == 7


def test_matvec_multiplies_each_matrix_of_a_stack_by_its_own_vector() -> None:
    rng = np.random.default_rng(2)
    A, x = rng.normal(size=(4, 2, 3)), rng.normal(size=(4, 3))
    np.testing.assert_allclose(matvec(A, x), [A[k] @ x[k] for k in range(4)], rtol=1e-14)
    np.testing.assert_array_equal(matvec(A[0], x[0]), A[0] @ x[0])
