"""The symbolic model of a revolute/prismatic chain (CasADi) against Pinocchio on URDF and random arms."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mintorque import PlanarArm
from mintorque.fast.chain import PRISMATIC, chain_record
from mintorque.optimum import SymbolicArm, symbolic_arm, symbolic_chain, symbolic_model
from mintorque.robots.pinocchio import PinocchioArm
from mintorque.robots.urdf import panda
from test_chain import random_chain

TOL = 1e-9
ARMS = {
    "panda": lambda: panda(),
    "panda-planar": lambda: panda(task="planar"),
    "seed-3R": lambda: PinocchioArm.from_planar(PlanarArm.seed()),
    # seed 2: three of the seven joints prismatic, on random axes and placements
    "prismatic-chain": lambda: random_chain(2, 7),
    # seed 0: a tree of eight joints, three prismatic, the task on two rows
    "tree": lambda: random_chain(0, 8, tree=True, axes=(0, 2)),
}


@pytest.fixture(scope="module")
def models() -> dict[str, tuple[PinocchioArm, SymbolicArm]]:
    """Every arm and its symbolic model, built once."""
    arms = {name: make() for name, make in ARMS.items()}
    return {name: (arm, symbolic_chain(arm)) for name, arm in arms.items()}


def _state(n: int, seed: int, speed: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, n), speed * rng.normal(size=n), 5.0 * rng.normal(size=n)


def _close(got: ca.DM, want: np.ndarray, name: str) -> None:
    want = np.asarray(want, dtype=float)
    got_array = np.array(got, dtype=float).reshape(want.shape)
    scale = max(1.0, float(np.abs(want).max()))
    np.testing.assert_allclose(got_array, want, rtol=TOL, atol=TOL * scale, err_msg=name)


def test_the_random_arms_have_prismatic_joints(models: dict) -> None:
    for name in ("prismatic-chain", "tree"):
        assert PRISMATIC in chain_record(models[name][0]).kind, name
    assert any(p >= 0 and list(chain_record(models["tree"][0]).parent).count(p) > 1 for p in range(8))


@pytest.mark.parametrize("name", list(ARMS))
@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), speed=st.sampled_from([0.0, 1.0, 10.0]))
def test_terms_equal_pinocchio(models: dict, name: str, seed: int, speed: float) -> None:
    arm, model = models[name]
    q, qd, qdd = _state(arm.n, seed, speed)
    _close(model.M(q), arm.M(q), "M")
    _close(model.g(q), arm.g(q), "g")
    _close(model.Sqd(q, qd), arm.S(q, qd) @ qd, "Sqd")
    _close(model.S(q, qd), arm.S(q, qd), "S")
    _close(model.tau(q, qd, qdd), arm.tau(q, qd, qdd), "tau")
    _close(model.f(q), arm.f(q), "f")
    _close(model.J(q), arm.J(q), "J")
    _close(model.h(q, qd), arm.h(q, qd), "h")


@pytest.mark.parametrize("name", list(ARMS))
def test_S_is_the_christoffel_factorisation(models: dict, name: str) -> None:
    """Ṁ = S + Sᵀ (Ṁ = ∂M/∂q · q̇ by forward differentiation, and by central differences), and
    S(q, u) v = S(q, v) u (Γ_ijk = Γ_ikj)."""
    arm, model = models[name]
    n = arm.n
    q_sym, qd_sym = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    M_dot = ca.Function("M_dot", [q_sym, qd_sym], [ca.jtimes(model.M(q_sym), q_sym, qd_sym)])
    rng = np.random.default_rng(11)
    for _ in range(5):
        q, u, v = rng.uniform(-np.pi, np.pi, n), rng.normal(size=n), rng.normal(size=n)
        S = np.array(model.S(q, u))
        _close(S + S.T, np.array(M_dot(q, u)), "M_dot")
        eps = 1e-6
        central = (np.array(model.M(q + eps * u)) - np.array(model.M(q - eps * u))) / (2 * eps)
        np.testing.assert_allclose(S + S.T, central, atol=1e-6 * max(1.0, np.abs(central).max()))
        _close(np.array(model.S(q, u)) @ v, np.array(model.S(q, v)) @ u, "S(q, u) v")


def test_the_seed_arm_equals_the_planar_model(models: dict) -> None:
    """The chain model of the seed arm's Pinocchio model and `symbolic_arm` of the arm itself."""
    planar = symbolic_arm(PlanarArm.seed())
    chain = models["seed-3R"][1]
    rng = np.random.default_rng(3)
    for _ in range(10):
        q, qd, qdd = _state(3, int(rng.integers(2**32)), 3.0)
        for name, args in {"M": (q,), "g": (q,), "S": (q, qd), "tau": (q, qd, qdd), "h": (q, qd)}.items():
            _close(getattr(chain, name)(*args), np.array(getattr(planar, name)(*args)), name)


def test_a_pose_task_is_refused() -> None:
    with pytest.raises(TypeError, match="position tasks only"):
        symbolic_chain(panda("pose"))


def test_symbolic_model_dispatches_on_the_robot(models: dict) -> None:
    planar = PlanarArm.seed()
    q = np.array([0.3, -0.2, 0.5])
    np.testing.assert_allclose(np.array(symbolic_model(planar).tau(q, q, q)).ravel(), planar.tau(q, q, q))
    arm = models["seed-3R"][0]
    model = symbolic_model(arm)
    assert model.n == 3
    _close(model.tau(q, q, q), arm.tau(q, q, q), "tau")
    with pytest.raises(TypeError, match="no symbolic model"):
        symbolic_model(object())  # type: ignore[arg-type]
