"""Harder tasks than lines: random circles and waypoint paths of the seed's 3R or of the Franka
Panda, every scheme's cost against the whole-trajectory optimum on each.

The seed's conclusion is that its two straight lines "may be too simple to evaluate more complex
behavior". Each task of a set is drawn from its own stream (seed, "harder"), from a
well-conditioned random start. The 3R's (any start, T_s = 1 ms, p = 100):

    circle      centre at 0.1–0.3 m from x0, an arc of ±(π/2 … 2π), peak acceleration 0.5–2 m/s²
    waypoints   2 or 3 points, each 0.1–0.3 m from the previous, minimum-jerk legs peaking at
                0.5–2 m/s²

redrawn if the path comes within `MARGIN` of the rim of the reach. The Panda's (`PANDA`: starts
within ±0.3 rad of the ready pose and 0.1 rad inside the joint ranges, gravity on and compensated
as its schemes do, T_s = 5 ms and p = 20 so that the previewed T = 0.1 s is the seed's while the
optimum's NLP stays small):

    circle      centre at 0.05–0.15 m from x0 in a random direction, a random plane through x0
                and the centre, an arc of ±(π/2 … 2π), peak acceleration 0.5–2 m/s²
    waypoints   2 or 3 points, each 0.05–0.15 m from the previous in a random direction

redrawn if the path leaves the Panda's reach. For each task and each weighting W the optimum of
Σ‖τ − γ g‖²_W T_s is solved (`mintorque.optimum.multistart` from the local runs of that W's
schemes, undamped and damped); every scheme's run is scored by its cost over the optimum of its
own W.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from mintorque.exceptions import WorkspaceError
from mintorque.fast.simulate import simulate_fast
from mintorque.files import results_folder
from mintorque.learning.tasks import CONDITION_FLOOR, MARGIN
from mintorque.optimum import OptimumError, TrajectoryProblem, multistart, run_cost
from mintorque.report.outputs import write_rows
from mintorque.robots.base import Array, Robot
from mintorque.robots.planar import PlanarArm
from mintorque.schemes import SEED_ORDER, Weighting
from mintorque.schemes.registry import method as lookup_method
from mintorque.simulation.run import Run
from mintorque.tasks import CircleTask, Task, WaypointsTask

#: the stream of the harder tasks (apart from the lines' "train" and "evaluate")
STREAM = 2
DAMPINGS = (0.0, 10.0)


@dataclass(frozen=True)
class Setting:
    """How an arm's harder tasks are drawn and run: the distance of a circle's centre (and of
    each waypoint from the previous) from x0, m; the sample time and window; gravity compensated."""

    spacing: tuple[float, float]
    ts: float
    preview: int
    gravity_compensation: bool


PLANAR = Setting((0.1, 0.3), 1e-3, 100, False)
PANDA = Setting((0.05, 0.15), 5e-3, 20, True)
#: the Panda's starts: within this of the ready pose (rad), and this far inside each joint range
PANDA_SPREAD, PANDA_INSIDE = 0.3, 0.1


@dataclass(frozen=True)
class HarderTask:
    """One task of the set: its kind, start configuration and desired motion."""

    kind: str
    q0: Array
    task: Task


def setting(robot: Robot) -> Setting:
    """`PLANAR` for a planar arm, `PANDA` for any other (a URDF arm)."""
    return PLANAR if isinstance(robot, PlanarArm) else PANDA


def _inside(robot: Robot, task: Task) -> bool:
    if isinstance(robot, PlanarArm):
        r_min, r_max = robot.reach
        radius = np.linalg.norm(task.desired_many(np.linspace(0.0, task.duration, 200))[0], axis=1)
        return bool(radius.max() < r_max - MARGIN and radius.min() > r_min + MARGIN)
    try:
        task.check_reachable(robot)
    except WorkspaceError:
        return False
    return True


def _direction(rng: np.random.Generator, m: int) -> Array:
    """A unit vector of R^m, uniform on the sphere."""
    u = rng.normal(size=m)
    return u / np.linalg.norm(u)


def _start(rng: np.random.Generator, robot: Robot) -> Array:
    """A random start: anywhere for a planar arm; near the ready pose, inside the ranges, for the Panda."""
    if isinstance(robot, PlanarArm):
        return rng.uniform(-np.pi, np.pi, robot.n)
    from mintorque.robots.urdf import PANDA_Q0_DEG

    q = np.radians(PANDA_Q0_DEG) + rng.uniform(-PANDA_SPREAD, PANDA_SPREAD, robot.n)
    if robot.position_limits is not None:
        lower, upper = np.array(robot.position_limits).T
        q = np.clip(q, lower + PANDA_INSIDE, upper - PANDA_INSIDE)
    return q


def harder_tasks(count: int, seed: int = 0, robot: Robot | None = None) -> list[HarderTask]:
    """`count` random tasks, circles and waypoint paths in turn (the module's ranges)."""
    robot = robot or PlanarArm.seed()
    near, far = setting(robot).spacing
    m = robot.position_rows
    rng = np.random.default_rng([seed, STREAM])
    out: list[HarderTask] = []
    while len(out) < count:
        q0 = _start(rng, robot)
        sigma = np.linalg.svd(robot.J(q0), compute_uv=False)
        if sigma[-1] < CONDITION_FLOOR * sigma[0]:
            continue
        x0, accel = robot.f(q0)[:m], float(rng.uniform(0.5, 2.0))
        task: Task
        if len(out) % 2 == 0:
            u = _direction(rng, m)
            center = x0 + rng.uniform(near, far) * u
            angle = float(rng.choice([-1.0, 1.0]) * rng.uniform(0.5 * math.pi, 2.0 * math.pi))
            normal = None
            if m == 3:  # a random plane through x0 and the centre
                w = _direction(rng, 3)
                w -= (w @ u) * u
                normal = (w / np.linalg.norm(w)).tolist()
            task = CircleTask.from_start(x0, center.tolist(), angle, accel, normal)
            kind = "circle"
        else:
            points, here = [], x0
            for _ in range(int(rng.integers(2, 4))):
                here = here + rng.uniform(near, far) * _direction(rng, m)
                points.append(here.tolist())
            task = WaypointsTask.from_start(x0, points, accel=accel)
            kind = "waypoints"
        if _inside(robot, task):
            out.append(HarderTask(kind, q0, task))
    return out


@dataclass(frozen=True)
class Score:
    """One scheme (and damping) on one task: its cost over the optimum of its W (inf: it diverged)."""

    task: int
    kind: str
    method: str
    damping: float
    ratio: float
    final_speed: float


def score(
    tasks: Sequence[HarderTask],
    robot: Robot | None = None,
    methods: Sequence[str] = SEED_ORDER,
    ts: float | None = None,
    progress: Callable[[int], None] | None = None,
) -> list[Score]:
    """Every scheme's cost ratio on every task; a task without an optimum for a W scores nan there.
    The sample time (default: the arm's `setting`), window and gravity compensation are the arm's."""
    robot = robot or PlanarArm.seed()
    rule = setting(robot)
    ts = rule.ts if ts is None else ts
    scores = []
    for i, item in enumerate(tasks):
        runs: dict[tuple[str, float], Run] = {}
        optimum: dict[Weighting, float] = {}
        for weighting in dict.fromkeys(lookup_method(m).weighting for m in methods):
            problem = TrajectoryProblem(
                robot,
                item.task,
                tuple(item.q0),
                weighting,
                ts=ts,
                gravity_compensation=rule.gravity_compensation,
            )
            if not runs:
                runs = {
                    (m, d): simulate_fast(
                        robot, item.task, replace(problem.scheme(m, d), preview=rule.preview), item.q0
                    )
                    for d in DAMPINGS
                    for m in methods
                }
            # the starts: the runs of this W's own schemes (instantaneous and preview, ± damping)
            own = [r for (m, _), r in runs.items() if lookup_method(m).weighting is weighting]
            starts = [r for r in own if not r.diverged] or [r for r in runs.values() if not r.diverged]
            optimum[weighting] = math.nan
            with contextlib.suppress(OptimumError):
                optimum[weighting] = multistart(problem, starts=starts).cost
        for (m, d), run in runs.items():
            weighting = lookup_method(m).weighting
            ratio = math.inf if run.diverged else run_cost(run, weighting) / optimum[weighting]
            final = float(run.metrics()["final_joint_speed"])
            scores.append(Score(i, item.kind, m, d, ratio, final))
        if progress is not None:
            progress(1)
    return scores


def summary(scores: Sequence[Score]) -> list[dict[str, object]]:
    """Per scheme and damping: mean, median and worst cost ratio, and the runs that diverged."""
    rows = []
    for key in dict.fromkeys((s.method, s.damping) for s in scores):
        mine = [s for s in scores if (s.method, s.damping) == key]
        ratios = np.array([s.ratio for s in mine])
        good = ratios[np.isfinite(ratios)]
        rows.append(
            {
                "method": key[0],
                "damping": key[1],
                "tasks": len(mine),
                "mean_cost_ratio": float(good.mean()) if len(good) else math.nan,
                "median_cost_ratio": float(np.median(good)) if len(good) else math.nan,
                "worst_cost_ratio": float(good.max()) if len(good) else math.nan,
                "diverged": int(np.sum(np.isinf(ratios))),
                "mean_final_joint_speed": float(np.mean([s.final_speed for s in mine])),
            }
        )
    return rows


def write(out: Path, scores: Sequence[Score], robot: str = "planar") -> list[dict[str, object]]:
    """summary.csv (one line per scheme and damping) and tasks.csv (every task's score), as a results
    folder (`mintorque.files.results_folder`); returns the summary."""
    rows = summary(scores)
    with results_folder(out, {"command": "evaluate-tasks", "robot": robot}) as tmp:
        write_rows(tmp / "summary.csv", rows)
        columns = ("task", "kind", "method", "damping", "cost_ratio", "final_joint_speed")
        values = ((s.task, s.kind, s.method, s.damping, s.ratio, s.final_speed) for s in scores)
        write_rows(tmp / "tasks.csv", [dict(zip(columns, v, strict=True)) for v in values])
    return rows
