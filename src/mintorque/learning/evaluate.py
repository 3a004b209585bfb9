"""Fixed, adaptive and learned windows on held-out random tasks, against the whole-trajectory optimum.

For every task of the stream (seed, "evaluate") — never the training one — the optimum of
Σ‖τ‖²_W T_s (W of the scheme, `mintorque.optimum.multistart` from a few local runs) is solved once;
every window's run is then scored by cost_ratio = its cost / the optimum's.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mintorque.fast.simulate import run_batch, simulate_fast
from mintorque.files import PNG_SOFTWARE, results_folder
from mintorque.learning.tasks import TaskSet, random_tasks
from mintorque.optimum import OptimumError, TrajectoryProblem, multistart
from mintorque.report.outputs import write_rows
from mintorque.schemes.objectives import Weighting
from mintorque.schemes.registry import method as lookup_method
from mintorque.schemes.window import ADAPTIVE, WindowPolicy, learned

FIXED_WINDOWS = (1, 10, 50, 100, 200)


@dataclass(frozen=True)
class Row:
    """One window on all tasks: the cost ratios (inf where the run diverged) and final joint speeds."""

    method: str
    window: str
    ratio: np.ndarray
    final_speed: np.ndarray
    preview_mean: float

    @property
    def diverged(self) -> int:
        return int(np.sum(~np.isfinite(self.ratio)))

    def summary(self) -> dict[str, float | int | str]:
        good = np.isfinite(self.ratio)
        return {
            "method": self.method,
            "window": self.window,
            "mean_cost_ratio": float(self.ratio[good].mean()) if good.any() else float("nan"),
            "median_cost_ratio": float(np.median(self.ratio[good])) if good.any() else float("nan"),
            "worst_cost_ratio": float(self.ratio[good].max()) if good.any() else float("nan"),
            "diverged": self.diverged,
            "mean_final_joint_speed": float(self.final_speed[good].mean()) if good.any() else float("nan"),
            "mean_window": self.preview_mean,
        }


def optimum_costs(tasks: TaskSet, method: str, progress: Callable[[int], None] | None = None) -> np.ndarray:
    """The whole-trajectory optimum's cost of every task (W of `method`), nan where no start converged."""
    weighting = lookup_method(method).weighting
    costs = np.full(len(tasks), np.nan)
    for i in range(len(tasks)):
        task, q0 = tasks.task(i), tasks.q0[i]
        problem = TrajectoryProblem(tasks.robot, task, tuple(q0), weighting)
        starts = [
            simulate_fast(tasks.robot, task, problem.scheme(m, d), q0)
            for m, d in ((method, 0.0), (method, 10.0), ("MTN", 0.0))
        ]
        with contextlib.suppress(OptimumError):  # left nan: that task has no optimum to compare with
            costs[i] = multistart(problem, starts=starts).cost
        if progress is not None:
            progress(1)
    return costs


def window_rows(
    tasks: TaskSet, optimum: np.ndarray, method: str, policies: Sequence[WindowPolicy]
) -> list[Row]:
    """Each window's run on every task, scored against the optimum: one compiled batch per window
    when W = I (its cost is a metric of the batch), else one compiled run per task (whose weighted
    cost needs the time series)."""
    from mintorque.optimum import run_cost
    from mintorque.schemes.scheme import Scheme

    weighting = lookup_method(method).weighting
    rows = []
    for policy in policies:
        window = None if policy.constant else policy
        p = policy.fixed_window if policy.constant else 100
        if weighting is Weighting.I:
            lines = (tasks.direction, tasks.length, tasks.accel)
            r = run_batch(tasks.robot, tasks.q0, *lines, method, preview=p, window=window)
            cost, diverged = r["torque_norm_sq_integral"], r["diverged"]
            final, windows = r["final_joint_speed"], r["preview_mean"]
        else:
            scheme = Scheme(method, preview=p, window=window)
            runs = [simulate_fast(tasks.robot, tasks.task(i), scheme, tasks.q0[i]) for i in range(len(tasks))]
            cost = np.array([run_cost(run, weighting) for run in runs])
            diverged = np.array([run.diverged for run in runs])
            final = np.array([run.metrics()["final_joint_speed"] for run in runs], dtype=float)
            windows = np.array([run.extra["preview_mean"] for run in runs], dtype=float)
        ratio = np.where(diverged, np.inf, cost / optimum)
        rows.append(Row(method, policy.name, ratio, final, float(np.mean(windows))))
    return rows


def receding_rows(tasks: TaskSet, optimum: np.ndarray, method: str) -> list[Row]:
    """The receding horizons of `mintorque.schemes.registry.HORIZONS` with the W of `method` (free
    end), one run per task, scored against the same optimum; their window is their label."""
    from mintorque.optimum import run_cost, simulate_receding
    from mintorque.schemes.receding import RecedingHorizon
    from mintorque.schemes.registry import HORIZONS

    weighting = lookup_method(method).weighting
    rows = []
    for label, knots in HORIZONS:
        horizon = RecedingHorizon(weighting, knots)
        runs = [
            simulate_receding(tasks.robot, tasks.task(i), horizon, tasks.q0[i]) for i in range(len(tasks))
        ]
        cost = np.array([run_cost(run, weighting) for run in runs])
        diverged = np.array([run.diverged for run in runs])
        final = np.array([run.metrics()["final_joint_speed"] for run in runs], dtype=float)
        rows.append(Row(method, label, np.where(diverged, np.inf, cost / optimum), final, float("nan")))
    return rows


def evaluate(
    count: int = 20,
    seed: int = 0,
    methods: Sequence[str] = ("MBP",),
    policy: WindowPolicy | None = None,
    progress: Callable[[int], None] | None = None,
    receding: bool = False,
) -> tuple[TaskSet, list[Row]]:
    """All rows of the evaluation on `count` held-out tasks; with `receding`, the receding
    horizons of each method's W too."""
    tasks = random_tasks(count, seed, "evaluate")
    policies = [WindowPolicy.fixed(p) for p in FIXED_WINDOWS] + [ADAPTIVE, policy or learned()]
    rows: list[Row] = []
    for method in methods:
        optimum = optimum_costs(tasks, method, progress)
        rows += window_rows(tasks, optimum, method, policies)
        if receding:
            rows += receding_rows(tasks, optimum, method)
    return tasks, rows


def write(out: Path, rows: Sequence[Row], inputs: Sequence[Path] = ()) -> None:
    """summary.csv (one line per window), tasks.csv (every task's ratio) and cost_ratio.png, as a
    results folder (`mintorque.files.results_folder`)."""
    with results_folder(out, {"command": "evaluate-preview"}, inputs) as tmp:
        _write(tmp, rows)


def _write(out: Path, rows: Sequence[Row]) -> None:
    import matplotlib.pyplot as plt

    summaries = [r.summary() for r in rows]
    write_rows(out / "summary.csv", summaries)
    write_rows(
        out / "tasks.csv",
        [
            {
                "method": r.method,
                "window": r.window,
                "task": i,
                "cost_ratio": float(v),
                "final_joint_speed": float(s),
            }
            for r in rows
            for i, (v, s) in enumerate(zip(r.ratio, r.final_speed, strict=True))
        ],
    )
    fig, ax = plt.subplots(figsize=(7, 3.5), layout="constrained")
    labels = [f"{r.method} p={r.window}" if r.window.isdigit() else f"{r.method} {r.window}" for r in rows]
    means = [float(s["mean_cost_ratio"]) for s in summaries]
    worst = [float(s["worst_cost_ratio"]) for s in summaries]
    x = np.arange(len(rows))
    ax.bar(x, means, color="#1f77b4", label="mean")
    ax.scatter(x, worst, color="#d62728", marker="_", s=200, label="worst", zorder=3)
    ax.axhline(1.0, color="black", linestyle=":", linewidth=1, label="optimum")
    ax.set_xticks(x, labels, rotation=30, ha="right")
    ax.set_ylabel("cost ratio (run / optimum)")
    ax.set_yscale("log")
    ax.set_ylim(bottom=min(0.95, *means))
    ax.legend()
    fig.savefig(out / "cost_ratio.png", dpi=120, metadata={"Software": PNG_SOFTWARE})
    plt.close(fig)


def wins(rows: Sequence[Row], name: str) -> tuple[str, int, int, float]:
    """(the best fixed window by mean ratio, tasks where `name` beats it, tasks, relative mean gain)."""
    fixed = [r for r in rows if r.window.isdigit()]
    best = min(fixed, key=lambda r: float(r.summary()["mean_cost_ratio"]))
    row = next(r for r in rows if r.window == name and r.method == best.method)
    both = np.isfinite(best.ratio) & np.isfinite(row.ratio)
    gain = (
        1.0 - float(row.ratio[both].mean()) / float(best.ratio[both].mean()) if both.any() else float("nan")
    )
    return best.window, int(np.sum(row.ratio[both] < best.ratio[both])), len(row.ratio), gain
