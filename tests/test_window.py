"""The window policy as one network: its forward pass, its heads, its features and its file."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from mintorque import LineTask, PlanarArm, Scheme
from mintorque.exceptions import ConfigError
from mintorque.fast import BatchControl, run_batch, simulate_fast
from mintorque.learning.tasks import random_tasks
from mintorque.robots import SEED_Q0_DEG
from mintorque.schemes.window import ADAPTIVE, FEATURES, LOOKAHEAD, Layer, Lookahead, WindowPolicy, learned
from mintorque.simulation import simulate

F = len(FEATURES)


def _layer(W: np.ndarray, b: np.ndarray) -> Layer:
    return Layer(tuple(map(tuple, W)), tuple(b))


def _network(
    rng: np.random.Generator, widths: list[int], choices: tuple[int, ...], every: int = 1
) -> WindowPolicy:
    dims = [F, *widths, len(choices) or 1]
    layers = tuple(_layer(rng.normal(size=(o, i)), rng.normal(size=o)) for i, o in itertools.pairwise(dims))
    if choices:
        return WindowPolicy("net", layers=layers, choices=choices, every=every)
    return WindowPolicy("net", layers=layers, p_min=5, p_max=180, every=every)


def _moving(rng: np.random.Generator, width: int, choices: tuple[int, ...], every: int) -> WindowPolicy:
    """One hidden layer that reads every feature a little and the path's progress a lot, so that
    p_k moves over a run: h = tanh(0.1 W φ + 3 progress − 1.5), then y = 80 + 40 mean(h)
    (value head) or y_j = (j − (c − 1)/2) mean(h) (choice head: the first or last choice)."""
    first = 0.1 * rng.normal(size=(width, F))
    first[:, FEATURES.index("progress")] = 3.0
    hidden = _layer(first, np.full(width, -1.5))
    if choices:
        c = len(choices)
        last = _layer(np.outer(np.arange(c) - (c - 1) / 2, np.full(width, 1.0 / width)), np.zeros(c))
        return WindowPolicy("net", layers=(hidden, last), choices=choices, every=every)
    last = _layer(np.full((1, width), 40.0 / width), np.array([80.0]))
    return WindowPolicy("net", layers=(hidden, last), p_min=5, p_max=180, every=every)


def _forward(policy: WindowPolicy, phi: np.ndarray) -> np.ndarray:
    """The network's output by NumPy, a second implementation of `network_window`."""
    x = phi
    for i, layer in enumerate(policy.layers):
        W = np.array(layer.weight)
        x = W @ x[: W.shape[1]] + np.array(layer.bias)
        if i < len(policy.layers) - 1:
            x = np.tanh(x)
    return x


@given(
    seed=st.integers(0, 2**32 - 1),
    widths=st.lists(st.integers(1, 12), max_size=3),
    head=st.sampled_from([(), (10, 50, 100, 200), (7, 3)]),
    scale=st.floats(0.0, 50.0),
)
def test_network_window_is_the_forward_pass_read_by_its_head(seed, widths, head, scale) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    policy = _network(rng, widths, head)
    phi = np.concatenate(([1.0], scale * rng.random(F - 1)))
    y = _forward(policy, phi)
    p = policy.window(phi)
    if head:
        order = np.sort(y)
        assume(len(y) < 2 or order[-1] - order[-2] > 1e-9)  # no tie the rounding could break
        assert p == head[int(np.argmax(y))]
    else:
        assume(abs(y[0] - np.floor(y[0]) - 0.5) > 1e-9)
        assert p == int(np.clip(np.floor(y[0] + 0.5), 5, 180))


def test_a_linear_policy_is_the_network_without_hidden_layers() -> None:
    theta = (20.0, 150.0, 300.0, 40.0, 3.0, -7.0, 11.0)
    linear = WindowPolicy("lin", theta, 20, 200)
    net = WindowPolicy("net", layers=(_layer(np.array([theta]), np.zeros(1)),), p_min=20, p_max=200)
    rng = np.random.default_rng(3)
    for _ in range(200):
        phi = np.concatenate(([1.0], rng.random(F - 1)))
        assert (
            linear.window(phi) == net.window(phi) == int(np.clip(np.floor(np.dot(theta, phi) + 0.5), 20, 200))
        )
    # a shorter θ (a file of five features) reads the first features only
    five = WindowPolicy("five", ADAPTIVE.theta[:5], 20, 200)
    phi = np.array([1.0, 0.2, 0.1, 0.5, 1.0, 9.0, 9.0])
    assert five.window(phi) == int(np.clip(np.floor(np.dot(ADAPTIVE.theta, phi[:5]) + 0.5), 20, 200))


@pytest.mark.parametrize(
    ("bias", "p"),
    [(1e30, 90), (9.3e18, 90), (1e150, 90), (-1e30, 3), (-9.3e18, 3), (2.5, 3), (89.5, 90), (47.49, 47)],
)
def test_value_head_clips_any_finite_output(bias: float, p: int) -> None:
    """An output past the range of an int64 still clips to p_max (or p_min): compared as a float."""
    policy = WindowPolicy("lin", (bias,), 3, 90)
    assert policy.window(np.eye(F)[0]) == p
    assert policy.fixed_window == p and Scheme("MBP", window=policy).preview == p


def test_non_finite_output_gives_the_longest_window() -> None:
    policy = WindowPolicy("lin", (1.0, 1e150), 3, 90)
    assert policy.window(np.array([1.0, 1e300, 0, 0, 0, 0, 0])) == 90
    phi = np.array([1.0, np.nan, 0, 0, 0, 0, 0])
    assert policy.window(phi) == 90
    net = WindowPolicy("net", layers=(_layer(np.ones((3, 2)), np.zeros(3)),), choices=(4, 9, 2))
    assert net.window(phi) == 9


@pytest.fixture(scope="module")
def random_states() -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(11)
    return [(rng.uniform(-np.pi, np.pi, 3), rng.normal(scale=2.0, size=3)) for _ in range(20)]


def test_features_against_their_definitions(random_states) -> None:  # type: ignore[no-untyped-def]
    """φ by a second implementation: the self-motion through the pseudo-inverse (SVD), the
    inertia change through the arm's M, progress and time left from the task's timing."""
    arm = PlanarArm.seed()
    policy = WindowPolicy("lin", (1.0, 1.0), 1, 150)
    ts, T = 1e-3, 0.15
    for q, qd in random_states:
        phi = policy.features(arm, q, qd, 0.05, 1.5, ts, 0.8)
        J = arm.J(q)
        null = qd - np.linalg.pinv(J) @ (J @ qd)
        dM = np.linalg.norm(arm.M(q + qd * T) - arm.M(q), "fro") / np.linalg.norm(arm.M(q), "fro")
        expected = [1.0, np.linalg.norm(qd) * T, dM, 0.05 / T, 1.5, np.linalg.norm(null) * T, 0.75 / 0.8]
        np.testing.assert_allclose(phi, expected, rtol=1e-7, atol=1e-9)
        assert np.linalg.norm(J @ (null)) < 1e-9 * max(1.0, np.linalg.norm(qd))
    # past the end: no time left, all progress
    phi = policy.features(arm, *random_states[0], -0.1, 1.0, ts, 0.8)
    assert phi[3] == 0.0 and phi[6] == 1.0


@pytest.fixture(scope="module")
def seed_short() -> tuple[PlanarArm, LineTask, np.ndarray]:
    arm = PlanarArm.seed()
    q0 = np.radians(SEED_Q0_DEG)
    return arm, LineTask.seed("short", arm.f(q0)), q0


@pytest.mark.slow  # compiles a rollout with a network policy
@pytest.mark.parametrize("every", [1, 7, 50])
@pytest.mark.parametrize("head", [(), (10, 20, 50, 100, 150, 200)])
def test_network_policy_compiled_equals_reference(every: int, head: tuple, seed_short: tuple) -> None:
    """Every feature (the self-motion and progress included) and the holding of p_k for `every`
    samples: the compiled rollout and the NumPy loop choose the same windows."""
    arm, task, q0 = seed_short
    policy = _moving(np.random.default_rng(every + len(head)), 6, head, every)
    scheme = Scheme("MBP", window=policy)
    a, b = simulate_fast(arm, task, scheme, q0), simulate(arm, task, scheme, q0)
    assert a.extra == b.extra
    assert a.extra["preview_min"] < a.extra["preview_max"]  # the window changed
    np.testing.assert_allclose(a.tau, b.tau, rtol=1e-9, atol=1e-9)
    tasks = random_tasks(3, 0, "evaluate")
    batch = run_batch(
        arm, tasks.q0, tasks.direction, tasks.length, tasks.accel, BatchControl(method="MBP", window=policy)
    )
    for i in range(3):
        single = simulate_fast(arm, tasks.task(i), scheme, tasks.q0[i])
        assert batch["preview_mean"][i] == pytest.approx(single.extra["preview_mean"], rel=1e-12)


def test_holding_changes_the_window_only_every_samples(seed_short: tuple) -> None:
    """p_k = 10 + 190 t_k / T_f, chosen every 100 samples: the mean window is that of the
    staircase, which a policy chosen every sample does not give."""
    arm, task, q0 = seed_short
    theta = (10.0, 0.0, 0.0, 0.0, 0.0, 0.0, 190.0)
    held = Scheme("MBP", window=WindowPolicy("held", theta, 10, 200, every=100))
    run = simulate(arm, task, held, q0)
    K = len(run.t)
    ts = held.ts
    stairs = [
        min(max(np.floor(10 + 190 * (k - k % 100) * ts / task.duration + 0.5), 10), 200) for k in range(K)
    ]
    assert run.extra["preview_mean"] == pytest.approx(np.mean(stairs), rel=1e-12)
    every = simulate(arm, task, Scheme("MBP", window=WindowPolicy("each", theta, 10, 200)), q0)
    ramp = [min(max(np.floor(10 + 190 * k * ts / task.duration + 0.5), 10), 200) for k in range(K)]
    assert every.extra["preview_mean"] == pytest.approx(np.mean(ramp), rel=1e-12)
    assert abs(np.mean(ramp) - np.mean(stairs)) > 1.0


def test_policy_file_round_trip_and_the_shipped_policies(tmp_path) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(5)
    for policy in (_network(rng, [4, 3], (10, 100)), _network(rng, [], ()), learned(), ADAPTIVE):
        again = WindowPolicy.from_json(policy.to_json())
        assert again == policy and again.dims == policy.dims
        np.testing.assert_array_equal(again.params, policy.params)
    legacy = {"name": "old", "features": list(FEATURES[:5]), "theta": [1, 2, 3, 4, 5], "p_min": 1, "p_max": 9}
    old = WindowPolicy.from_json(json.dumps(legacy))
    assert old.every == 1 and old.theta == (1, 2, 3, 4, 5) and old.dims == (F, 1)


BAD = [
    ("{not json", "Expecting"),
    ('{"name": "x", "theta": [1, "a"], "p_min": 1, "p_max": 2}', "numbers"),
    ('{"name": "x", "theta": [1, NaN], "p_min": 1, "p_max": 2}', "finite"),
    ('{"name": "x", "theta": [1, 1e200], "p_min": 1, "p_max": 2}', "finite"),
    ('{"name": "x", "theta": [1, 2, 3, 4, 5, 6, 7, 8], "p_min": 1, "p_max": 2}', "one per feature"),
    ('{"name": "x", "theta": [1], "p_min": 0, "p_max": 2}', "p_min"),
    ('{"name": "x", "theta": [1], "p_min": 1, "p_max": 1e20}', "integer"),
    ('{"name": "x", "theta": [1], "p_min": 1, "p_max": 2, "every": 0}', "every"),
    ('{"name": "x", "theta": [1], "p_min": 1, "p_max": 2, "features": ["bias", "x"]}', "features"),
    ('{"name": "x", "theta": [1], "p_min": 1, "p_max": 2, "features": ["bias", "joint_travel"]}', "inputs"),
    ('{"name": "x", "layers": [{"weight": [[1, 2]], "bias": [1, 2]}], "p_min": 1, "p_max": 2}', "biases"),
    (
        '{"name": "x", "layers": [{"weight": [[1], [2]], "bias": [0, 0]}], "choices": [3], "p_min": 1}',
        "least",
    ),
    (
        '{"name": "x", "layers": [{"weight": [[1], [2]], "bias": [0, 0]}], "p_min": 1, "p_max": 2}',
        "one output",
    ),
    ('{"name": "x", "layers": [{"weight": [[1], [2]], "bias": [0, 0]}], "choices": [3, 2.5]}', "integer"),
    ('{"name": "x", "layers": [{"weight": [[1], [2]], "bias": [0, 0]}], "choices": [3, 0]}', "windows"),
    (
        '{"name": "x", "layers": [{"weight": [[1]], "bias": [0]}], "activation": "relu", '
        '"p_min": 1, "p_max": 2}',
        "tanh",
    ),
    (
        json.dumps(
            {"name": "x", "layers": [{"weight": [[1.0] * 300], "bias": [0.0]}], "p_min": 1, "p_max": 2}
        ),
        "≤",
    ),
    (
        '{"name": "x", "theta": [1], "layers": [{"weight": [[1]], "bias": [0]}], "p_min": 1, "p_max": 2}',
        "either",
    ),
    ("[1, 2]", "not a window policy"),
    ('{"name": "x", "layers": [{"weight": [[1], [2]], "bias": [0, 0]}], "choices": [3]}', "choices"),
    ('{"name": "x", "theta": "12", "p_min": 1, "p_max": 2}', "list"),
    ('{"name": "x", "theta": {"1": 2}, "p_min": 1, "p_max": 2}', "list"),
    ('{"name": "x", "theta": [true, false], "p_min": 1, "p_max": 2}', "numbers"),
    ('{"name": "x", "theta": [1], "choices": [3, 4]}', "layers"),
    (
        '{"name": "x", "layers": [{"weight": [[1], [2]], "bias": [0, 0]}], "choices": [3, 9], "p_min": 1}',
        "least",
    ),
    ('{"name": "x", "layers": [{"weight": [[]], "bias": [0]}], "p_min": 1, "p_max": 2}', "input"),
    ('{"name": "x", "layers": {"weight": [[1]], "bias": [0]}, "p_min": 1, "p_max": 2}', "list"),
]


@pytest.mark.parametrize(("text", "words"), BAD)
def test_a_bad_policy_file_is_one_line(text: str, words: str) -> None:
    with pytest.raises(ConfigError) as error:
        WindowPolicy.from_json(text, "p.json")
    message = str(error.value)
    assert "\n" not in message and message.startswith("p.json: ")
    assert words in message


@pytest.mark.slow  # compiles the look-ahead; the NumPy loop runs its candidates too
def test_lookahead_compiled_equals_reference(seed_short: tuple) -> None:
    arm, task, q0 = seed_short
    scheme = Scheme("MBP", window=Lookahead(choices=(20, 100, 200), every=100, horizon=150))
    a, b = simulate_fast(arm, task, scheme, q0), simulate(arm, task, scheme, q0)
    assert a.extra == b.extra and a.extra["preview_min"] < a.extra["preview_max"]
    np.testing.assert_allclose(a.tau, b.tau, rtol=1e-9, atol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["MBIWP", "MBSIWP"])
def test_lookahead_measures_the_schemes_own_cost(method: str) -> None:
    """With W = M⁻¹ or M⁻², the look-ahead compares its candidates in that W: its run's weighted
    cost is no more than any candidate's held fixed."""
    from mintorque.optimum import run_cost

    tasks = random_tasks(4, 3, "evaluate")
    weighting = Scheme(method).info.weighting
    for i in range(4):
        task, q0 = tasks.task(i), tasks.q0[i]
        look = run_cost(simulate_fast(tasks.robot, task, Scheme(method, window=LOOKAHEAD), q0), weighting)
        fixed = [
            run_cost(simulate_fast(tasks.robot, task, Scheme(method, preview=p), q0), weighting)
            for p in LOOKAHEAD.choices
        ]
        assert look <= min(fixed) * (1 + 1e-9)


@pytest.mark.slow
def test_lookahead_to_the_end_costs_no_more_than_any_of_its_candidates_held_fixed() -> None:
    """Continuing with the current window is a candidate at every decision, and its cost to the end
    is the run's: so the run's cost never exceeds the best candidate's fixed run, task by task."""
    tasks = random_tasks(8, 3, "evaluate")
    args = (tasks.robot, tasks.q0, tasks.direction, tasks.length, tasks.accel)
    cost = run_batch(*args, BatchControl("MBP", window=LOOKAHEAD))["torque_norm_sq_integral"]
    fixed = np.array(
        [
            run_batch(*args, BatchControl("MBP", preview=p))["torque_norm_sq_integral"]
            for p in LOOKAHEAD.choices
        ]
    )
    assert np.all(cost <= fixed.min(axis=0) * (1 + 1e-9))
    assert np.any(cost < fixed.min(axis=0) * (1 - 1e-3))  # and it does better on some task
    for i in range(2):
        single = simulate_fast(tasks.robot, tasks.task(i), Scheme("MBP", window=LOOKAHEAD), tasks.q0[i])
        assert single.metrics()["torque_norm_sq_integral"] == pytest.approx(cost[i], rel=1e-12)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"choices": ()},
        {"choices": (0, 5)},
        {"choices": (2.5,)},
        {"every": 0},
        {"horizon": -1},
        {"every": 10**7},
    ],
)
def test_a_bad_lookahead_is_one_line(kwargs: dict) -> None:
    with pytest.raises(ConfigError) as error:
        Lookahead(**kwargs)
    assert "\n" not in str(error.value)


class _OtherPlant:
    """A plant that is not the ideal one (it integrates as the ideal one does)."""

    name = "other"

    def __init__(self) -> None:
        from mintorque.simulation.plants import IdealPlant

        self._plant = IdealPlant()

    def reset(self, q0: np.ndarray) -> None:
        self._plant.reset(q0)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self._plant.state()

    def advance(self, tau: np.ndarray, qdd: np.ndarray, ts: float) -> None:
        self._plant.advance(tau, qdd, ts)


def test_a_changing_window_with_bounds_or_another_plant_is_refused(seed_short: tuple) -> None:
    arm, task, q0 = seed_short
    tasks = random_tasks(2, 0, "evaluate")
    lines = (tasks.direction, tasks.length, tasks.accel)
    for window in (LOOKAHEAD, ADAPTIVE):
        scheme = Scheme("MBP", window=window)
        with pytest.raises(ConfigError, match="ideal plant"):
            simulate_fast(arm, task, scheme, q0, bounded=True)
        with pytest.raises(ConfigError, match="ideal plant"):
            run_batch(arm, tasks.q0, *lines, BatchControl("MBP", window=window, bounded=True))
        with pytest.raises(ConfigError, match="ideal plant"):
            simulate(arm, task, scheme, q0, plant=_OtherPlant())


def test_lookahead_is_a_named_window_of_experiments() -> None:
    from mintorque.schemes.window import named_policy

    assert named_policy("lookahead") == LOOKAHEAD and not LOOKAHEAD.constant
    assert Scheme("MBP", window=LOOKAHEAD).preview == 200
