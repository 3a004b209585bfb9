"""The compiled terms of any chain against Pinocchio, and whole compiled rollouts on URDF arms."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mintorque import Scheme, TaskReference
from mintorque.experiment import build, parse_config
from mintorque.fast import BatchControl, CompiledStep, run_batch, simulate_fast, supports
from mintorque.fast.chain import SCRATCH_COLUMNS, chain_record, chain_terms_entry
from mintorque.fast.step import TERMS
from mintorque.robots.pinocchio import PinocchioArm
from mintorque.robots.urdf import load_urdf, panda, panda_urdf_path
from mintorque.schemes import CLOSED_FORM
from mintorque.simulation import simulate

ROBOTS = Path(str(panda_urdf_path())).parents[2]
# each loaded once: Hypothesis calls the tests many times
URDF_ARMS = {
    "panda": functools.cache(lambda: panda()),
    "ur5": functools.cache(lambda: load_urdf(ROBOTS / "ur_description/urdf/ur5_robot.urdf", "tool0")),
    "xarm7": functools.cache(lambda: load_urdf(ROBOTS / "xarm_description/urdf/xarm7.urdf", "link_eef")),
}


def random_chain(seed: int, n: int, tree: bool = False, axes: tuple[int, ...] = (0, 1, 2)) -> PinocchioArm:
    """A Pinocchio model of n joints with random kinds (revolute or prismatic, aligned or not),
    axes, placements, inertias, gravity and task frame; `tree`: random parents, not a chain
    (in depth-first order, as Pinocchio numbers a tree: a parent on the last joint's path)."""
    rng = np.random.default_rng(seed)
    pin.seed(seed)
    model = pin.Model()
    kinds = [pin.JointModelRX, pin.JointModelRY, pin.JointModelRZ, pin.JointModelPZ]
    for k in range(n):
        path = [k]
        while path[-1] > 0:
            path.append(model.parents[path[-1]])
        parent = int(rng.choice(path)) if tree else k
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        choice = rng.integers(0, 6)
        if choice < 4:
            joint = kinds[choice]()
        elif choice == 4:
            joint = pin.JointModelRevoluteUnaligned(axis)
        else:
            joint = pin.JointModelPrismaticUnaligned(axis)
        index = model.addJoint(parent, joint, pin.SE3.Random(), f"j{k}")
        model.appendBodyToJoint(index, pin.Inertia.Random(), pin.SE3.Identity())
    frame = model.addFrame(pin.Frame("tip", model.njoints - 1, pin.SE3.Random(), pin.FrameType.OP_FRAME))
    model.gravity.linear[:] = rng.normal(size=3) * 5.0
    return PinocchioArm(model, frame, axes)


def _terms(arm: PinocchioArm, q: np.ndarray, qd: np.ndarray, rolled: bool = False) -> dict[str, np.ndarray]:
    """The compiled terms, unrolled for this n (a tuple of n, as the kernels run it) or `rolled`
    (an array: one compiled version for every n)."""
    n, m = arm.n, arm.m
    out = {
        "M": np.empty((n, n)),
        "S": np.empty((n, n)),
        "g": np.empty(n),
        "J": np.empty((m, n)),
        "h": np.empty(m),
        "x": np.empty(m),
    }
    scratch = np.full((n, SCRATCH_COLUMNS), np.nan)  # nothing may be read before it is written
    record, ntok = chain_record(arm), np.zeros(n) if rolled else (0.0,) * n
    chain_terms_entry(q, qd, record, TERMS.record(**out), scratch, ntok)
    return out


def _check_terms(arm: PinocchioArm, q: np.ndarray, qd: np.ndarray, rolled: bool = False) -> None:
    got = _terms(arm, q, qd, rolled)
    want = {"M": arm.M(q), "S": arm.S(q, qd), "g": arm.g(q), "J": arm.J(q), "h": arm.h(q, qd), "x": arm.f(q)}
    for name, value in want.items():
        scale = max(1.0, float(np.abs(value).max()))
        np.testing.assert_allclose(got[name], value, rtol=0, atol=1e-10 * scale, err_msg=name)
    np.testing.assert_allclose(
        got["S"] @ qd, arm.S(q, qd) @ qd, rtol=0, atol=1e-10 * (1 + np.abs(got["S"]).max())
    )


@pytest.mark.parametrize("name", list(URDF_ARMS))
@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), speed=st.sampled_from([0.0, 1.0, 10.0]))
def test_urdf_arm_terms_equal_pinocchio(name: str, seed: int, speed: float) -> None:
    arm = URDF_ARMS[name]()
    rng = np.random.default_rng(seed)
    _check_terms(arm, rng.uniform(-np.pi, np.pi, arm.n), speed * rng.normal(size=arm.n))


@pytest.mark.parametrize("tree", [False, True], ids=["chain", "tree"])
@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 9), axes=st.sampled_from([(0, 1, 2), (0, 1), (2,)]))
def test_random_chain_terms_equal_pinocchio(tree: bool, seed: int, n: int, axes: tuple[int, ...]) -> None:
    """Rolled loops, one compiled version for all n; the unrolled ones are those of the URDF arms."""
    arm = random_chain(seed, n, tree, axes)
    rng = np.random.default_rng(seed + 1)
    _check_terms(arm, rng.uniform(-np.pi, np.pi, n), 3.0 * rng.normal(size=n), rolled=True)


@pytest.mark.parametrize("tree", [False, True], ids=["chain", "tree"])
@pytest.mark.parametrize("seed", range(4))
def test_random_seven_joint_chains_and_trees_unrolled_equal_pinocchio(tree: bool, seed: int) -> None:
    """The unrolled terms on random joints, placements and trees too: seven joints, the Panda's
    compiled version."""
    arm = random_chain(seed, 7, tree)
    rng = np.random.default_rng(seed + 1)
    _check_terms(arm, rng.uniform(-np.pi, np.pi, 7), 3.0 * rng.normal(size=7))


def test_chain_coriolis_is_the_christoffel_factorisation() -> None:
    """Ṁ = S + Sᵀ (finite differences of M along q̇) and S(q, u) v = S(q, v) u (symmetric Γ)."""
    arm = random_chain(7, 6)
    rng = np.random.default_rng(0)
    q, u, v = rng.normal(size=(3, 6))
    eps = 1e-6
    M_dot = (_terms(arm, q + eps * u, u)["M"] - _terms(arm, q - eps * u, u)["M"]) / (2 * eps)
    S = _terms(arm, q, u)["S"]
    np.testing.assert_allclose(S + S.T, M_dot, atol=1e-7)
    np.testing.assert_allclose(_terms(arm, q, u)["S"] @ v, _terms(arm, q, v)["S"] @ u, atol=1e-12)


def test_a_model_with_other_joints_falls_back() -> None:
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    model.appendBodyToJoint(joint, pin.Inertia.Random(), pin.SE3.Identity())
    frame = model.addFrame(pin.Frame("tip", joint, pin.SE3.Random(), pin.FrameType.OP_FRAME))
    assert not supports(PinocchioArm(model, frame))
    assert supports(random_chain(0, 3))


def _experiment(method: str, damping: float = 0.0, **control: object) -> object:
    config = {"robot": {"model": "panda"}, "control": {"method": method, "damping": damping, **control}}
    return build(parse_config(config), name=method)


def _same_metrics(a: dict, b: dict, tolerance: float = 1e-9) -> None:
    for key, value in b.items():
        assert a[key] == pytest.approx(value, rel=tolerance, abs=0, nan_ok=True), key


@pytest.mark.parametrize("damping", [0.0, 10.0], ids=["undamped", "damped"])
@pytest.mark.parametrize("method", list(CLOSED_FORM))
def test_panda_rollout_compiled_equals_reference(method: str, damping: float) -> None:
    e = _experiment(method, damping)
    fast, ref = simulate_fast(e.robot, e.task, e.scheme, e.q0), simulate(e.robot, e.task, e.scheme, e.q0)
    assert fast.samples == ref.samples and fast.diverged == ref.diverged
    _same_metrics(fast.metrics(), ref.metrics())
    np.testing.assert_allclose(fast.x, ref.x, rtol=0, atol=1e-10)


@pytest.mark.parametrize(
    ("method", "control"),
    [
        ("MBP", {"gravity_compensation": False}),
        ("MTIWN", {"gravity_compensation": False, "hold": 0.1}),
        ("MBP", {"preview": "adaptive"}),
        ("MBIWP", {"preview": "learned"}),
    ],
    ids=["total torque", "total torque held", "adaptive window", "learned window"],
)
def test_panda_variants_compiled_equal_reference(method: str, control: dict) -> None:
    hold = control.pop("hold", 0.0)
    e = _experiment(method, 10.0, **control)
    fast = simulate_fast(e.robot, e.task, e.scheme, e.q0, hold)
    ref = simulate(e.robot, e.task, e.scheme, e.q0, hold)
    assert fast.samples == ref.samples
    _same_metrics(fast.metrics(), ref.metrics())
    for key in ("preview_mean", "preview_min", "preview_max"):
        assert fast.extra.get(key) == pytest.approx(ref.extra.get(key), nan_ok=True)


@pytest.mark.parametrize("name", ["ur5", "xarm7"])
def test_other_arms_rollout_compiled_equals_reference(name: str) -> None:
    from mintorque.tasks.line import LineTask

    arm = URDF_ARMS[name]()
    q0 = np.radians([10.0, -60.0, 70.0, -40.0, 30.0, 20.0, 10.0][: arm.n])
    task = LineTask.from_start(arm.f(q0), [0.3, -0.5, 0.4], 0.1, 1.0)
    for method in ("MTIWN", "MBSIWP"):
        scheme = Scheme(method, damping=10.0, gravity_compensation=True)
        fast, ref = simulate_fast(arm, task, scheme, q0), simulate(arm, task, scheme, q0)
        _same_metrics(fast.metrics(), ref.metrics())


def test_panda_batch_equals_single_runs() -> None:
    e = _experiment("MBP")
    arm = e.robot
    rng = np.random.default_rng(5)
    B = 8
    q0 = e.q0 + np.radians(3.0) * rng.standard_normal((B, arm.n))
    direction = rng.normal(size=(B, 3))
    length, accel = rng.uniform(0.05, 0.2, B), rng.uniform(0.5, 2.0, B)
    methods = [list(CLOSED_FORM)[i % len(CLOSED_FORM)] for i in range(B)]
    control = BatchControl(methods, damping=10.0, preview=60, gravity_compensation=True)
    cols = run_batch(arm, q0, direction, length, accel, control)
    for i in range(B):
        from mintorque.tasks.line import LineTask

        task = LineTask.from_start(arm.f(q0[i]), direction[i], length[i], accel[i])
        scheme = Scheme(methods[i], damping=10.0, preview=60, gravity_compensation=True)
        single = simulate_fast(arm, task, scheme, q0[i]).metrics()
        for key, value in single.items():
            assert cols[key][i] == pytest.approx(value, rel=1e-12, abs=1e-15, nan_ok=True), (i, key)


def test_panda_batch_refuses_unreachable_lines() -> None:
    from mintorque.exceptions import ConfigError, WorkspaceError

    arm = panda()
    q0 = np.radians([[0.0, -45.0, 0.0, -135.0, 0.0, 90.0, 45.0]] * 2)
    with pytest.raises(WorkspaceError, match="rollout 1"):
        run_batch(arm, q0, [1.0, 0.0, 0.0], [0.1, 5.0], 1.0)
    with pytest.raises(ConfigError, match="3-vector"):
        run_batch(arm, q0, [1.0, 0.0], 0.1, 1.0)


@pytest.mark.parametrize("name", list(CLOSED_FORM))
@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), d=st.sampled_from([0.0, 10.0]), p=st.integers(1, 150))
def test_panda_compiled_step_equals_reference_step(name: str, seed: int, d: float, p: int) -> None:
    arm = URDF_ARMS["panda"]()
    rng = np.random.default_rng(seed)
    q = np.radians([0.0, -45.0, 0.0, -135.0, 0.0, 90.0, 45.0]) + 0.3 * rng.normal(size=7)
    qd = rng.normal(size=7)
    ref = TaskReference(arm.f(q) + 0.01 * rng.normal(size=3), *rng.normal(size=(3, 3)))
    scheme = Scheme(name, damping=d, preview=p, gravity_compensation=bool(seed % 2))
    want = scheme.step(arm, q, qd, ref)
    got = CompiledStep(arm, scheme)(q, qd, ref)
    np.testing.assert_allclose(got.qdd, want.qdd, rtol=1e-8, atol=1e-9 * (1.0 + np.abs(want.qdd).max()))
    np.testing.assert_allclose(got.tau, want.tau, rtol=1e-8, atol=1e-9 * (1.0 + np.abs(want.tau).max()))


@pytest.mark.parametrize("name", ["panda", "planar"])
def test_packed_records_are_the_same_types(name: str) -> None:
    """CompiledStep's packed records and single-array workspace unpack to exactly the types the
    rollouts use, so both share one compiled control step."""
    import numba

    from mintorque import PlanarArm
    from mintorque.fast import chain, planar, step
    from mintorque.fast.simulate import arm_record

    robot = panda() if name == "panda" else PlanarArm.seed()
    record = arm_record(robot)
    if name == "panda":
        unpacked = chain.unpack(*chain.pack(record), robot.n)
    else:
        unpacked = planar.unpack(planar.pack(record), robot.n)
    assert numba.typeof(unpacked) == numba.typeof(record)
    for a, b in zip(unpacked, record, strict=True):
        np.testing.assert_array_equal(a, b)
    size = step.WORKSPACE.size(**step.workspace_sizes(record, robot.n, 1))

    @numba.njit  # the kernels have no entry from Python
    def both(buf: np.ndarray, arm: tuple, n: int, N: int) -> tuple:
        return step.workspace_in(buf, arm, n, N), step.make_workspace(arm, n, N)

    views, ws = both(np.zeros(size), record, robot.n, 1)
    assert numba.typeof(views) == numba.typeof(ws)

    def shapes(record: tuple) -> list:
        return [shapes(v) if isinstance(v, tuple) else v.shape for v in record]

    assert shapes(views) == shapes(ws)


@pytest.mark.slow  # compiles the kernels once more, for arrays of joints
def test_a_long_chain_runs_compiled_with_its_loops_rolled() -> None:
    from mintorque.fast.simulate import UNROLL_JOINTS, joint_token
    from mintorque.tasks.line import LineTask

    n = UNROLL_JOINTS + 2
    arm = random_chain(3, n)
    assert isinstance(joint_token(arm), np.ndarray) and isinstance(joint_token(random_chain(3, 7)), tuple)
    q0 = np.random.default_rng(0).uniform(-1.0, 1.0, n)
    task = LineTask.from_start(arm.f(q0), [1.0, 0.0, 0.0], 0.01, 1.0)
    scheme = Scheme("MBIWP", damping=10.0)
    fast, ref = simulate_fast(arm, task, scheme, q0), simulate(arm, task, scheme, q0)
    assert fast.samples == ref.samples
    _same_metrics(fast.metrics(), ref.metrics())
