"""Each scheme's substitutions against the seed's explicit formulas, and the identities between them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mintorque import LineTask, PlanarArm, Scheme, TaskReference, simulate
from mintorque.exceptions import ConfigError
from mintorque.experiment import build, parse_config
from mintorque.robots.base import Array
from mintorque.schemes import CLOSED_FORM, solve
from strategies import arm_states, regular_angles, speeds

INSTANT = ("MTN", "MTIWN", "MTSIWN")
PREVIEW = {"MBP": "MTN", "MBIWP": "MTIWN", "MBSIWP": "MTSIWN"}


def reference(m: int, seed: int = 0) -> TaskReference:
    rng = np.random.default_rng(seed)
    return TaskReference(rng.normal(size=m), rng.normal(size=m), rng.normal(size=m), rng.normal(size=m))


@pytest.mark.parametrize("name", INSTANT)
@given(q=regular_angles(), qd=speeds(3), d=st.sampled_from([0.0, 10.0]))
def test_instantaneous_substitutions(name: str, q: Array, qd: Array, d: float) -> None:
    """MTN: Q = M², r = M n; MTIWN: Q = M, r = n; MTSIWN: Q = I, r = M⁻¹ n (n damped: S → S + dM)."""
    arm = PlanarArm.seed()
    M = arm.M(q)
    n = (arm.S(q, qd) + d * M) @ qd + arm.g(q)
    expected = {
        "MTN": (M @ M, M @ n),
        "MTIWN": (M, n),
        "MTSIWN": (np.eye(3), np.linalg.solve(M, n)),
    }[name]
    p = Scheme(name, damping=d).problem(arm, q, qd, reference(2))
    np.testing.assert_allclose(p.Q, expected[0], rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(p.r, expected[1], rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(p.A, arm.J(q))


def seed_preview_blocks(
    name: str, arm: PlanarArm, q: Array, qd: Array, d: float, T: float, wk: float, wk1: float
):
    """The seed's slides: Q and r of MBP, MBIWP and MBSIWP written out block by block."""
    qp = q + qd * T
    Mk, Mp = arm.M(q), arm.M(qp)
    Sk, Sp = arm.S(q, qd) + d * Mk, arm.S(qp, qd) + d * Mp
    nk, np_ = Sk @ qd + arm.g(q), Sp @ qd + arm.g(qp)
    I = np.eye(arm.n)
    if name == "MBP":
        Q11 = wk * Mk @ Mk + wk1 * T**2 * Sp.T @ Sp
        Q12 = wk1 * T * Sp.T @ Mp
        Q22 = wk1 * Mp @ Mp
        r1 = wk * Mk @ nk + wk1 * T * Sp.T @ np_
        r2 = wk1 * Mp @ np_
    elif name == "MBIWP":
        Mpi = np.linalg.inv(Mp)
        Q11 = wk * Mk + wk1 * T**2 * Sp.T @ Mpi @ Sp
        Q12 = wk1 * T * Sp.T
        Q22 = wk1 * Mp
        r1 = wk * nk + wk1 * T * Sp.T @ Mpi @ np_
        r2 = wk1 * np_
    else:
        Mpi = np.linalg.inv(Mp)
        Q11 = wk * I + wk1 * T**2 * Sp.T @ Mpi @ Mpi @ Sp
        Q12 = wk1 * T * Sp.T @ Mpi
        Q22 = wk1 * I
        r1 = wk * np.linalg.solve(Mk, nk) + wk1 * T * Sp.T @ Mpi @ Mpi @ np_
        r2 = wk1 * Mpi @ np_
    return np.block([[Q11, Q12], [Q12.T, Q22]]), np.concatenate((r1, r2))


@pytest.mark.parametrize("name", list(PREVIEW))
@given(
    q=regular_angles(),
    qd=speeds(3),
    d=st.sampled_from([0.0, 10.0]),
    p=st.integers(1, 200),
    w=st.tuples(st.floats(0.1, 2.0), st.floats(0.1, 2.0)),
)
def test_preview_substitutions(name: str, q: Array, qd: Array, d: float, p: int, w: tuple) -> None:
    arm = PlanarArm.seed()
    scheme = Scheme(name, damping=d, preview=p, weights=w)
    T = scheme.horizon
    ref = reference(2)
    prob = scheme.problem(arm, q, qd, ref)
    Q, r = seed_preview_blocks(name, arm, q, qd, d, T, *w)
    scale = max(1.0, np.abs(Q).max())
    np.testing.assert_allclose(prob.Q, Q, rtol=1e-9, atol=1e-10 * scale)
    np.testing.assert_allclose(prob.r, r, rtol=1e-9, atol=1e-9 * max(1.0, np.abs(r).max()))
    J, Jp = arm.J(q), arm.J(q + qd * T)
    np.testing.assert_allclose(prob.A, np.block([[J, 0 * J], [Jp - J, Jp]]), atol=1e-14)
    b_k = ref.xdd + (ref.xd - J @ qd) + 10 * (ref.x - arm.f(q)) - arm.h(q, qd)
    np.testing.assert_allclose(prob.b, np.concatenate((b_k, ref.xdd_preview - (Jp - J) @ qd / T)), atol=1e-9)


@pytest.mark.parametrize("name", list(PREVIEW))
@given(state=arm_states(), d=st.sampled_from([0.0, 3.0]))
def test_preview_with_vanishing_next_weight_is_instantaneous(name: str, state: tuple, d: float) -> None:
    """ω_{k+1} → 0: the preview scheme's q̈_k tends to its instantaneous scheme's, as O(ω_{k+1})."""
    arm, q, qd = state
    # near a singularity the limit holds but the conditioning hides it
    assume(np.linalg.svd(arm.J(q), compute_uv=False)[-1] >= 1e-2)
    ref = reference(2, seed=1)
    instant = Scheme(PREVIEW[name], damping=d).step(arm, q, qd, ref).qdd
    gaps = []
    for w in (1e-6, 1e-8):
        preview = Scheme(name, damping=d, weights=(1.0, w)).step(arm, q, qd, ref).qdd
        gaps.append(np.abs(preview - instant).max())
    scale = 1.0 + np.abs(instant).max()
    assert gaps[1] <= 1e-4 * scale
    assert gaps[1] <= 0.05 * gaps[0] + 1e-9 * scale  # shrinks with ω_{k+1}


class ShiftedCoriolis(PlanarArm):
    """The same arm with S replaced by S + dM: what damping substitutes."""

    shift: float = 0.0

    def S(self, q: Array, qd: Array) -> Array:
        return super().S(q, qd) + self.shift * self.M(q)


@pytest.mark.parametrize("name", list(CLOSED_FORM))
@given(q=regular_angles(), qd=speeds(3), d=st.floats(0.5, 20.0))
def test_damping_is_the_substitution_S_to_S_plus_DM(name: str, q: Array, qd: Array, d: float) -> None:
    arm = PlanarArm.seed()
    shifted = ShiftedCoriolis(arm.masses, arm.lengths, torque_limits=arm.torque_limits)
    object.__setattr__(shifted, "shift", d)
    ref = reference(2)
    damped = Scheme(name, damping=d).problem(arm, q, qd, ref)
    substituted = Scheme(name, damping=0.0).problem(shifted, q, qd, ref)
    for a, b in ((damped.Q, substituted.Q), (damped.r, substituted.r), (damped.A, substituted.A)):
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-9)


#: τmax − τmin of the paper's limits ±54, ±24, ±6 N·m
PAPER_SPAN = 2 * np.array([54.0, 24.0, 6.0])
PAPER_WB = (PAPER_SPAN.min() / PAPER_SPAN) ** 2
#: the seed's instantaneous objectives ½ q̈ᵀ Q q̈ + rᵀ q̈ from M and e = S q̇ + g + d M q̇
INSTANT_OBJECTIVES = {
    "MTN": lambda M, e: (M @ M, M @ e),
    "MTIWN": lambda M, e: (M, e),
    "MTSIWN": lambda M, e: (np.eye(len(e)), np.linalg.solve(M, e)),
    # W_B = diag((s_min / s_i)²), s = 2 τmax
    "MTNB": lambda M, e: (M @ np.diag(PAPER_WB) @ M, M @ (PAPER_WB * e)),
}


@pytest.mark.parametrize("name", list(INSTANT_OBJECTIVES))
@given(q=regular_angles(), qd=speeds(3), d=st.sampled_from([0.0, 2.5]))
def test_instantaneous_objectives_are_the_seeds(name: str, q: Array, qd: Array, d: float) -> None:
    """d = 0 is the seed's undamped objective, and d > 0 measures the torque from −d M q̇."""
    arm = PlanarArm.seed()
    M, e = arm.M(q), arm.S(q, qd) @ qd + arm.g(q) + d * arm.M(q) @ qd
    Q, r = INSTANT_OBJECTIVES[name](M, e)
    problem = Scheme(name, damping=d).problem(arm, q, qd, reference(2))
    np.testing.assert_allclose(problem.Q, Q, rtol=1e-12, atol=1e-12 * np.abs(Q).max())
    np.testing.assert_allclose(problem.r, r, rtol=1e-10, atol=1e-10 * (1 + np.abs(r).max()))


@pytest.mark.parametrize("name", list(CLOSED_FORM))
@given(q=regular_angles(), qd=speeds(3))
def test_damping_is_continuous_at_zero(name: str, q: Array, qd: Array) -> None:
    arm = PlanarArm.seed()
    ref = reference(2)
    with_zero = Scheme(name, damping=0.0).step(arm, q, qd, ref)
    # a tiny damping moves the answer continuously away from no damping
    tiny = Scheme(name, damping=1e-9).step(arm, q, qd, ref)
    np.testing.assert_allclose(tiny.qdd, with_zero.qdd, atol=1e-6 * (1 + np.abs(with_zero.qdd).max()))


@pytest.mark.parametrize("name", list(CLOSED_FORM))
@given(q=regular_angles(), qd=speeds(3))
def test_step_meets_the_task_and_returns_the_real_torque(name: str, q: Array, qd: Array) -> None:
    arm = PlanarArm.seed()
    assume(np.linalg.svd(arm.J(q), compute_uv=False)[-1] >= 1e-2)
    scheme = Scheme(name, damping=10.0)
    ref = reference(2)
    step = scheme.step(arm, q, qd, ref)
    b_k = scheme.task_rhs(arm, q, qd, ref)
    np.testing.assert_allclose(arm.J(q) @ step.qdd, b_k, atol=1e-8 * (1 + np.abs(b_k).max()))
    np.testing.assert_allclose(step.tau, arm.M(q) @ step.qdd + arm.S(q, qd) @ qd + arm.g(q), atol=1e-9)
    z = solve(scheme.problem(arm, q, qd, ref))
    np.testing.assert_array_equal(step.qdd, z[:3])


def test_scheme_is_a_value() -> None:
    s = Scheme("mbp", damping=10)
    assert s.method == "MBP"
    assert dataclasses.replace(s, damping=0).damping == 0
    assert Scheme("MTN").window_steps == 0 and Scheme("MBP").window_steps == 100
    assert Scheme("MTN").previewed == 0 and Scheme("MBP").previewed == 1 == Scheme("MBP").preview_steps
    assert Scheme("MBP", preview_steps=4).previewed == 4 and Scheme("MTN", preview_steps=4).previewed == 0


# ------------------------------------------------------------------- the torque-range weighting
@pytest.mark.slow  # a second or more
@pytest.mark.parametrize(("ranged", "plain"), [("MTNB", "MTN"), ("MBPB", "MBP")])
@pytest.mark.parametrize("d", [0.0, 10.0])
def test_equal_torque_ranges_make_the_range_weighted_scheme_the_unweighted_one(
    ranged: str, plain: str, d: float
) -> None:
    """W_B = I when every range is the same (and τ_c = 0): the same run as W = I, on both engines,
    also bounded (where the task is relaxed: the limits are tight); unequal ranges give another."""
    from mintorque.runner import compiled_simulator, reference_simulator

    keys = ("torque_norm_sq_integral", "final_joint_speed", "peak_torque_norm", "work", "peak_tracking_error")
    for bounded in (False, True):
        control = {"damping": d, "bounded": bounded}
        ranged_run, plain_run = (
            build(parse_config({"robot": {"torque_limits": [20.0] * 3}, "control": {**control, "method": m}}))
            for m in (ranged, plain)
        )
        for engine in (reference_simulator, compiled_simulator):
            a, b = engine(ranged_run).results(), engine(plain_run).results()
            for key in keys:
                assert a[key] == pytest.approx(b[key], rel=1e-9), (bounded, engine.__name__, key)
            assert a.get("relaxed_steps") == b.get("relaxed_steps")
    assert b["relaxed_steps"] > 0  # the bounded comparison reaches the relaxed stages
    q0 = np.radians([-45.0, 135.0, -135.0])
    task = LineTask.seed("long", PlanarArm.seed().f(q0))
    paper = PlanarArm.seed()
    other = simulate(paper, task, Scheme(ranged, damping=d), q0).metrics()["torque_norm_sq_integral"]
    assert other != pytest.approx(
        simulate(paper, task, Scheme(plain, damping=d), q0).metrics()["torque_norm_sq_integral"]
    )


@pytest.mark.parametrize("name", ["MTNB", "MBPB"])
@given(
    q=regular_angles(),
    qd=speeds(3),
    d=st.sampled_from([0.0, 10.0]),
    z=arrays(np.float64, 12, elements=st.floats(-5, 5)),
)
def test_range_weighted_objective_is_the_weighted_torque_norm(
    name: str, q: Array, qd: Array, d: float, z: Array
) -> None:
    """½ zᵀ Q z + rᵀ z is ½ Σ_j ω_j ‖τ_j(z)‖²_{W_B} up to a constant, τ_j from the model itself: τ_k =
    M q̈_k + S q̇ + g + d M q̇ and, previewed at q₊ = q + q̇ T with S₊ at q̇, τ_k+1 = M₊ q̈_k+1 +
    (S₊ + d M₊)(q̇ + T q̈_k) + g₊; W_B = diag((s_min / s_i)²). And the step is its constrained
    minimum: the task holds and the gradient lies in the row space of A."""
    arm = PlanarArm.seed()
    assume(np.linalg.svd(arm.J(q), compute_uv=False)[-1] >= 1e-2)
    scheme = Scheme(name, damping=d, preview=50, weights=(0.7, 1.3))
    problem = scheme.problem(arm, q, qd, reference(2))
    n, T = arm.n, scheme.horizon

    def value(v: Array) -> float:
        tau = [arm.M(q) @ v[:n] + (arm.S(q, qd) + d * arm.M(q)) @ qd + arm.g(q)]
        if scheme.info.preview:
            qp = q + qd * T
            Sd = arm.S(qp, qd) + d * arm.M(qp)
            tau.append(arm.M(qp) @ v[n:] + Sd @ (qd + T * v[:n]) + arm.g(qp))
        return 0.5 * sum(w * float(t @ (PAPER_WB * t)) for w, t in zip(scheme.weights, tau, strict=False))

    def model(v: Array) -> float:
        return float(0.5 * v @ problem.Q @ v + problem.r @ v)

    size = problem.Q.shape[0]
    a, zero = z[:size], np.zeros(size)
    assert model(a) - model(zero) == pytest.approx(value(a) - value(zero), rel=1e-9, abs=1e-9)
    step = solve(problem)
    np.testing.assert_allclose(problem.A @ step, problem.b, atol=1e-8 * (1 + np.abs(problem.b).max()))
    gradient = problem.Q @ step + problem.r
    multipliers = np.linalg.lstsq(problem.A.T, gradient, rcond=None)[0]
    assert np.abs(gradient - problem.A.T @ multipliers).max() <= 1e-8 * (1 + np.abs(gradient).max())


def test_range_weighting_needs_torque_limits() -> None:
    arm = dataclasses.replace(PlanarArm.seed(), torque_limits=None)
    with pytest.raises(
        ConfigError, match=r"MTNB weights each torque by its range and needs robot\.torque_limits"
    ):
        Scheme("MTNB").step(arm, np.radians([-45.0, 135.0, -135.0]), np.zeros(3), reference(2))
    with pytest.raises(ConfigError, match=r"^control\.method: MBPB"):
        build(parse_config({"robot": {"torque_limits": "none"}, "control": {"method": "MBPB"}}))
