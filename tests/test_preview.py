"""Preview windows that change from step to step: fixed, adaptive and learned policies."""

from __future__ import annotations

import numpy as np
import pytest

from mintorque import LineTask, PlanarArm, Scheme
from mintorque.cli import run
from mintorque.fast import BatchControl, run_batch, simulate_fast
from mintorque.robots import SEED_Q0_DEG
from mintorque.schemes.window import WindowPolicy, learned, named_policy
from mintorque.simulation import simulate


@pytest.fixture(scope="module")
def seed_short() -> tuple[PlanarArm, LineTask, np.ndarray]:
    arm = PlanarArm.seed()
    q0 = np.radians(SEED_Q0_DEG)
    return arm, LineTask.seed("short", arm.f(q0)), q0


class _Constant(WindowPolicy):
    """A policy whose features are computed but whose output never changes (θ₁… ≠ 0, p_min = p_max)."""

    @property
    def constant(self) -> bool:
        return False


@pytest.mark.slow  # a second or more
@pytest.mark.parametrize("method", ["MBP", "MBIWP", "MBSIWP"])
def test_constant_window_is_the_fixed_scheme(method: str, seed_short: tuple) -> None:
    arm, task, q0 = seed_short
    fixed = Scheme(method, preview=37)
    for policy in (WindowPolicy("c", (37.0, 0.0, 0.0, 0.0, 0.0), 1, 200), WindowPolicy.fixed(37)):
        assert Scheme(method, window=policy) == fixed  # a constant policy is the fixed window
    varying = Scheme(method, preview=37)
    object.__setattr__(varying, "window", _Constant("c", (37.0, 5.0, 5.0, 5.0, 5.0), 37, 37))
    a, b = simulate(arm, task, fixed, q0), simulate(arm, task, varying, q0)
    np.testing.assert_array_equal(a.tau, b.tau)
    assert b.extra["preview_min"] == b.extra["preview_max"] == 37
    fa, fb = simulate_fast(arm, task, fixed, q0), simulate_fast(arm, task, varying, q0)
    np.testing.assert_array_equal(fa.tau, fb.tau)
    args = (arm, q0[None, :], task.direction, task.length, task.profile.accel)
    ba = run_batch(*args, BatchControl(method, preview=37))
    bb = run_batch(*args, BatchControl(method, window=_Constant("c", (37.0, 1.0, 1.0, 1.0, 1.0), 37, 37)))
    assert ba["torque_norm_sq_integral"][0] == bb["torque_norm_sq_integral"][0]
    assert bb["preview_min"][0] == bb["preview_max"][0] == 37


@pytest.mark.parametrize("method", ["MBP", "MBIWP", "MBSIWP"])
@pytest.mark.parametrize("policy", ["adaptive", "learned"])
def test_changing_window_compiled_equals_reference(method: str, policy: str, seed_short: tuple) -> None:
    arm, task, q0 = seed_short
    scheme = Scheme(method, damping=10.0 if method == "MBIWP" else 0.0, window=named_policy(policy))
    a, b = simulate_fast(arm, task, scheme, q0), simulate(arm, task, scheme, q0)
    assert a.extra == b.extra
    window = named_policy(policy)
    assert window.p_min <= a.extra["preview_min"] < a.extra["preview_max"] <= window.p_max
    np.testing.assert_allclose(a.tau, b.tau, rtol=1e-7, atol=1e-7 * np.abs(b.tau).max())


def test_learned_policy_ships_with_the_package() -> None:
    policy = learned()
    assert policy.name == "learned" and 1 <= policy.p_min <= policy.p_max


def test_bad_preview_is_one_line_and_status_2(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    bad = tmp_path / "bad.toml"
    bad.write_text('[control]\npreview = "sometimes"\n')
    assert run(["simulate", str(bad), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "control.preview" in err


@pytest.mark.slow  # a second or more
def test_adaptive_experiment_reports_the_window(tmp_path) -> None:  # type: ignore[no-untyped-def]
    good = tmp_path / "adaptive.toml"
    good.write_text('[task]\npath = "short"\n[control]\npreview = "adaptive"\n')
    assert run(["simulate", str(good), "--out", str(tmp_path / "out")]) == 0
    text = (tmp_path / "out" / "metrics.csv").read_text()
    header, row = text.splitlines()[:2]
    assert "preview_mean" in header and "adaptive" in row


def test_environment_passes_gymnasium_checker() -> None:
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    from mintorque.learning.env import ENV_ID

    env = gym.make(ENV_ID)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=3)
    total, done = 0.0, False
    while not done:
        obs, reward, done, _, _ = env.step(env.action_space.sample())
        total += float(reward)
        assert env.observation_space.contains(obs)
    assert total < 0


@pytest.mark.slow  # a CMA-ES training
def test_training_writes_a_policy_that_loads(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "policy.json"
    assert run(["train-preview", "--steps", "200", "--tasks", "4", "--out", str(out)]) == 0
    from mintorque.schemes.window import load_policy

    policy = load_policy(out)
    assert policy.p_min >= 1 and len(policy.theta) == 5


@pytest.mark.slow
def test_evaluate_preview_on_two_sets(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    """Per set: every fixed window, adaptive, learned and rl, a verdict for each changing window
    against the set's best fixed one, and a figure."""
    import csv

    out = tmp_path / "eval"
    args = ["evaluate-preview", "--tasks", "2", "--set", "lines:5", "--set", "harder:1", "--out", str(out)]
    assert run(args) == 0
    summary = list(csv.DictReader((out / "summary.csv").open()))
    assert [r["set"] for r in summary] == ["lines:5"] * 11 + ["harder:1"] * 11
    assert [r["window"] for r in summary[:11]] == [
        "1",
        "10",
        "20",
        "50",
        "100",
        "150",
        "200",
        "adaptive",
        "learned",
        "rl",
        "lookahead",
    ]
    for r in summary:
        assert float(r["worst_cost_ratio"]) >= float(r["median_cost_ratio"]) > 0
        if r["window"] in ("100", "lookahead"):  # two of the optimum's starts: never below it
            assert float(r["median_cost_ratio"]) >= 1.0 - 1e-6
    verdicts = list(csv.DictReader((out / "verdicts.csv").open()))
    assert [(v["set"], v["window"]) for v in verdicts] == [
        (s, w) for s in ("lines:5", "harder:1") for w in ("adaptive", "learned", "rl", "lookahead")
    ]
    for v in verdicts:
        fixed = [r for r in summary if r["set"] == v["set"] and r["window"].isdigit()]
        best = min(fixed, key=lambda r: float(r["mean_cost_ratio"]))
        assert v["best_fixed_window"] == best["window"]
        assert float(v["best_fixed_worst_cost_ratio"]) == float(best["worst_cost_ratio"])
        assert 0 <= int(v["tasks_won"]) <= int(v["tasks"]) == 2
    tasks = list(csv.DictReader((out / "tasks.csv").open()))
    assert len(tasks) == 22 * 2
    assert (out / "cost_ratio.png").stat().st_size > 0
    text = capsys.readouterr().out
    for v in verdicts:  # the printed verdict says what verdicts.csv holds
        line = next(x for x in text.splitlines() if x.startswith(f"{v['set']} MBP {v['window']}: "))
        assert f"(p = {v['best_fixed_window']}) on {v['tasks_won']} of 2 tasks" in line
        assert line.endswith("wins the set") == (v["wins_set"] == "True")


@pytest.mark.slow
def test_evaluate_preview_adds_the_receding_horizons(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    """Both receding horizons run on every task of the set, none diverges, and each is scored
    against the same optimum as the windows."""
    import csv

    out = tmp_path / "eval"
    assert run(["evaluate-preview", "--tasks", "2", "--set", "lines:5", "--out", str(out), "--receding"]) == 0
    rows = {r["window"]: r for r in csv.DictReader((out / "summary.csv").open())}
    assert len(rows) == 11 + 2
    for name in ("RH", "RH-long"):
        assert rows[name]["diverged"] == "0" and 0 < float(rows[name]["mean_cost_ratio"]) < 10
    verdicts = {v["window"]: v for v in csv.DictReader((out / "verdicts.csv").open())}
    text = capsys.readouterr().out
    for name in ("RH", "RH-long"):
        v = verdicts[name]
        assert (
            f"lines:5 MBP {name}: beats the best fixed window "
            f"(p = {v['best_fixed_window']}) on {v['tasks_won']} of 2" in text
        )
        assert float(v["mean_gain"]) == pytest.approx(
            1 - float(rows[name]["mean_cost_ratio"]) / float(rows[v["best_fixed_window"]]["mean_cost_ratio"])
        )


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--set", "circles:0"], "lines:S or harder:S"),
        (["--set", "lines:-1"], "lines:S or harder:S"),
        (["--set", "lines:99999999999"], "lines:S or harder:S"),
        (["--set", "lines:0\n"], "lines:S or harder:S"),
    ],
)
def test_evaluate_preview_bad_set_is_one_line(tmp_path, capsys, args, words) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "e"
    assert run(["evaluate-preview", "--tasks", "1", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and words in err and not out.exists()


def test_evaluate_preview_policy_named_like_a_row_is_refused(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    policy = tmp_path / "learned.json"
    policy.write_text(WindowPolicy.fixed(30).to_json())
    out = tmp_path / "e"
    assert run(["evaluate-preview", "--tasks", "1", "--policy", str(policy), "--out", str(out)]) == 2
    assert "already" in capsys.readouterr().err and not out.exists()


@pytest.mark.parametrize("stem", ["30", "RH", "lookahead"])
def test_evaluate_preview_policy_named_like_a_fixed_window_or_a_horizon_is_refused(
    tmp_path, capsys, stem
) -> None:  # type: ignore[no-untyped-def]
    policy = tmp_path / f"{stem}.json"
    policy.write_text(WindowPolicy("x", (30.0, 1.0), 10, 200).to_json())
    out = tmp_path / "e"
    assert run(["evaluate-preview", "--tasks", "1", "--policy", str(policy), "--out", str(out)]) == 2
    assert "already" in capsys.readouterr().err and not out.exists()


def test_set_names_are_canonical() -> None:
    from mintorque.exceptions import ConfigError
    from mintorque.learning.evaluate import set_name

    assert set_name("lines:07") == set_name("lines:7") == "lines:7"
    for bad in ("lines:\u0663", "lines:\uff13", "lines:", "harder:4294967296"):
        with pytest.raises(ConfigError):
            set_name(bad)


def test_policy_file_that_does_not_parse_is_one_line_and_status_2(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert run(["evaluate-preview", "--tasks", "1", "--policy", str(bad), "--out", str(tmp_path / "e")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "not a window policy" in err


def test_training_and_evaluation_tasks_differ() -> None:
    from mintorque.learning.tasks import random_tasks

    a, b = random_tasks(5, 0, "train"), random_tasks(5, 0, "evaluate")
    assert not np.allclose(a.q0, b.q0)
    np.testing.assert_array_equal(random_tasks(5, 0, "train").q0, a.q0)
