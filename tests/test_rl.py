"""The RL agent's environment, its exported policy and (with the rl extra) PPO's training."""

from __future__ import annotations

import numpy as np
import pytest

from mintorque import Scheme
from mintorque.cli import run
from mintorque.fast import BatchControl, run_batch, simulate_fast
from mintorque.learning.env import CHOICES, INTERVAL, PreviewWindowEnv
from mintorque.learning.tasks import random_tasks
from mintorque.schemes.window import FEATURES, Layer, WindowPolicy, named_policy


def _network(seed: int) -> WindowPolicy:
    """A random choice-head network over the windows of the environment."""
    rng = np.random.default_rng(seed)

    def layer(rows: int, cols: int) -> Layer:
        return Layer(tuple(map(tuple, rng.normal(size=(rows, cols)))), tuple(rng.normal(size=rows)))

    return WindowPolicy("net", layers=(layer(8, 7), layer(6, 8)), choices=CHOICES, every=INTERVAL)


def _play(env: PreviewWindowEnv, policy: WindowPolicy, tasks, i: int) -> tuple[float, dict, list[int]]:  # type: ignore[no-untyped-def]
    """One episode on task i with the policy's deterministic choices: (return, last info, windows)."""
    obs, _ = env.reset(options={"task": (tasks, i)})
    total, done, windows, info = 0.0, False, [], {}
    while not done:
        phi = env.phi()
        np.testing.assert_array_equal(obs, phi[1:].astype(np.float32))
        p = policy.window(phi)
        windows.append(p)
        obs, reward, done, _, info = env.step(np.int64(CHOICES.index(p)))
        total += float(reward)
    return total, info, windows


@pytest.mark.slow  # compiles or loads the choice-head rollout
@pytest.mark.parametrize("policy", ["random", "rl"])
def test_episode_is_the_compiled_rollout(policy: str) -> None:
    """An episode played with a policy's choices costs what the compiled rollout with that policy
    costs, and its return is minus the cost ratio to p = 100 minus the final-speed term."""
    window = _network(4) if policy == "random" else named_policy("rl")
    env = PreviewWindowEnv()
    tasks = random_tasks(3, 11, "train")
    args = (tasks.robot, tasks.q0, tasks.direction, tasks.length, tasks.accel)
    ref = run_batch(*args, BatchControl("MBP", preview=100))["torque_norm_sq_integral"]
    batch = run_batch(*args, BatchControl("MBP", window=window))
    for i in range(len(tasks)):
        total, info, windows = _play(env, window, tasks, i)
        run = simulate_fast(tasks.robot, tasks.task(i), Scheme("MBP", window=window), tasks.q0[i])
        assert not run.diverged and not info["diverged"]
        cost = float(np.sum(run.tau**2) * run.ts)
        assert info["cost"] == pytest.approx(cost, rel=1e-9)
        assert env.reference_cost == pytest.approx(ref[i], rel=1e-12)
        assert set(windows) <= set(CHOICES) and len(windows) == -(-env.samples // INTERVAL)
        expected = -batch["torque_norm_sq_integral"][i] / ref[i] - 0.05 * batch["final_joint_speed"][i]
        assert total == pytest.approx(expected, rel=1e-9)
        assert run.extra["preview_min"] == min(windows) and run.extra["preview_max"] == max(windows)


def test_fixed_window_episode_returns_minus_one() -> None:
    """Holding p = 100 throughout is the reference itself: a cost ratio of exactly one."""
    env = PreviewWindowEnv()
    env.reset(seed=5)
    done, info = False, {}
    while not done:
        _, _, done, _, info = env.step(np.int64(CHOICES.index(100)))
    assert info["cost_ratio"] == pytest.approx(1.0, rel=1e-9)


def test_environment_draws_training_tasks_and_observes_six_features() -> None:
    env = PreviewWindowEnv()
    assert env.observation_space.shape == (len(FEATURES) - 1,) and env.action_space.n == len(CHOICES)
    a, _ = env.reset(seed=2)
    b, _ = PreviewWindowEnv().reset(seed=2)
    np.testing.assert_array_equal(a, b)  # seeded
    assert a.dtype == np.float32 and env.observation_space.contains(a)
    with pytest.raises(ValueError, match="interval"):
        PreviewWindowEnv(interval=0)


def test_shipped_rl_policy_is_a_choice_network() -> None:
    policy = named_policy("rl")
    assert policy.name == "rl" and policy.choices == CHOICES and policy.every == INTERVAL
    assert policy.dims == (len(FEATURES), 32, 32, len(CHOICES))
    assert all(v == 0.0 for row in policy.layers[0].weight for v in row[:1])  # the bias enters as b₁
    again = WindowPolicy.from_json(policy.to_json())
    assert again == policy
    assert not policy.constant


@pytest.mark.parametrize(
    "argv",
    [
        ["train-preview", "--algorithm", "ppo", "--steps", "10"],
        ["train-compare", "--rollouts", "10", "--seeds", "1"],
    ],
)
def test_ppo_without_the_extra_is_one_line_and_status_2(argv, tmp_path, capsys, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from mintorque.learning import rl

    monkeypatch.setattr(rl, "available", lambda: False)
    out = tmp_path / "out"
    assert run([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "pip install -e '.[rl]'" in err and "make setup-rl" in err
    assert not out.exists()


def test_bad_algorithm_is_status_2(capsys) -> None:  # type: ignore[no-untyped-def]
    assert run(["train-preview", "--algorithm", "dqn"]) == 2
    assert "\n" not in capsys.readouterr().err.strip()


@pytest.mark.rl
@pytest.mark.slow  # a short PPO training
def test_exported_actor_chooses_what_ppo_predicts() -> None:
    pytest.importorskip("stable_baselines3")
    from mintorque.learning.rl import train_ppo

    result = train_ppo(steps=2048, seed=3)
    assert result.steps >= 2048 and result.episodes
    assert [e.rollouts for e in result.episodes] == list(range(1, len(result.episodes) + 1))
    rng = np.random.default_rng(0)
    scale = np.array([0.5, 0.05, 1.0, 2.0, 0.5, 1.0])
    obs = (np.abs(rng.normal(size=(300, 6))) * scale).astype(np.float32)
    predicted, _ = result.model.predict(obs, deterministic=True)
    policy = WindowPolicy.from_json(result.policy.to_json())
    import torch

    with torch.no_grad():
        logits = result.model.policy.get_distribution(torch.as_tensor(obs)).distribution.logits.numpy()
    top2 = np.sort(logits, axis=1)[:, -2:]
    for o, a, (second, first) in zip(obs, predicted, top2, strict=True):
        mine = CHOICES.index(policy.window(np.r_[1.0, o.astype(float)]))
        assert mine == int(a) or first - second < 1e-5


@pytest.mark.rl
@pytest.mark.slow  # two short trainings
def test_train_compare_writes_curves_and_figure(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("stable_baselines3")
    import csv

    out = tmp_path / "compare"
    assert run(["train-compare", "--rollouts", "40", "--seeds", "1", "--tasks", "5", "--out", str(out)]) == 0
    curves = list(csv.DictReader((out / "curves.csv").open()))
    assert {r["algorithm"] for r in curves} == {"cma", "ppo"}
    assert all(float(r["mean_cost_ratio"]) > 0 for r in curves)
    summary = list(csv.DictReader((out / "summary.csv").open()))
    assert [r["algorithm"] for r in summary] == ["cma", "ppo"]
    assert (out / "learning_curves.png").stat().st_size > 0
    for name in ("cma_seed0.json", "ppo_seed0.json"):
        assert WindowPolicy.from_json((out / "policies" / name).read_text()).name


@pytest.mark.rl
@pytest.mark.slow  # a short PPO training
def test_train_preview_ppo_writes_a_policy(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("stable_baselines3")
    from mintorque.schemes.window import load_policy

    out = tmp_path / "rl.json"
    assert run(["train-preview", "--algorithm", "ppo", "--steps", "512", "--out", str(out)]) == 0
    policy = load_policy(out)
    assert policy.choices == CHOICES and policy.dims == (len(FEATURES), 32, 32, len(CHOICES))
