"""Fixed, adaptive and learned windows on held-out task sets, against the whole-trajectory optimum.

A held-out set is drawn from a stream the training never sees (`held_out`):

    lines:S     random lines of the seed's 3R, stream (S, "evaluate") (`mintorque.learning.tasks`)
    harder:S    random circles and waypoint paths of the seed's 3R, stream (S, "harder")
                (`mintorque.learning.harder`)

For every task the optimum of Σ‖τ‖²_W T_s (W of the scheme, `mintorque.optimum.multistart` from
four local runs, `optimum_costs`) is solved once; every window's run is scored by

    cost ratio = its cost / the optimum's cost       (inf where the run diverged).

The problem is not convex: the optimum is the best local optimum from those starts, and a run
that finds a better one (a receding horizon can) scores below 1.

The strongest fixed opponent of a set is the fixed window of least mean cost ratio on that set,
chosen in hindsight (`best_fixed`); a changing window wins a set when its mean cost ratio is
below that window's and its worst task is no worse than that window's worst task (`verdict`).
"""

from __future__ import annotations

import contextlib
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mintorque.exceptions import ConfigError
from mintorque.fast.simulate import simulate_fast
from mintorque.files import PNG_SOFTWARE, results_folder
from mintorque.optimum import OptimumError, TrajectoryProblem, multistart, run_cost
from mintorque.report.outputs import write_rows
from mintorque.robots.base import Array, Robot
from mintorque.schemes.registry import method as lookup_method
from mintorque.schemes.scheme import Scheme
from mintorque.schemes.window import ADAPTIVE, LOOKAHEAD, Lookahead, WindowPolicy, learned, rl
from mintorque.tasks import Task

#: the fixed windows every set is run with; the best of them on a set is its strongest fixed opponent
FIXED_WINDOWS = (1, 10, 20, 50, 100, 150, 200)
#: the held-out sets of `mintorque evaluate-preview` by default: two of lines, one of harder tasks
DEFAULT_SETS = ("lines:0", "lines:7", "harder:0")
#: the most tasks of one set (each one costs a whole-trajectory optimum)
MAX_TASKS = 10_000
_SET = re.compile(r"(lines|harder):([0-9]{1,10})")


@dataclass(frozen=True)
class HeldOut:
    """A held-out set: its name, the arm, and each task with its start q0."""

    name: str
    robot: Robot
    tasks: tuple[Task, ...]
    starts: tuple[Array, ...]

    def __len__(self) -> int:
        return len(self.tasks)


def set_name(spec: str) -> str:
    """The one name of the set `lines:S` or `harder:S` (lines:07 is lines:7)."""
    match = _SET.fullmatch(spec)
    if match is None or int(match.group(2)) >= 2**32:
        raise ConfigError(f"--set: lines:S or harder:S with a seed 0 ≤ S < 2³², got {spec!r}")
    return f"{match.group(1)}:{int(match.group(2))}"


def held_out(spec: str, count: int) -> HeldOut:
    """The set `lines:S` or `harder:S` (see the module docstring) of `count` tasks."""
    from mintorque.learning.harder import harder_tasks
    from mintorque.learning.tasks import random_tasks

    spec = set_name(spec)
    if not 1 <= count <= MAX_TASKS:
        raise ConfigError(f"--tasks: 1 … {MAX_TASKS:,} tasks per set, got {count}")
    kind, _, number = spec.partition(":")
    seed = int(number)
    if kind == "lines":
        lines = random_tasks(count, seed, "evaluate")
        tasks = tuple(lines.task(i) for i in range(count))
        return HeldOut(spec, lines.robot, tasks, tuple(lines.q0))
    items = harder_tasks(count, seed)
    from mintorque.robots.planar import PlanarArm

    return HeldOut(spec, PlanarArm.seed(), tuple(t.task for t in items), tuple(t.q0 for t in items))


@dataclass(frozen=True)
class Row:
    """One window on one set: the cost ratios (inf where the run diverged, nan where the task has
    no optimum) and final joint speeds, task by task."""

    set: str
    method: str
    window: str
    ratio: np.ndarray
    final_speed: np.ndarray
    preview_mean: float
    #: a fixed window (the opponents a changing one is measured against)
    fixed: bool = False

    @property
    def diverged(self) -> int:
        return int(np.sum(np.isinf(self.ratio)))

    def summary(self) -> dict[str, float | int | str]:
        good = np.isfinite(self.ratio)
        worst = float(self.ratio[~np.isnan(self.ratio)].max()) if good.any() else float("nan")

        def stat(f: Callable[[np.ndarray], float]) -> float:
            return float(f(self.ratio[good])) if good.any() else float("nan")

        return {
            "set": self.set,
            "method": self.method,
            "window": self.window,
            "mean_cost_ratio": stat(np.mean) if not self.diverged else float("inf"),
            "median_cost_ratio": stat(np.median),
            "worst_cost_ratio": worst,
            "diverged": self.diverged,
            "mean_final_joint_speed": float(self.final_speed[good].mean()) if good.any() else float("nan"),
            "mean_window": self.preview_mean,
        }


def optimum_costs(tasks: HeldOut, method: str, progress: Callable[[int], None] | None = None) -> np.ndarray:
    """The whole-trajectory optimum's cost of every task (W of `method`): the best local optimum
    from four starts, the method's runs undamped and damped (d = 10), MTN's and the method's with
    the look-ahead window; nan where no start converged."""
    weighting = lookup_method(method).weighting
    costs = np.full(len(tasks), np.nan)
    for i, (task, q0) in enumerate(zip(tasks.tasks, tasks.starts, strict=True)):
        problem = TrajectoryProblem(tasks.robot, task, tuple(q0), weighting)
        starts = [
            simulate_fast(tasks.robot, task, problem.scheme(m, d), q0)
            for m, d in ((method, 0.0), (method, 10.0), ("MTN", 0.0))
        ]
        starts.append(simulate_fast(tasks.robot, task, Scheme(method, window=LOOKAHEAD), q0))
        with contextlib.suppress(OptimumError):  # left nan: that task has no optimum to compare with
            costs[i] = multistart(problem, starts=starts).cost
        if progress is not None:
            progress(1)
    return costs


def window_rows(
    tasks: HeldOut, optimum: np.ndarray, method: str, policies: Sequence[WindowPolicy | Lookahead]
) -> list[Row]:
    """Each window's compiled run on every task of the set, scored against the optimum."""
    weighting = lookup_method(method).weighting
    rows = []
    for policy in policies:
        scheme = Scheme(method, window=policy)
        runs = [
            simulate_fast(tasks.robot, t, scheme, q0) for t, q0 in zip(tasks.tasks, tasks.starts, strict=True)
        ]
        cost = np.array([run_cost(run, weighting) for run in runs])
        diverged = np.array([run.diverged for run in runs])
        final = np.array([run.metrics()["final_joint_speed"] for run in runs], dtype=float)
        windows = [run.extra.get("preview_mean", scheme.preview) for run in runs]
        ratio = np.where(diverged, np.inf, cost / optimum)
        mean_window = float(np.mean(np.asarray(windows, float)))
        rows.append(Row(tasks.name, method, policy.name, ratio, final, mean_window, policy.constant))
    return rows


def receding_rows(tasks: HeldOut, optimum: np.ndarray, method: str) -> list[Row]:
    """The receding horizons of `mintorque.schemes.registry.HORIZONS` with the W of `method` (free
    end), one run per task, scored against the same optimum; their window is their label."""
    from mintorque.optimum import RecedingController
    from mintorque.schemes.receding import RecedingHorizon
    from mintorque.schemes.registry import HORIZONS

    weighting = lookup_method(method).weighting
    rows = []
    for label, knots in HORIZONS:
        horizon = RecedingHorizon(weighting, knots)
        runs = [
            RecedingController(tasks.robot, t, horizon).run(q0)
            for t, q0 in zip(tasks.tasks, tasks.starts, strict=True)
        ]
        cost = np.array([run_cost(run, weighting) for run in runs])
        diverged = np.array([run.diverged for run in runs])
        final = np.array([run.metrics()["final_joint_speed"] for run in runs], dtype=float)
        ratio = np.where(diverged, np.inf, cost / optimum)
        rows.append(Row(tasks.name, method, label, ratio, final, float("nan")))
    return rows


def default_policies() -> list[WindowPolicy | Lookahead]:
    """The fixed windows, the adaptive rule, the CMA-ES policy, the RL agent's and the look-ahead."""
    fixed: list[WindowPolicy | Lookahead] = [WindowPolicy.fixed(p) for p in FIXED_WINDOWS]
    return [*fixed, ADAPTIVE, learned(), rl(), LOOKAHEAD]


def evaluate(
    sets: Sequence[HeldOut],
    methods: Sequence[str] = ("MBP",),
    policies: Sequence[WindowPolicy | Lookahead] | None = None,
    progress: Callable[[int], None] | None = None,
    receding: bool = False,
) -> list[Row]:
    """Every window (default `default_policies`) on every set and method; with `receding`, the
    receding horizons of each method's W too. `progress` counts the optima solved."""
    policies = list(policies) if policies is not None else default_policies()
    rows: list[Row] = []
    for tasks in sets:
        for method in methods:
            optimum = optimum_costs(tasks, method, progress)
            rows += window_rows(tasks, optimum, method, policies)
            if receding:
                rows += receding_rows(tasks, optimum, method)
    return rows


def best_fixed(rows: Sequence[Row], set_name: str, method: str) -> Row:
    """The fixed window of least mean cost ratio on the set (chosen in hindsight)."""
    fixed = [r for r in rows if r.fixed and r.set == set_name and r.method == method]
    return min(fixed, key=lambda r: float(r.summary()["mean_cost_ratio"]))


@dataclass(frozen=True)
class Verdict:
    """A changing window against the best fixed one of its set: tasks won (of those both scored),
    the relative gain of the mean cost ratio, both worst tasks, and whether it wins the set."""

    set: str
    method: str
    window: str
    best_fixed: str
    won: int
    scored: int
    gain: float
    worst: float
    fixed_worst: float
    diverged: int

    @property
    def wins(self) -> bool:
        return self.diverged == 0 and self.gain > 0 and self.worst <= self.fixed_worst

    def row(self) -> dict[str, object]:
        return {
            "set": self.set,
            "method": self.method,
            "window": self.window,
            "best_fixed_window": self.best_fixed,
            "tasks_won": self.won,
            "tasks": self.scored,
            "mean_gain": self.gain,
            "worst_cost_ratio": self.worst,
            "best_fixed_worst_cost_ratio": self.fixed_worst,
            "diverged": self.diverged,
            "wins_set": self.wins,
        }


def verdicts(rows: Sequence[Row]) -> list[Verdict]:
    """Every changing window (and receding horizon) against the best fixed window of its set."""
    out = []
    for row in rows:
        if row.fixed:
            continue
        best = best_fixed(rows, row.set, row.method)
        both = np.isfinite(best.ratio) & np.isfinite(row.ratio)
        mean_best = float(best.ratio[both].mean()) if both.any() else float("nan")
        gain = 1.0 - float(row.ratio[both].mean()) / mean_best if both.any() else float("nan")
        worst, fixed_worst = (float(r.summary()["worst_cost_ratio"]) for r in (row, best))
        won = int(np.sum(row.ratio[both] < best.ratio[both]))
        out.append(
            Verdict(
                row.set,
                row.method,
                row.window,
                best.window,
                won,
                int(both.sum()),
                gain,
                worst,
                fixed_worst,
                row.diverged,
            )
        )
    return out


def write(out: Path, rows: Sequence[Row], inputs: Sequence[Path] = ()) -> None:
    """summary.csv (one line per set and window), tasks.csv (every task's ratio), verdicts.csv
    (each changing window against its set's best fixed one) and cost_ratio.png, as a results
    folder (`mintorque.files.results_folder`)."""
    with results_folder(out, {"command": "evaluate-preview"}, inputs) as tmp:
        _write(tmp, rows)


def _write(out: Path, rows: Sequence[Row]) -> None:
    write_rows(out / "summary.csv", [r.summary() for r in rows])
    write_rows(
        out / "tasks.csv",
        [
            {
                "set": r.set,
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
    write_rows(out / "verdicts.csv", [v.row() for v in verdicts(rows)])
    figure(rows).savefig(out / "cost_ratio.png", dpi=120, metadata={"Software": PNG_SOFTWARE})


def figure(rows: Sequence[Row]):  # type: ignore[no-untyped-def]
    """One panel per set and method: each changing window's and the best fixed window's cost
    ratio task by task, sorted (a diverged run drawn at the top of the panel)."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator, NullFormatter, ScalarFormatter

    from mintorque.plots.style import WINDOW_COLORS

    panels = list(dict.fromkeys((r.set, r.method) for r in rows))
    fig, axes = plt.subplots(
        1, len(panels), figsize=(4.2 * len(panels), 3.6), layout="constrained", squeeze=False
    )
    palette = plt.get_cmap("tab10")
    for ax, (set_name, method) in zip(axes[0], panels, strict=True):
        best = best_fixed(rows, set_name, method)
        shown = [best] + [r for r in rows if (r.set, r.method) == (set_name, method) and not r.fixed]
        top = max(float(np.nanmax(np.where(np.isinf(r.ratio), np.nan, r.ratio), initial=1.0)) for r in shown)
        for i, r in enumerate(shown):
            values = np.sort(np.where(np.isinf(r.ratio), 1.05 * top, r.ratio)[~np.isnan(r.ratio)])
            label = f"best fixed p = {r.window}" if r is best else r.window
            color = "black" if r is best else WINDOW_COLORS.get(r.window, palette(i % 10))
            style = "--" if r is best else "-"
            ax.plot(np.arange(1, len(values) + 1), values, style, color=color, label=label, linewidth=1.4)
        ax.axhline(1.0, color="grey", linestyle=":", linewidth=1)
        if top > 10.0:  # ratios over decades on a log scale, else a linear one
            ax.set_yscale("log")
            ax.yaxis.set_major_formatter(ScalarFormatter())
            ax.yaxis.set_minor_formatter(NullFormatter())
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_title(f"{set_name} ({method})")
        ax.set_xlabel("task (sorted by its cost ratio)")
        ax.set_ylabel("cost ratio (run / optimum)")
        ax.legend(fontsize=7)
    return fig
