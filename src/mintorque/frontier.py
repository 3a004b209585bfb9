"""Cost against computation: where each scheme sits between the seed's local schemes and the
whole-trajectory optimum, on the seed's long path.

Every entry runs twice: undamped, scored against the free-end optimum of its own W, and damped
(d = 10, the seed's damping), scored against the rest-to-rest optimum of its W (the damped runs
are the ones that end at rest, `final_joint_speed`). A point's cost ratio is

    Σ_k ‖τ_k‖²_W T_s (the run)  /  the same for the optimum (`mintorque.optimum`),

and its µs per control step is the median over `repeat` compiled rollouts of the whole run's time
over its samples (a controller that solves a horizon every m samples is amortised the same way).

The entries: the seed's six schemes, the multi-step preview MBP-N (N = 2, 4, 8) with the
seed's previewed time split into N steps, p = 50, 25, 12 (0.1 s, 0.1 s and 96 ms, looked at more finely;
with p = 100 each, N T = N × 0.1 s, the extrapolation q_k + j T q̇_k is poor and the cost grows),
and the receding horizon with W = I at 20 and 40 knots of 25 ms (`RH`, `RH-long`), which needs no
damping to end at rest: its rest-to-rest point is its terminal condition "rest" (d = 0), its
free-end point the condition "free". A receding horizon's time is that of its one run's loop
(`step_time`), without the one-time building of its CasADi functions.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from mintorque.experiment import Experiment, build, parse_config
from mintorque.fast.simulate import simulate_fast
from mintorque.files import results_folder
from mintorque.optimum import RecedingController, TrajectoryProblem, multistart, run_cost
from mintorque.optimum.trajectory import OptimumResult
from mintorque.report.outputs import write_rows
from mintorque.schemes import SEED_ORDER, Weighting
from mintorque.schemes.receding import RecedingHorizon
from mintorque.schemes.registry import HORIZONS, MULTI_STEP
from mintorque.schemes.scheme import Scheme
from mintorque.simulation.run import Run

#: the seed's damping for the rest-to-rest comparison
DAMPING = 10.0
#: the columns of frontier.csv
COLUMNS = (
    "scheme",
    "weighting",
    "damping",
    "preview",
    "preview_steps",
    "end",
    "cost",
    "optimum",
    "cost_ratio",
    "final_joint_speed",
    "us_per_step",
    "diverged",
)


@dataclass(frozen=True)
class Entry:
    """One scheme of the curve: its label and the scheme (undamped; the damped run adds d), or a
    receding horizon (`receding`, whose `scheme` is then the instantaneous scheme of its W)."""

    label: str
    scheme: Scheme
    receding: RecedingHorizon | None = None


@dataclass(frozen=True)
class Point:
    """One scored run: its entry, damping, the end it is compared at ("free" or "rest"), its cost,
    the optimum's, the final joint speed and the µs per control step."""

    entry: Entry
    damping: float
    end: str
    cost: float
    optimum: float
    final_speed: float
    us_per_step: float
    diverged: bool

    @property
    def ratio(self) -> float:
        return self.cost / self.optimum

    def row(self) -> dict[str, Any]:
        s, rh = self.entry.scheme, self.entry.receding
        return {
            "scheme": self.entry.label,
            "weighting": s.info.weighting.name,
            "damping": self.damping,
            "preview": s.window_steps if rh is None else rh.knots,
            "preview_steps": s.previewed,
            "end": self.end,
            "cost": self.cost,
            "optimum": self.optimum,
            "cost_ratio": self.ratio,
            "final_joint_speed": self.final_speed,
            "us_per_step": self.us_per_step,
            "diverged": self.diverged,
        }


def seed_long_path() -> Experiment:
    """The seed's 3R on its long path (MBP; the entries replace the scheme)."""
    return build(parse_config({"task": {"path": "long"}}), name="long")


def entries(base: Scheme) -> list[Entry]:
    """The seed's six schemes and the multi-step previews, undamped, with `base`'s gains."""
    six = [Entry(m, replace(base, method=m, damping=0.0)) for m in SEED_ORDER]
    multi = [
        Entry(label, replace(base, method=m, damping=0.0, preview=p, preview_steps=N))
        for label, m, p, N in MULTI_STEP
    ]
    horizons = [
        (label, RecedingHorizon(knots=H, kp=base.kp, kd=base.kd, ts=base.ts)) for label, H in HORIZONS
    ]
    return six + multi + [Entry(label, rh.scheme(), rh) for label, rh in horizons]


def timed_run(e: Experiment, scheme: Scheme, repeat: int) -> tuple[Run, float]:
    """The compiled run of `scheme` and its median µs per control step over `repeat` runs."""
    run = simulate_fast(e.robot, e.task, scheme, e.q0, e.hold)
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        simulate_fast(e.robot, e.task, scheme, e.q0, e.hold)
        times.append(time.perf_counter() - start)
    return run, 1e6 * statistics.median(times) / max(run.samples, 1)


def step_time(run: Run) -> float:
    """A receding-horizon run's wall time per sample (s): its loop, solves included, from its
    first sample (building the horizon's CasADi functions is done before, once per controller)."""
    value = run.extra["step_time"]
    assert isinstance(value, float)
    return value


def optima(
    e: Experiment, starts: Sequence[Run], progress: Callable[[str], None] | None = None
) -> dict[tuple[Weighting, bool], OptimumResult]:
    """The optimum of each W of the runs, free end and rest to rest, from the runs of that W."""
    found = {}
    for weighting in dict.fromkeys(r.origin.weighting for r in starts):
        own = [r for r in starts if r.origin.weighting is weighting]
        for rest in (False, True):
            if progress is not None:
                progress(f"whole-trajectory optimum, W = {weighting.label}{', rest' if rest else ''}")
            s = own[0].scheme
            assert s is not None
            problem = TrajectoryProblem(
                e.robot, e.task, tuple(e.q0), weighting, rest, kp=s.kp, kd=s.kd, ts=s.ts, hold=e.hold
            )
            found[weighting, rest] = multistart(problem, own)
    return found


def frontier(
    e: Experiment | None = None, repeat: int = 5, progress: Callable[[str], None] | None = None
) -> list[Point]:
    """Every entry undamped (free end) and damped (rest to rest) against the optimum of its W."""
    e = e or seed_long_path()
    runs: list[tuple[Entry, float, bool, Run, float]] = []
    for entry in entries(e.scheme):
        for rest in (False, True):
            d = DAMPING if rest and entry.receding is None else 0.0
            if progress is not None:
                progress(f"{entry.label}, {'rest to rest' if rest else 'free end'}")
            if entry.receding is not None:
                horizon = replace(entry.receding, terminal="rest" if rest else "free")
                run = RecedingController(e.robot, e.task, horizon, e.hold).run(e.q0)
                us = 1e6 * step_time(run)  # the loop's, without building the horizon's functions
            else:
                run, us = timed_run(e, replace(entry.scheme, damping=d), repeat)
            runs.append((entry, d, rest, run, us))
    starts = [run for entry, _, _, run, _ in runs if entry.receding is None and run.origin.preview_steps <= 1]
    best = optima(e, starts, progress)
    points = []
    for entry, d, rest, run, us in runs:
        w = entry.scheme.info.weighting
        cost = run_cost(run, w)
        speed = float(run.metrics()["final_joint_speed"])
        end = "rest" if rest else "free"
        points.append(Point(entry, d, end, cost, best[w, rest].cost, speed, us, run.diverged))
    return points


def write(out: Path, points: Sequence[Point]) -> None:
    """frontier.csv and frontier.png, as a results folder (`mintorque.files.results_folder`)."""
    from mintorque.plots.figures import frontier_figure, save

    with results_folder(out, {"command": "frontier"}) as tmp:
        write_rows(tmp / "frontier.csv", [p.row() for p in points])
        save(frontier_figure(points), tmp / "frontier.png")
