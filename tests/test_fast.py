"""The compiled path against the readable NumPy path: steps, rollouts, batches, divergence."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from mintorque import LineTask, PlanarArm, Scheme, TaskReference
from mintorque.fast import BatchControl, CompiledStep, run_batch, simulate_fast
from mintorque.report.outputs import run_row
from mintorque.schemes import CLOSED_FORM
from mintorque.simulation import simulate
from strategies import arm_states

KEYS = ("path", "method", "damping", "preview", "plant", "bounded", "diverged")


@pytest.fixture(scope="module")
def seed_pairs(seed_reference_runs: list) -> list[tuple]:
    return [(simulate_fast(e.robot, e.task, e.scheme, e.q0), run) for e, run in seed_reference_runs]


@pytest.mark.slow  # the 24 NumPy reference runs
def test_seed_metrics_equal_the_reference(seed_pairs: list[tuple]) -> None:
    for fast, ref in seed_pairs:
        a, b = run_row(fast), run_row(ref)
        for name, value in b.items():
            if name in KEYS:
                assert a[name] == value
            else:
                assert a[name] == pytest.approx(value, rel=1e-9, abs=0, nan_ok=True), (a["method"], name)


@pytest.mark.slow  # the 24 NumPy reference runs
def test_seed_time_series_equal_the_reference(seed_pairs: list[tuple]) -> None:
    for fast, ref in seed_pairs:
        assert fast.samples == ref.samples
        np.testing.assert_array_equal(fast.t, ref.t)
        for name in ("q", "qd", "qdd", "tau", "x", "x_d"):
            a, b = getattr(fast, name), getattr(ref, name)
            np.testing.assert_allclose(a, b, rtol=1e-8, atol=1e-9 * np.abs(b).max(), err_msg=name)


@pytest.mark.parametrize("name", list(CLOSED_FORM))
@given(
    state=arm_states(sizes=(3, 5)),  # the sizes the other tests compile (each size compiles once)
    d=st.sampled_from([0.0, 10.0]),
    p=st.integers(1, 150),
    w=st.tuples(st.floats(0.2, 2.0), st.floats(0.2, 2.0)),
    seed=st.integers(0, 1000),
)
def test_compiled_step_equals_reference_step(
    name: str, state: tuple, d: float, p: int, w: tuple, seed: int
) -> None:
    arm, q, qd = state
    sigma = np.linalg.svd(arm.J(q), compute_uv=False)
    assume(sigma[-1] >= 0.05 * sigma[0])  # near a singularity both are right but round-off is amplified
    rng = np.random.default_rng(seed)
    ref = TaskReference(arm.f(q) + 0.01 * rng.normal(size=2), *rng.normal(size=(3, 2)))
    scheme = Scheme(name, damping=d, preview=p, weights=w)
    want = scheme.step(arm, q, qd, ref)
    got = CompiledStep(arm, scheme)(q, qd, ref)
    # round-off in either solve grows with the conditioning of Q (M² spans many decades on some arms)
    cond = np.linalg.cond(scheme.problem(arm, q, qd, ref).Q)
    assume(cond < 1e12)  # beyond, round-off alone may change the step's leading digits
    tol = 1e-7 + 1e-15 * cond
    scale = 1.0 + np.abs(want.qdd).max()
    np.testing.assert_allclose(got.qdd, want.qdd, rtol=tol, atol=0.1 * tol * scale)
    np.testing.assert_allclose(got.tau, want.tau, rtol=tol, atol=tol * (1.0 + np.abs(want.tau).max()))


@pytest.mark.slow  # a second or more
@pytest.mark.parametrize("compensate", [False, True], ids=["total torque", "gravity compensated"])
def test_five_link_arm_with_gravity_matches_reference(compensate: bool) -> None:
    limits = (200.0, 100.0, 50.0, 20.0, 10.0)  # for the torque-range weighted schemes
    arm = PlanarArm.uniform(
        5, [5.0, 4.0, 3.0, 2.0, 1.0], 0.6, gravity_vector=(0.0, -9.81), torque_limits=limits
    )
    q0 = np.radians([10.0, 30.0, 30.0, 30.0, 30.0])
    task = LineTask.from_start(arm.f(q0), [-1.0, 0.2], 0.4, 1.0)
    results = {}
    for name in CLOSED_FORM:
        scheme = Scheme(name, damping=5.0, preview=50, gravity_compensation=compensate)
        a, b = simulate_fast(arm, task, scheme, q0, hold=0.2), simulate(arm, task, scheme, q0, hold=0.2)
        # W = I under gravity (MTN, MBP) drives this arm fast enough to amplify round-off to 1e-8
        tolerance = 1e-7 if Scheme(name).info.weighting.label == "I" else 1e-9
        for key, value in b.metrics().items():
            assert a.metrics()[key] == pytest.approx(value, rel=tolerance, abs=0, nan_ok=True), (name, key)
        results[name] = b.metrics()["torque_norm_sq_integral"]
    assert len(set(results.values())) == len(CLOSED_FORM)


def test_divergence_is_flagged_and_keeps_what_it_computed() -> None:
    arm = PlanarArm.seed()
    q0 = np.radians([-45.0, 135.0, -135.0])
    task = LineTask.seed("long", arm.f(q0))
    scheme = Scheme("MTN", kp=1e7, kd=1e3)  # the discrete feedback loop is unstable
    fast, ref = simulate_fast(arm, task, scheme, q0), simulate(arm, task, scheme, q0)
    assert fast.diverged and ref.diverged
    assert fast.samples == ref.samples < 100
    assert np.all(np.isfinite(fast.tau)) and fast.metrics()["diverged"]
    np.testing.assert_allclose(fast.q[:10], ref.q[:10], rtol=1e-9)  # before round-off is amplified


def test_batch_equals_single_runs() -> None:
    arm = PlanarArm.seed()
    rng = np.random.default_rng(3)
    B = 24
    q0 = np.radians([-45.0, 135.0, -135.0]) + np.radians(5.0) * rng.standard_normal((B, 3))
    direction = rng.normal(size=(B, 2))
    length, accel = rng.uniform(0.1, 0.6, B), rng.uniform(0.5, 2.0, B)
    methods = [list(CLOSED_FORM)[i % len(CLOSED_FORM)] for i in range(B)]
    damping = np.where(np.arange(B) % 2, 10.0, 0.0)
    preview = rng.integers(1, 150, B)
    given = direction.copy()
    lines, control = (q0, direction, length, accel), BatchControl(methods, damping, preview, hold=0.1)
    cols = run_batch(arm, *lines, control)
    np.testing.assert_array_equal(direction, given)  # inputs are not modified
    for i in range(B):
        task = LineTask.from_start(arm.f(q0[i]), direction[i], length[i], accel[i])
        scheme = Scheme(methods[i], damping=damping[i], preview=int(preview[i]))
        single = simulate_fast(arm, task, scheme, q0[i], hold=0.1).metrics()
        for key, value in single.items():
            assert cols[key][i] == pytest.approx(value, rel=1e-12, abs=1e-15, nan_ok=True), (i, key)
    one = run_batch(arm, *lines, control, threads=1)
    for key in cols:
        np.testing.assert_array_equal(one[key], cols[key])


def test_a_batch_compiles_once_whatever_arrays_it_is_given() -> None:
    """One rollout or many, read-only, Fortran-ordered or strided inputs, lists or scalars: the
    kernels see the same types, so no call compiles the batch again."""
    from mintorque.fast import rollout

    arm = PlanarArm.seed()
    q0 = np.radians([[-45.0, 135.0, -135.0], [-40.0, 130.0, -130.0], [-50.0, 140.0, -140.0]])
    run_batch(arm, q0, (1.0, 1.0), 0.05, 1.0, BatchControl(damping=[0.0, 10.0, 0.0]))
    before = set(rollout.batch.overloads)
    frozen = q0.copy()
    frozen.flags.writeable = False
    weights, damping = np.array([[1.0, 1.0]] * 3), np.zeros(3)
    weights.flags.writeable = damping.flags.writeable = False
    calls = [
        (q0[:1], BatchControl()),  # one rollout: a view of one pair of weights is read-only
        (frozen, BatchControl(damping=damping)),
        (np.asfortranarray(q0), BatchControl(weights=weights)),
        (q0.tolist(), BatchControl(kp=np.full(6, 100.0)[::2], ts=1e-3)),
    ]
    for start, control in calls:
        run_batch(arm, start, (1.0, 1.0), 0.05, 1.0, control)  # type: ignore[arg-type]
    assert set(rollout.batch.overloads) == before


def test_a_rollout_compiles_once_whatever_start_it_is_given() -> None:
    from mintorque.fast import rollout

    arm = PlanarArm.seed()
    q0 = np.radians([-45.0, 135.0, -135.0])
    task = LineTask.from_start(arm.f(q0), (1.0, 1.0), 0.02, 1.0)
    simulate_fast(arm, task, Scheme("MBP"), q0)
    before = set(rollout.rollout.overloads)
    frozen = q0.copy()
    frozen.flags.writeable = False
    for start in (frozen, np.repeat(q0, 2)[::2], q0.tolist()):
        simulate_fast(arm, task, Scheme("MBP"), start)  # type: ignore[arg-type]
    assert set(rollout.rollout.overloads) == before


def test_batch_rejects_bad_rows() -> None:
    from mintorque.exceptions import ConfigError, SingularityError, WorkspaceError

    arm = PlanarArm.seed()
    q0 = np.radians([[-45.0, 135.0, -135.0]] * 2)
    with pytest.raises(WorkspaceError, match="rollout 1"):
        run_batch(arm, q0, [1.0, 1.0], [0.2, 5.0], 1.0)
    with pytest.raises(SingularityError):
        run_batch(arm, np.zeros((2, 3)), [1.0, 1.0], 0.2, 1.0)
    with pytest.raises(ConfigError, match="unknown scheme"):
        run_batch(arm, q0, [1.0, 1.0], 0.2, 1.0, BatchControl(method="XYZ"))
    with pytest.raises(ConfigError, match="preview"):
        run_batch(arm, q0, [1.0, 1.0], 0.2, 1.0, BatchControl(preview=0))
    with pytest.raises(ConfigError, match="finite"):
        run_batch(arm, q0, [1.0, 1.0], 0.2, 1.0, BatchControl(damping=np.nan))


@pytest.mark.parametrize(
    "name",
    ["seed_long_mbp", "seed_circle", "panda_pose", "panda_limits-bounded", "seed_long-MTN-bounded"],
)
def test_a_compiled_runs_metrics_are_those_of_its_series(name: str) -> None:
    """The metrics a rollout accumulates (what `Run.metrics` returns for a compiled run) equal
    `compute_metrics` over the run's own series, the limit and orientation metrics included."""
    from dataclasses import replace

    from mintorque.experiment import load
    from mintorque.runner import bounded_experiments

    if name == "seed_long-MTN-bounded":
        e = next(x for x in bounded_experiments("planar") if x.scheme.method == "MTN")
    else:
        e = load(f"examples/{name.removesuffix('-bounded')}.toml")
    run = simulate_fast(e.robot, e.task, e.scheme, e.q0, e.hold, bounded=name.endswith("bounded"))
    assert run.computed is not None
    accumulated, from_series = run.metrics(), replace(run).metrics()  # a copy computes its own
    assert accumulated.keys() == from_series.keys()
    for key, value in from_series.items():
        assert accumulated[key] == pytest.approx(value, rel=1e-12, abs=1e-15, nan_ok=True), key
    assert np.isfinite(accumulated["peak_torque_norm"])


def test_a_batch_is_told_its_control_and_a_copied_run_computes_its_own_metrics() -> None:
    from dataclasses import replace

    arm, q0 = PlanarArm.seed(), np.radians([[-45.0, 135.0, -135.0]])
    with pytest.raises(TypeError, match="BatchControl"):
        run_batch(arm, q0, (1.0, 1.0), 0.1, 1.0, "MBP")  # type: ignore[arg-type]
    task = LineTask.from_start(arm.f(q0[0]), (1.0, 1.0), 0.1, 1.0)
    run = simulate_fast(arm, task, Scheme("MBP"), q0[0])
    assert run.computed is not None
    doubled = replace(run, tau=2.0 * run.tau)  # another run's series: its metrics are its own
    assert doubled.computed is None
    assert doubled.metrics()["peak_torque_norm"] == pytest.approx(2.0 * run.metrics()["peak_torque_norm"])
