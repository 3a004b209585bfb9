"""The symbolic model of a revolute/prismatic chain (CasADi) against Pinocchio on URDF and random arms."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from mintorque import PlanarArm
from mintorque.fast.chain import PRISMATIC, chain_record
from mintorque.optimum import SymbolicArm, symbolic_arm, symbolic_chain, symbolic_model
from mintorque.optimum.chain_model import LOG_SERIES_BELOW, error_parameters, so3_log
from mintorque.robots.pinocchio import POSE_AXES, PinocchioArm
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
POSE_ARMS = {
    "panda-pose": lambda: panda("pose"),
    "prismatic-chain-pose": lambda: random_chain(2, 7, axes=POSE_AXES),
    # the frame on one branch of the tree: the joints of the other branches turn it not at all
    "tree-pose": lambda: random_chain(0, 8, tree=True, axes=POSE_AXES),
}


@pytest.fixture(scope="module")
def models() -> dict[str, tuple[PinocchioArm, SymbolicArm]]:
    """Every arm and its symbolic model, built once."""
    arms = {name: make() for name, make in ARMS.items()}
    return {name: (arm, symbolic_chain(arm)) for name, arm in arms.items()}


@pytest.fixture(scope="module")
def pose_models() -> dict[str, tuple[PinocchioArm, SymbolicArm]]:
    """Every pose arm and its symbolic model, built once."""
    arms = {name: make() for name, make in POSE_ARMS.items()}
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


# ------------------------------------------------------------------------------------ pose tasks
def test_the_pose_tree_has_joints_off_the_frames_path(pose_models: dict) -> None:
    record = chain_record(pose_models["tree-pose"][0])
    path, joint = set(), int(record.frame_joint)
    while joint >= 0:
        path.add(joint)
        joint = int(record.parent[joint])
    assert len(path) < len(record.parent)
    assert PRISMATIC in chain_record(pose_models["prismatic-chain-pose"][0]).kind


@pytest.mark.parametrize("name", list(POSE_ARMS))
@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), speed=st.sampled_from([0.0, 1.0, 10.0]))
def test_pose_terms_equal_pinocchio(pose_models: dict, name: str, seed: int, speed: float) -> None:
    """f is the frame's position; J (6 rows: ∂p/∂q, then the world joint axes of the frame's path)
    and h = J̇ q̇ (the classical linear and the angular acceleration) are Pinocchio's."""
    arm, model = pose_models[name]
    q, qd, qdd = _state(arm.n, seed, speed)
    _close(model.f(q), arm.f(q)[:3], "f")
    _close(model.J(q), arm.J(q), "J")
    _close(model.h(q, qd), arm.h(q, qd), "h")
    _close(model.tau(q, qd, qdd), arm.tau(q, qd, qdd), "tau")


def _rotated(r: np.ndarray, turn: np.ndarray) -> np.ndarray:
    """The rotation vector of exp(turn) exp(r)."""
    return (Rotation.from_rotvec(turn) * Rotation.from_rotvec(r)).as_rotvec()


@pytest.mark.parametrize("name", list(POSE_ARMS))
def test_pose_error_equals_the_robots_task_error(pose_models: dict, name: str) -> None:
    """error(q, (p_d, vec R_d)) = (p_d − p, log(R_d Rᵀ)), Pinocchio's `task_error`, for desired
    orientations from 10⁻⁹ rad to 3.1 rad away from the frame's, on both sides of the series'
    threshold (θ = acos(1 − LOG_SERIES_BELOW))."""
    arm, model = pose_models[name]
    rng = np.random.default_rng(5)
    threshold = np.arccos(1 - LOG_SERIES_BELOW)
    angles = [1e-9, 1e-6, 1e-3, 1e-2, threshold * (1 - 1e-9), threshold * (1 + 1e-9), 0.5, 1.5, 2.5, 3.1]
    for _ in range(4):
        q = rng.uniform(-np.pi, np.pi, arm.n)
        x = arm.f(q)
        for angle in angles:
            axis = rng.normal(size=3)
            turn = angle * axis / np.linalg.norm(axis)
            x_d = np.concatenate((x[:3] + 0.05 * rng.normal(size=3), _rotated(x[3:], turn)))
            parameter = error_parameters(arm, x_d[None])[0]
            want = arm.task_error(q, x_d)
            _close(model.error(q, parameter), want, f"error at {angle} rad")
            np.testing.assert_allclose(np.linalg.norm(want[3:]), angle, rtol=1e-6, atol=1e-12)


@pytest.mark.parametrize("name", list(POSE_ARMS))
def test_pose_error_vanishes_at_the_frame_with_finite_derivatives(pose_models: dict, name: str) -> None:
    """At x_d = f(q) the error is zero (to the round-off of r = log R and exp(r) back) and its
    first and second derivatives are finite: the series branch, not the exact form's 0/0."""
    arm, model = pose_models[name]
    q_sym = ca.SX.sym("q", arm.n)
    rng = np.random.default_rng(8)
    for _ in range(4):
        q = rng.uniform(-np.pi, np.pi, arm.n)
        parameter = ca.DM(error_parameters(arm, arm.f(q)[None])[0])
        e = model.error(q_sym, parameter)
        weights = ca.DM(rng.normal(size=6))
        derivatives = ca.Function(
            "d", [q_sym], [e, ca.jacobian(e, q_sym), ca.hessian(ca.dot(weights, e), q_sym)[0]]
        )
        value, jacobian, hessian = (np.array(v) for v in derivatives(q))
        assert np.abs(value).max() < 1e-10
        np.testing.assert_allclose(value.ravel(), arm.task_error(q, arm.f(q)), atol=1e-14)
        assert np.all(np.isfinite(jacobian)) and np.all(np.isfinite(hessian))
        # at e = 0, ė = −J q̇ (the frame Jacobian, both the position's and the orientation's rows)
        np.testing.assert_allclose(jacobian, -arm.J(q), atol=1e-9)


def test_so3_log_is_exact_with_its_derivatives_on_both_branches() -> None:
    """log(Rot(u, θ)) = θ u, d/dθ = u, d²/dθ² = 0, from θ = 0 (E = 1 exactly, c = 1) through the
    series' threshold to 3 rad."""
    theta = ca.SX.sym("theta")
    u = np.array([2.0, -1.0, 0.5]) / np.linalg.norm([2.0, -1.0, 0.5])
    skew = ca.DM([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    E = ca.DM.eye(3) + ca.sin(theta) * skew + (1 - ca.cos(theta)) * (skew @ skew)
    log = so3_log(E)
    first = ca.jacobian(log, theta)
    terms = ca.Function("log", [theta], [log, first, ca.jacobian(first, theta)])
    threshold = np.arccos(1 - LOG_SERIES_BELOW)
    for angle in [0.0, 1e-8, 1e-4, 0.1, threshold * (1 - 1e-12), threshold * (1 + 1e-12), 1.0, 2.0, 3.0]:
        value, slope, curvature = (np.array(v).ravel() for v in terms(angle))
        np.testing.assert_allclose(value, angle * u, rtol=1e-14, atol=1e-15, err_msg=f"{angle}")
        np.testing.assert_allclose(slope, u, atol=1e-12, err_msg=f"{angle}")
        np.testing.assert_allclose(curvature, 0.0, atol=1e-10, err_msg=f"{angle}")
    assert np.array(terms(0.0)[0]).tolist() == [[0.0], [0.0], [0.0]]  # exactly 0 at E = 1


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
