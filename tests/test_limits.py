"""Joint limits: the acceleration bounds (Del Prete 2018) on random viable states, the limits an
experiment reads, the limit metrics, and bounded runs that keep every limit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mintorque import LineTask, PlanarArm, Scheme, simulate
from mintorque.exceptions import ConfigError
from mintorque.experiment import build, parse_config
from mintorque.metrics import limit_metrics
from mintorque.robots.limits import Limits, auto_braking, joint_limits
from mintorque.schemes.limits import acceleration_bounds

finite = {"allow_nan": False, "allow_infinity": False}


@st.composite
def viable_states(draw: st.DrawFn) -> tuple[float, ...]:
    """(T, q_lo, q_hi, q̇max, a, q, q̇): q within its range, |q̇| ≤ q̇max, and the joint able to stop
    braking at a before the limit it moves toward (q̇² ≤ 2 a d)."""
    T = draw(st.floats(1e-4, 0.05, **finite))
    lo = draw(st.floats(-4.0, -1e-3, **finite))
    hi = draw(st.floats(1e-3, 4.0, **finite))
    v = draw(st.floats(1e-2, 10.0, **finite))
    a = 10.0 ** draw(st.floats(-2.0, 150.0, **finite))  # up to any value an experiment accepts
    q = draw(st.floats(lo, hi, **finite))
    up, down = min(v, math.sqrt(2 * a * (hi - q))), min(v, math.sqrt(2 * a * (q - lo)))
    qd = draw(st.floats(-down, up, **finite))
    return T, lo, hi, v, a, q, qd


def _bounds(T: float, lo: float, hi: float, v: float, a: float, q: float, qd: float) -> tuple[float, float]:
    low, high = np.empty(1), np.empty(1)
    one = [np.array([x]) for x in (q, qd)]
    acceleration_bounds(*one, T, np.array([lo]), np.array([hi]), np.array([v]), np.array([a]), low, high)
    return float(low[0]), float(high[0])


@settings(max_examples=400, deadline=None)
@given(viable_states(), st.floats(0.0, 1.0))
def test_admitted_accelerations_keep_the_next_sample_viable(state: tuple[float, ...], share: float) -> None:
    """Where the state is viable the admitted set is not empty, and every admitted q̈ keeps the next
    sample within the position and velocity limits, still able to stop before either position limit."""
    T, lo, hi, v, a, q, qd = state
    low, high = _bounds(*state)
    assert low <= high + 1e-9 * max(1.0, abs(high))
    x = low + share * (high - low) if high > low else low
    q1, qd1 = q + T * qd + 0.5 * T * T * x, qd + T * x
    slack = 1e-9 * max(1.0, abs(q), abs(hi), abs(lo))
    assert lo - slack <= q1 <= hi + slack
    assert abs(qd1) <= v * (1 + 1e-9) + 1e-12
    # a braking distance is known to the rounding of the positions, which a large a multiplies
    ulp = 1e-15 * max(1.0, abs(q), abs(hi), abs(lo))
    if qd1 > 0:
        assert qd1 * qd1 <= 2 * a * (hi - q1 + ulp) * (1 + 1e-7) + 1e-9
    if qd1 < 0:
        assert qd1 * qd1 <= 2 * a * (q1 - lo + ulp) * (1 + 1e-7) + 1e-9


def test_the_bounds_are_tight() -> None:
    """The viability bound is the largest q̈ after which braking at a stops exactly at the limit."""
    T, lo, hi, v, a, q, qd = 1e-3, -1.0, 0.3, 100.0, 5.0, 0.1, 1.0
    _, high = _bounds(T, lo, hi, v, a, q, qd)
    q1, qd1 = q + T * qd + 0.5 * T * T * high, qd + T * high
    assert q1 + qd1**2 / (2 * a) == pytest.approx(hi, abs=1e-12)
    # the velocity bound alone: q̈ = (q̇max − q̇)/T
    _, high = _bounds(T, -np.inf, np.inf, 2.0, np.inf, 0.0, 1.5)
    assert high == pytest.approx((2.0 - 1.5) / T)
    low, high = _bounds(T, -np.inf, np.inf, np.inf, 1.0, 0.0, 0.0)
    assert (low, high) == (-np.inf, np.inf)


@settings(max_examples=200, deadline=None)
@given(viable_states(), st.sampled_from([1e20, 1e50, 1e100, 1e150]))
def test_a_braking_beyond_any_arms_gives_the_position_bound(state: tuple[float, ...], a: float) -> None:
    """As a → ∞ the viability bound tends to the position bound 2 (q_hi − q_k − T q̇_k) / T²: no
    round-off of a T − a T (which froze the arm at a = 1e50) and no overflow."""
    T, lo, hi, v, _, q, qd = state
    bounds, position = _bounds(T, lo, hi, v, a, q, qd), _bounds(T, lo, hi, v, math.inf, q, qd)
    for bound, expected in zip(bounds, position, strict=True):
        assert bound == pytest.approx(expected, rel=1e-9, abs=1e-9 * (1 + abs(qd) / T))


def test_a_state_past_its_braking_distance_is_told_to_brake() -> None:
    T, a = 1e-3, 2.0
    _, high = _bounds(T, -1.0, 0.5, 10.0, a, 0.45, 3.0)  # 3 rad/s, 0.05 rad from the limit
    assert high <= -a


def test_panda_reads_its_urdf_limits() -> None:
    e = build(parse_config({"robot": {"model": "panda"}}))
    lim = joint_limits(e.robot)
    assert lim.velocity.tolist() == [2.175] * 4 + [2.61] * 3
    assert lim.torque.tolist() == [87.0] * 4 + [12.0] * 3
    assert lim.lower[3] == -3.0718 and lim.upper[3] == -0.0698
    assert np.all(lim.braking > 0) and np.all(np.isfinite(lim.braking))
    none = build(
        parse_config({"robot": {"model": "panda", "velocity_limits": "none", "position_limits": "none"}})
    )
    assert none.robot.velocity_limits is None and none.robot.position_limits is None
    given = build(parse_config({"robot": {"model": "panda", "velocity_limits": [1.0] * 7}}))
    assert given.robot.velocity_limits == (1.0,) * 7
    # the arm loaded once is not changed by an experiment that drops its limits
    assert build(parse_config({"robot": {"model": "panda"}})).robot.velocity_limits == tuple(lim.velocity)


def test_auto_braking_is_half_the_torque_over_gravity() -> None:
    arm = PlanarArm.seed()
    q0 = np.radians([-45.0, 135.0, -135.0])
    braking = np.array(auto_braking(arm, q0))
    np.testing.assert_allclose(braking, 0.5 * np.array([54.0, 24.0, 6.0]) / np.diag(arm.M(q0)), rtol=1e-12)
    assert auto_braking(PlanarArm.uniform(3), q0) is None


@pytest.mark.parametrize(
    ("robot", "message"),
    [
        ({"velocity_limits": "urdf"}, "robot.velocity_limits: 'urdf' is only for URDF arms"),
        ({"velocity_limits": [1.0, 2.0]}, "robot.velocity_limits: needs 3 values"),
        ({"velocity_limits": [1.0, 0.0, 1.0]}, "robot.velocity_limits: must be positive"),
        ({"position_limits": [[0, 1], [0, 1]]}, "robot.position_limits: needs 3 [lower, upper] pairs"),
        ({"position_limits": [[1, 0], [0, 1], [0, 1]]}, "joint 1 needs lower < upper"),
        ({"position_limits": [[0, 1, 2], [0, 1], [0, 1]]}, "robot.position_limits"),
        ({"position_limits": [[math.nan, 1], [0, 1], [0, 1]]}, "joint 1 needs lower < upper"),
        ({"acceleration_limits": [1.0, 1.0, -1.0]}, "robot.acceleration_limits: must be positive"),
        ({"acceleration_limits": [1e308, 1.0, 1.0]}, "robot.acceleration_limits: must be ≤"),
        ({"torque_limits": "none", "velocity_limits": "none"}, "control.bounded: needs robot.torque_limits"),
    ],
)
def test_bad_limits_are_one_line(robot: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("(", r"\(")):
        build(parse_config({"robot": robot, "control": {"bounded": True}}))


def test_a_start_outside_the_range_is_refused_when_bounded() -> None:
    robot = {"position_limits": [[-1.0, 1.0]] * 3}
    with pytest.raises(ConfigError, match="joint 2 starts at 135° outside its position limits"):
        build(parse_config({"robot": robot, "control": {"bounded": True}}))
    build(parse_config({"robot": robot}))  # without bounds the limits are only measured


def test_limit_metrics_by_hand() -> None:
    q = np.array([[0.0, 1.0], [0.5, -2.0]])
    qd = np.array([[1.0, -3.0], [0.5, 0.0]])
    tau = np.array([[10.0, 0.0], [-30.0, 1.0]])
    inf = np.full(2, np.inf)
    lim = Limits(
        np.array([-1.0, -np.inf]),
        np.array([0.6, np.inf]),
        np.array([2.0, np.inf]),
        np.array([20.0, 5.0]),
        inf,
    )
    out = limit_metrics(q, qd, tau, lim)
    assert out == {
        "peak_speed_ratio": 0.5,
        "peak_torque_ratio": 1.5,
        "min_position_margin": pytest.approx(0.1),
    }
    none = limit_metrics(q, qd, tau, Limits(-inf, inf, inf, inf, inf))
    assert all(math.isnan(v) for v in none.values())


SEED = np.radians([-45.0, 135.0, -135.0])


def _limited_arm() -> PlanarArm:
    from mintorque.runner import bounded_experiments

    arm = bounded_experiments("planar")[0].robot
    assert isinstance(arm, PlanarArm)
    return arm


def test_compiled_limit_metrics_equal_the_reference() -> None:
    from mintorque.fast import simulate_fast

    arm = _limited_arm()
    task = LineTask.seed("long", arm.f(SEED))
    fast = simulate_fast(arm, task, Scheme("MBP"), SEED)
    ref = simulate(arm, task, Scheme("MBP"), SEED)
    for key in ("peak_speed_ratio", "peak_torque_ratio", "min_position_margin"):
        assert fast.metrics()[key] == pytest.approx(ref.metrics()[key], rel=1e-9)
    assert fast.metrics()["peak_speed_ratio"] > 1  # unbounded MBP breaks the 2 rad/s limit


@pytest.mark.slow  # a second or more
@pytest.mark.parametrize("method", ["MTN", "MBP"])
def test_compiled_bounded_run_equals_the_reference(method: str) -> None:
    from mintorque.fast import simulate_fast
    from mintorque.schemes.bounded import BoundedScheme

    arm = _limited_arm()
    task = LineTask.seed("long", arm.f(SEED))
    scheme = Scheme(method, damping=10.0)
    fast = simulate_fast(arm, task, scheme, SEED, bounded=True)
    bounded = BoundedScheme.of(scheme, arm)
    ref = simulate(arm, task, scheme, SEED, controller=bounded.on(arm))
    assert fast.extra.get("relaxed_steps", []) == ref.extra.get("relaxed_steps", [])
    np.testing.assert_allclose(fast.q, ref.q, rtol=0, atol=1e-7)
    np.testing.assert_allclose(fast.tau, ref.tau, rtol=0, atol=1e-5)


def test_inactive_limits_give_the_unbounded_scheme() -> None:
    """On the short path no limit of the bounded runs is reached: bounded equals unbounded."""
    from mintorque.fast import simulate_fast

    arm = _limited_arm()
    task = LineTask.seed("short", arm.f(SEED))
    for method in ("MTSIWN", "MBP"):
        free = simulate_fast(arm, task, Scheme(method), SEED)
        kept = simulate_fast(arm, task, Scheme(method), SEED, bounded=True)
        np.testing.assert_allclose(kept.tau, free.tau, rtol=0, atol=1e-9)
        np.testing.assert_allclose(kept.q, free.q, rtol=0, atol=1e-9)
