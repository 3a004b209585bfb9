"""The multi-step preview (MBP-N): its substitutions against the model's own torques and task
accelerations, N = 1 against the seed's preview, and the compiled path against the reference."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from commands import simulate_in_a_process
from mintorque import PlanarArm, Scheme, TaskReference, simulate
from mintorque.exceptions import ConfigError
from mintorque.experiment import build, parse_config
from mintorque.fast import simulate_fast
from mintorque.fast.batch import BatchControl, run_batch
from mintorque.fast.simulate import CompiledStep
from mintorque.robots.base import Array
from mintorque.schemes import solve
from strategies import arm_states

PREVIEWS = ("MBP", "MBIWP", "MBSIWP", "MBPB")


def _reference(m: int, N: int, seed: int) -> TaskReference:
    rng = np.random.default_rng(seed)
    ahead = rng.normal(size=m) if N == 1 else rng.normal(size=(N, m))
    return TaskReference(*rng.normal(size=(3, m)), ahead)


def _previewed(arm: PlanarArm, scheme: Scheme, q: Array, qd: Array, z: Array, T: float):
    """τ_j and the task acceleration residual of row block j for a decision z, from the model:
    q_j = q + j T q̇, q̇_j = q̇ + T Σ_{i<j} q̈_i, τ_j = M_j q̈_j + (S_j + dM_j) q̇_j + g_j and
    ẍ_j = J_j q̈_j + (J_j − J_j−1) q̇_j / T (J̇ by the backward difference of the extrapolation)."""
    n, N, d = arm.n, scheme.preview_steps, scheme.damping
    qdd = z.reshape(N + 1, n)
    torques, accels = [], []
    J_prev = arm.J(q)
    for j in range(1, N + 1):
        q_j = q + j * T * qd
        v = qd + T * qdd[:j].sum(axis=0)
        M_j = arm.M(q_j)
        torques.append(M_j @ qdd[j] + (arm.S(q_j, qd) + d * M_j) @ v + arm.g(q_j))
        J_j = arm.J(q_j)
        accels.append(J_j @ qdd[j] + (J_j - J_prev) @ v / T)
        J_prev = J_j
    return torques, accels


@pytest.mark.parametrize("name", ["MBP", "MBIWP", "MBSIWP"])
@given(
    state=arm_states(sizes=(3, 4)),
    N=st.integers(1, 5),
    p=st.integers(1, 120),
    d=st.sampled_from([0.0, 10.0]),
    seed=st.integers(0, 1000),
)
def test_the_substitutions_are_the_previewed_torques_and_task_rows(
    name: str, state: tuple, N: int, p: int, d: float, seed: int
) -> None:
    """For any z: A_j z − b_j = ẍ_j − ẍ_d(t + jT), and ½ zᵀQz + rᵀz = ½ Σ_j ω_j ‖τ_j‖²_{W_j} + const."""
    arm, q, qd = state
    m, n = arm.m, arm.n
    scheme = Scheme(name, damping=d, preview=p, preview_steps=N, weights=(1.0, 0.7))
    T = p * scheme.ts
    ref = _reference(m, N, seed)
    problem = scheme.problem(arm, q, qd, ref)
    assert problem.Q.shape == ((N + 1) * n,) * 2 and problem.A.shape == ((N + 1) * m, (N + 1) * n)
    rng = np.random.default_rng(seed)
    ahead = np.reshape(ref.xdd_preview, (N, m))
    costs = []
    for z in rng.normal(size=(2, (N + 1) * n)):
        torques, accels = _previewed(arm, scheme, q, qd, z, T)
        residual = problem.A @ z - problem.b
        scale = 1.0 + np.abs(problem.b).max() + np.abs(problem.A).max() * np.abs(z).max()
        for j in range(1, N + 1):
            np.testing.assert_allclose(
                residual[j * m : (j + 1) * m], accels[j - 1] - ahead[j - 1], atol=1e-9 * scale
            )
        tau0 = arm.M(q) @ z[:n] + (arm.S(q, qd) + d * arm.M(q)) @ qd + arm.g(q)
        W = [scheme.info.weighting.W(arm.M(q))] + [
            scheme.info.weighting.W(arm.M(q + j * T * qd)) for j in range(1, N + 1)
        ]
        value = 0.5 * tau0 @ W[0] @ tau0 + sum(0.5 * 0.7 * t @ W[j] @ t for j, t in enumerate(torques, 1))
        costs.append((problem.cost(z), value))
    (c1, v1), (c2, v2) = costs
    np.testing.assert_allclose(c1 - c2, v1 - v2, rtol=1e-7, atol=1e-7 * (1.0 + abs(v1) + abs(v2)))


@given(state=arm_states(sizes=(3,)), N=st.integers(1, 4), seed=st.integers(0, 1000))
def test_the_step_is_optimal(state: tuple, N: int, seed: int) -> None:
    """KKT: A z = b and Q z + r in the row space of A."""
    arm, q, qd = state
    sigma = np.linalg.svd(arm.J(q), compute_uv=False)
    assume(sigma[-1] >= 0.05 * sigma[0])
    problem = Scheme("MBIWP", preview_steps=N, preview=40).problem(arm, q, qd, _reference(arm.m, N, seed))
    z = solve(problem)
    np.testing.assert_allclose(problem.A @ z, problem.b, atol=1e-8 * (1.0 + np.abs(problem.b).max()))
    gradient = problem.Q @ z + problem.r
    multipliers = np.linalg.lstsq(problem.A.T, gradient, rcond=None)[0]
    np.testing.assert_allclose(
        problem.A.T @ multipliers, gradient, atol=1e-6 * (1.0 + np.abs(gradient).max())
    )


def _seed_preview(arm: PlanarArm, q: Array, qd: Array, ref: TaskReference, T: float):
    """SPEC's MBP, written out as the seed's slides write it: A, b, Q, r of z = (q̈_k, q̈_k+1)."""
    n = arm.n
    qp = q + qd * T
    M, J, Mp, Jp = arm.M(q), arm.J(q), arm.M(qp), arm.J(qp)
    Sp = arm.S(qp, qd)
    A = np.block([[J, np.zeros_like(J)], [Jp - J, Jp]])
    b_k = ref.xdd + 1.0 * (ref.xd - J @ qd) + 10.0 * (ref.x - arm.f(q)) - arm.h(q, qd)
    b = np.concatenate((b_k, ref.xdd_preview - (Jp - J) @ qd / T))
    Phi0, Phi1 = np.hstack((M, np.zeros((n, n)))), np.hstack((T * Sp, Mp))
    e0, e1 = arm.S(q, qd) @ qd + arm.g(q), Sp @ qd + arm.g(qp)
    return A, b, Phi0.T @ Phi0 + Phi1.T @ Phi1, Phi0.T @ e0 + Phi1.T @ e1


def test_one_step_is_the_seeds_preview() -> None:
    """N = 1 is MBP: the seed's (Q, r, A, b) written out as its slides write them."""
    arm = PlanarArm.seed()
    q0 = np.radians([-45.0, 135.0, -135.0])
    rng = np.random.default_rng(3)
    qd = rng.normal(size=3)
    ref = _reference(2, 1, 3)
    problem = Scheme("MBP", preview_steps=1).problem(arm, q0, qd, ref)
    A, b, Q, r = _seed_preview(arm, q0, qd, ref, 0.1)
    np.testing.assert_array_equal(problem.A, A)
    np.testing.assert_allclose(problem.b, b, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(problem.Q, Q, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(problem.r, r, rtol=1e-12, atol=1e-10)
    e = build(
        parse_config({"task": {"path": "short"}, "control": {"method": "MBP", "preview_steps": 1}}), "a"
    )
    assert e.scheme == Scheme("MBP")


@pytest.mark.parametrize("name", PREVIEWS)
@given(state=arm_states(sizes=(3, 5)), N=st.integers(2, 4), p=st.integers(1, 150), seed=st.integers(0, 1000))
def test_compiled_step_equals_reference_step(name: str, state: tuple, N: int, p: int, seed: int) -> None:
    arm, q, qd = state
    arm = dataclasses.replace(arm, torque_limits=tuple(float(v) for v in np.linspace(5.0, 50.0, arm.n)))
    sigma = np.linalg.svd(arm.J(q), compute_uv=False)
    assume(sigma[-1] >= 0.05 * sigma[0])
    scheme = Scheme(name, preview=p, preview_steps=N, damping=float(seed % 2) * 10.0)
    ref = _reference(arm.m, N, seed)
    want = scheme.step(arm, q, qd, ref)
    got = CompiledStep(arm, scheme)(q, qd, ref)
    cond = np.linalg.cond(scheme.problem(arm, q, qd, ref).Q)
    assume(cond < 1e12)  # beyond, round-off alone may change the step's leading digits
    tol = 1e-7 + 1e-15 * cond
    np.testing.assert_allclose(got.qdd, want.qdd, rtol=tol, atol=0.1 * tol * (1.0 + np.abs(want.qdd).max()))
    np.testing.assert_allclose(got.tau, want.tau, rtol=tol, atol=tol * (1.0 + np.abs(want.tau).max()))


def _experiment(N: int, **control: object):
    config = {
        "task": {"path": "short"},
        "control": {"method": "MBP", "preview": 25, "preview_steps": N, **control},
    }
    return build(parse_config(config), name=f"N{N}")


@pytest.mark.slow  # a second or more
@pytest.mark.parametrize(
    ("N", "control"),
    [(4, {}), (3, {"damping": 10.0, "method": "MBSIWP"}), (2, {"bounded": True}), (4, {"method": "MTN"})],
    ids=["MBP", "MBSIWP-damped", "MBP-bounded", "MTN"],
)
def test_compiled_rollouts_equal_the_reference(N: int, control: dict) -> None:
    e = _experiment(N, **control)
    if e.bounded:
        from mintorque.runner import reference_simulator

        ref = reference_simulator(e)
    else:
        ref = simulate(e.robot, e.task, e.scheme, e.q0)
    fast = simulate_fast(e.robot, e.task, e.scheme, e.q0, bounded=e.bounded)
    assert fast.samples == ref.samples and not fast.diverged
    np.testing.assert_allclose(fast.q, ref.q, atol=1e-7)
    np.testing.assert_allclose(fast.tau, ref.tau, rtol=1e-6, atol=1e-5)
    assert fast.origin.preview_steps == (0 if control.get("method") == "MTN" else N)


@pytest.mark.slow  # a second or more
def test_a_circle_previews_n_steps_of_its_table() -> None:
    config = {
        "task": {"path": "circle", "center": [1.1, -0.1], "angle": -3.0, "accel": 1.0},
        "control": {"method": "MBIWP", "preview": 30, "preview_steps": 3},
    }
    e = build(parse_config(config), name="circle")
    fast, ref = simulate_fast(e.robot, e.task, e.scheme, e.q0), simulate(e.robot, e.task, e.scheme, e.q0)
    np.testing.assert_allclose(fast.q, ref.q, atol=1e-7)


def test_a_batch_of_steps_equals_single_runs() -> None:
    arm = PlanarArm.seed()
    q0 = np.radians([-45.0, 135.0, -135.0])
    steps = np.array([1, 2, 4])
    out = run_batch(
        arm,
        np.tile(q0, (3, 1)),
        [1.0, 1.0],
        0.2 * np.sqrt(2),
        np.sqrt(2),
        BatchControl(preview=25, preview_steps=steps),
    )
    for i, N in enumerate(steps):
        single = simulate_fast(
            arm, _experiment(int(N)).task, Scheme("MBP", preview=25, preview_steps=int(N)), q0
        )
        metrics = single.metrics()
        np.testing.assert_allclose(
            out["torque_norm_sq_integral"][i], metrics["torque_norm_sq_integral"], rtol=1e-10
        )


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (0, "preview_steps"),
        (33, "preview_steps"),
        (1.5, "preview_steps"),
        (True, "preview_steps"),
        ("4", "preview_steps"),
        (10**30, "preview_steps"),
    ],
)
def test_bad_step_counts_are_one_clear_error(value: object, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        build(parse_config({"control": {"method": "MBP", "preview_steps": value}}), name="bad")


def test_the_whole_preview_is_bounded() -> None:
    with pytest.raises(ConfigError, match="N p"):
        Scheme("MBP", preview=100_000, preview_steps=20)
    assert Scheme("MTN", preview=1_000_000, preview_steps=32).previewed == 0  # previews nothing
    for bad in (float("nan"), float("inf"), 2.5, "2"):
        with pytest.raises(ConfigError, match="preview_steps"):
            Scheme("MBP", preview_steps=bad)  # type: ignore[arg-type]
    q0 = np.radians([[-45.0, 135.0, -135.0]])
    for bad in (2.5, float("nan"), 1e30, 33):
        with pytest.raises(ConfigError, match="preview_steps"):
            run_batch(PlanarArm.seed(), q0, [1.0, 1.0], 0.1, 1.0, BatchControl(preview_steps=bad))
    with pytest.raises(ConfigError, match="preview_steps"):
        run_batch(
            PlanarArm.seed(),
            np.radians([[-45.0, 135.0, -135.0]]),
            [1.0, 1.0],
            0.1,
            1.0,
            BatchControl(preview_steps=0),
        )


@pytest.mark.slow  # a process of its own
def test_the_command_line_runs_n_steps(tmp_path) -> None:
    experiment = '[task]\npath = "short"\n[control]\nmethod = "MBP"\npreview = 25\npreview_steps = 4\n'
    assert simulate_in_a_process(tmp_path, experiment)["preview_steps"] == "4"


@pytest.mark.slow  # a second or more
@pytest.mark.parametrize("space", ["position", "pose"])
def test_the_panda_previews_n_steps_compiled_as_in_the_reference(space: str) -> None:
    """The chain kernels too: a URDF arm, gravity compensated, position and full pose."""
    config = {
        "robot": {"model": "panda", "space": space},
        "task": {"length": 0.05},
        "control": {"method": "MBIWP", "preview": 20, "preview_steps": 3, "damping": 5.0},
    }
    e = build(parse_config(config), name="panda")
    fast = simulate_fast(e.robot, e.task, e.scheme, e.q0)
    ref = simulate(e.robot, e.task, e.scheme, e.q0)
    assert fast.samples == ref.samples and not fast.diverged
    np.testing.assert_allclose(fast.q, ref.q, atol=1e-8)
    np.testing.assert_allclose(fast.tau, ref.tau, rtol=1e-7, atol=1e-6)
    assert np.linalg.norm(fast.x_d - fast.x, axis=1).max() < 1e-3
