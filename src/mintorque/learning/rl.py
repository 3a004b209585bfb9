"""The RL agent: PPO (stable-baselines3, on CPU) over the preview window, and its comparison with CMA-ES.

PPO maximises the expected return of `mintorque/PreviewWindow-v0` (`mintorque.learning.env`),

    E[Σ_intervals r],   r = −(Σ ‖τ_k‖² T_s) / c_ref   (minus the cost ratio to p = 100),

with a categorical actor π(a | φ) = softmax(y(φ)), y = W_3 tanh(W_2 tanh(W_1 φ + b_1) + b_2) + b_3
(two tanh layers of 32) and a separate critic (two tanh layers of 64). The deterministic agent picks
argmax_a y(φ), which is a choice-head `WindowPolicy` with the same layers: `export` writes the
actor's weights as one, evaluated by the compiled rollouts like every other window policy.

`compare` trains PPO and CMA-ES (`mintorque.learning.train`) with the same number of rollouts
(episodes; one CMA-ES candidate costs `tasks` rollouts) for several seeds.

Needs the optional extra `rl` (`pip install -e '.[rl]'` or `make setup-rl`); `require` says so in
one line when it is missing.
"""

from __future__ import annotations

import contextlib
import importlib.util
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mintorque.exceptions import ConfigError
from mintorque.fast.batch import BatchControl, run_batch
from mintorque.files import PNG_SOFTWARE, results_folder
from mintorque.learning.env import CHOICES, INTERVAL, REFERENCE_WINDOW, PreviewWindowEnv
from mintorque.learning.tasks import TaskSet, random_tasks
from mintorque.report.outputs import write_rows
from mintorque.schemes.window import ADAPTIVE, FEATURES, Layer, WindowPolicy

#: environment copies stepped together (one process: a `DummyVecEnv`)
COPIES = 4
#: the actor's and the critic's hidden layers
ACTOR, CRITIC = (32, 32), (64, 64)
#: PPO's settings (the rest are stable-baselines3's defaults)
PPO_SETTINGS: dict[str, Any] = {
    "n_steps": 256,
    "batch_size": 256,
    "n_epochs": 10,
    "learning_rate": 3e-4,
    "gamma": 0.99,
    "gae_lambda": 0.95,
    "ent_coef": 0.01,
    "clip_range": 0.2,
}
#: the most environment steps of one episode (the longest training line over `interval`), for budgets
MAX_EPISODE_STEPS = 100
INSTALL_HINT = "PPO needs the optional extra rl: pip install -e '.[rl]' (or make setup-rl)"


class MissingExtra(ConfigError):
    """The `rl` extra (PyTorch, stable-baselines3) is not installed."""


def available() -> bool:
    """Whether stable-baselines3 and PyTorch can be imported."""
    return all(importlib.util.find_spec(name) is not None for name in ("stable_baselines3", "torch"))


def require() -> None:
    """Raise `MissingExtra` (one line: how to install it) unless the rl extra is installed."""
    if not available():
        raise MissingExtra(INSTALL_HINT)


@dataclass(frozen=True)
class Episode:
    """One finished training episode: its index (rollouts so far), return and cost ratio to p = 100."""

    rollouts: int
    ret: float
    cost_ratio: float
    diverged: bool


@dataclass
class PPOResult:
    policy: WindowPolicy
    model: Any
    episodes: list[Episode] = field(default_factory=list)
    steps: int = 0


def make_env(
    copies: int = COPIES, seed: int = 0, interval: int = INTERVAL, tasks: TaskSet | None = None
) -> Any:
    """`copies` environments in one process (a monitored `DummyVecEnv`), seeded seed, seed + 1, …"""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

    def one(i: int) -> Callable[[], PreviewWindowEnv]:
        def build() -> PreviewWindowEnv:
            env = PreviewWindowEnv(interval=interval, tasks=tasks)
            env.reset(seed=seed * 1000 + i)
            return env

        return build

    vec = DummyVecEnv([one(i) for i in range(copies)])
    vec.seed(seed * 1000)
    return VecMonitor(vec)


def export(model: Any, name: str = "rl", interval: int = INTERVAL) -> WindowPolicy:
    """The deterministic actor as a choice-head `WindowPolicy`: y = action_net(policy_net(φ₁…)),
    p = CHOICES[argmax y], chosen every `interval` samples. The bias feature φ₀ = 1 gets a zero
    column of the first layer (the observation is φ without it)."""
    import torch

    linear = [m for m in model.policy.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    linear.append(model.policy.action_net)
    layers = []
    for i, module in enumerate(linear):
        W = module.weight.detach().cpu().double().numpy()
        b = module.bias.detach().cpu().double().numpy()
        if i == 0:
            if W.shape[1] != len(FEATURES) - 1:
                raise ValueError(f"the actor takes {W.shape[1]} inputs, not the {len(FEATURES) - 1} features")
            W = np.hstack((np.zeros((W.shape[0], 1)), W))
        layers.append(Layer(tuple(map(tuple, W.tolist())), tuple(b.tolist())))
    return WindowPolicy(name, layers=tuple(layers), choices=CHOICES, every=interval)


def train_ppo(
    steps: int = 300_000,
    seed: int = 0,
    interval: int = INTERVAL,
    copies: int = COPIES,
    episodes: int | None = None,
    progress: Callable[[int], None] | None = None,
    on_episode: Callable[[Episode], None] | None = None,
    name: str = "rl",
) -> PPOResult:
    """PPO for `steps` environment steps (or until `episodes` episodes have finished, if given),
    seeded; every finished episode is logged (`on_episode`, `PPOResult.episodes`) with the number of
    rollouts so far. `progress` advances by environment steps, or by episodes when `episodes` is set."""
    require()
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)
    env = make_env(copies, seed, interval)
    model = PPO(
        "MlpPolicy",
        env,
        seed=seed,
        device="cpu",
        verbose=0,
        policy_kwargs={"net_arch": {"pi": list(ACTOR), "vf": list(CRITIC)}, "activation_fn": torch.nn.Tanh},
        **PPO_SETTINGS,
    )
    log: list[Episode] = []

    class Log(BaseCallback):
        def _on_step(self) -> bool:
            finished = 0
            for info, done in zip(self.locals["infos"], self.locals["dones"], strict=True):
                if done and "episode" in info:
                    if episodes is not None and len(log) >= episodes:
                        continue
                    item = Episode(
                        len(log) + 1,
                        float(info["episode"]["r"]),
                        float(info.get("cost_ratio", math.nan)),
                        bool(info.get("diverged", False)),
                    )
                    log.append(item)
                    finished += 1
                    if on_episode is not None:
                        on_episode(item)
            if progress is not None:
                progress(finished if episodes is not None else copies)
            return episodes is None or len(log) < episodes

    budget = steps if episodes is None else episodes * MAX_EPISODE_STEPS
    model.learn(total_timesteps=budget, callback=Log())
    env.close()
    return PPOResult(export(model, name, interval), model, log, int(model.num_timesteps))


def cost_ratios(policy: WindowPolicy | None, tasks: TaskSet, p: int = REFERENCE_WINDOW) -> np.ndarray:
    """Each task's cost Σ‖τ‖² T_s with `policy` (None: the fixed p) over its cost with the fixed
    window p = 100, from compiled batch rollouts; a diverged run counts 10."""
    args = (tasks.robot, tasks.q0, tasks.direction, tasks.length, tasks.accel)
    ref = run_batch(*args, BatchControl("MBP", preview=REFERENCE_WINDOW))["torque_norm_sq_integral"]
    control = BatchControl("MBP", window=policy) if policy is not None else BatchControl("MBP", preview=p)
    r = run_batch(*args, control)
    return np.where(r["diverged"], 10.0, r["torque_norm_sq_integral"] / ref)


# ---------------------------------------------------------------------------- PPO against CMA-ES


@dataclass(frozen=True)
class SeedRun:
    """One algorithm with one seed: its learning curve (rollouts, mean cost ratio) and its policy."""

    algorithm: str
    seed: int
    curve: list[tuple[int, float]]
    policy: WindowPolicy
    rollouts: int


@contextlib.contextmanager
def _recorded_cma(record: Callable[[WindowPolicy, Any, np.ndarray], None]) -> Iterator[None]:
    """Record every candidate `mintorque.learning.train.train` scores: its `score` is the one place
    a candidate's rollouts run, so it is wrapped for the duration (train has no callback of its own)."""
    from mintorque.learning import train as cma_module

    original = cma_module.score

    def scored(
        tasks: TaskSet, policy: WindowPolicy | None, reference: np.ndarray, method: str = "MBP"
    ) -> float:
        value = original(tasks, policy, reference, method)
        if policy is not None:
            record(policy, tasks, reference)
        return value

    cma_module.score = scored
    try:
        yield
    finally:
        cma_module.score = original


def _bins(points: Sequence[tuple[int, float]], size: int) -> list[tuple[int, float]]:
    """Means of consecutive groups of `size` rollouts: (rollouts at the group's end, mean)."""
    out = []
    for start in range(0, len(points), size):
        group = points[start : start + size]
        out.append((group[-1][0], float(np.mean([v for _, v in group]))))
    return out


def run_cma(rollouts: int, seed: int, tasks: int, progress: Callable[[int], None] | None = None) -> SeedRun:
    """CMA-ES with rollouts // tasks candidates (its last generation is scored whole, so up to a
    generation more); the curve is each generation's mean cost ratio."""
    from mintorque.learning.train import train

    per_candidate: list[tuple[int, float]] = []

    def record(policy: WindowPolicy, batch: Any, reference: np.ndarray) -> None:
        r = run_batch(
            batch.robot,
            batch.q0,
            batch.direction,
            batch.length,
            batch.accel,
            BatchControl(method="MBP", window=policy),
        )
        ratio = np.where(r["diverged"], 10.0, r["torque_norm_sq_integral"] / reference)
        per_candidate.append(((len(per_candidate) + 1) * tasks, float(ratio.mean())))

    candidates = max(rollouts // tasks, 1)
    with _recorded_cma(record):
        result = train(
            candidates, seed, tasks, progress=(lambda k: progress(k * tasks)) if progress else None
        )
    popsize = 4 + int(3 * math.log(len(result.policy.theta)))
    return SeedRun("cma", seed, _bins(per_candidate, popsize), result.policy, result.evaluations * tasks)


def run_ppo(
    rollouts: int, seed: int, bin_size: int, progress: Callable[[int], None] | None = None
) -> SeedRun:
    """PPO until `rollouts` episodes have finished; the curve is the mean cost ratio of each
    `bin_size` consecutive episodes."""
    result = train_ppo(seed=seed, episodes=rollouts, progress=progress, name="rl")
    points = [(e.rollouts, e.cost_ratio) for e in result.episodes]
    return SeedRun("ppo", seed, _bins(points, bin_size), result.policy, len(result.episodes))


def compare(
    rollouts: int,
    seeds: int,
    tasks: int = 24,
    progress: Callable[[int], None] | None = None,
) -> list[SeedRun]:
    """PPO and CMA-ES with the seeds 0 … seeds − 1, `rollouts` rollouts each (see the module docstring)."""
    require()
    runs = []
    cma_bin = (4 + int(3 * math.log(len(ADAPTIVE.theta)))) * tasks  # one CMA-ES generation, in rollouts
    for seed in range(seeds):
        runs.append(run_cma(rollouts, seed, tasks, progress))
        runs.append(run_ppo(rollouts, seed, cma_bin, progress))
    return runs


def summary(runs: Sequence[SeedRun], tasks: int, held_out: int = 40) -> list[dict[str, Any]]:
    """Per run: the final policy's mean cost ratio to p = 100 on the seed's training batch (the
    `tasks` tasks CMA-ES trained on) and on `held_out` tasks of (seed, "evaluate")."""
    rows = []
    for r in runs:
        train_ratio = cost_ratios(r.policy, random_tasks(tasks, r.seed, "train"))
        test_ratio = cost_ratios(r.policy, random_tasks(held_out, r.seed, "evaluate"))
        rows.append(
            {
                "algorithm": r.algorithm,
                "seed": r.seed,
                "rollouts": r.rollouts,
                "last_curve_ratio": r.curve[-1][1] if r.curve else math.nan,
                "final_train_ratio": float(train_ratio.mean()),
                "held_out_mean_ratio": float(test_ratio.mean()),
                "held_out_worst_ratio": float(test_ratio.max()),
            }
        )
    return rows


def write_compare(out: Path, runs: Sequence[SeedRun], tasks: int) -> list[dict[str, Any]]:
    """curves.csv, summary.csv, learning_curves.png and each run's policy (policies/…json), as a
    results folder (`mintorque.files.results_folder`)."""
    rows = summary(runs, tasks)
    with results_folder(out, {"command": "train-compare"}) as tmp:
        write_rows(
            tmp / "curves.csv",
            [
                {"algorithm": r.algorithm, "seed": r.seed, "rollouts": n, "mean_cost_ratio": v}
                for r in runs
                for n, v in r.curve
            ],
        )
        write_rows(tmp / "summary.csv", rows)
        (tmp / "policies").mkdir()
        for r in runs:
            (tmp / "policies" / f"{r.algorithm}_seed{r.seed}.json").write_text(r.policy.to_json())
        plot_curves(tmp / "learning_curves.png", runs)
    return rows


def plot_curves(path: Path, runs: Sequence[SeedRun]) -> None:
    """Return (−mean cost ratio to p = 100) against rollouts, one line per seed, one colour per algorithm."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {"cma": "tab:blue", "ppo": "tab:orange"}
    labels = {"cma": "CMA-ES (linear θ)", "ppo": "PPO (tanh 32-32, choice head)"}
    fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
    shown: set[str] = set()
    for r in runs:
        if not r.curve:
            continue
        x, y = zip(*r.curve, strict=True)
        label = labels[r.algorithm] if r.algorithm not in shown else None
        shown.add(r.algorithm)
        ax.plot(x, -np.asarray(y), color=colours[r.algorithm], alpha=0.8, lw=1.2, label=label)
    ax.axhline(-1.0, color="grey", lw=0.8, ls="--", label="fixed p = 100")
    ax.set_xlabel("rollouts (episodes) so far")
    ax.set_ylabel("return = −(training cost ratio to p = 100)")
    ax.set_title("PPO and CMA-ES at equal rollouts, one line per seed")
    ax.legend(loc="best", framealpha=0.9)
    ax.grid(alpha=0.3)
    fig.savefig(path, dpi=120, metadata={"Software": PNG_SOFTWARE})
    plt.close(fig)
