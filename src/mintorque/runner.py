"""Running experiments: the engine (compiled or reference), the plant (ideal or MuJoCo) and the
torque bounds an experiment asks for, the seed's experiments, and lists of runs with one
progress bar. The applications (reports, sweeps, learning) and the command line run through here.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from mintorque import terminal
from mintorque.experiment import Experiment, build, parse_config
from mintorque.robots.planar import SEED_POSITION_LIMITS_DEG, SEED_VELOCITY_LIMITS
from mintorque.schemes import ALL_ORDER, SEED_ORDER, torque_span
from mintorque.schemes.registry import PTR
from mintorque.simulation import Run, sample_count, simulate

if TYPE_CHECKING:
    from mintorque.optimum import TrajectoryProblem

#: the seed's damping, D = 10 I
SEED_DAMPING = 10.0
SEED_PATHS = ("long", "short")

Simulator = Callable[[Experiment, Callable[[int], None] | None], Run]


def _simulate(experiment: Experiment, progress: Callable[[int], None] | None, compiled: bool) -> Run:
    """The run of `experiment`; on a physics engine, compared after it with the ideal plant's run."""
    run = _run(experiment, progress, compiled)
    if experiment.plant != "ideal":
        _add_deviation(run, _run(replace(experiment, plant="ideal"), None, compiled))
    return run


def _run(e: Experiment, progress: Callable[[int], None] | None, compiled: bool) -> Run:
    """One closed loop, its controller and plant chosen once: the whole run compiled where the arm
    has kernels and the plant is ideal; otherwise `simulate` with the plant and the step of the
    experiment (receding horizon, the bounded reference step, the compiled step or the scheme's)."""
    from mintorque.fast import CompiledStep, simulate_fast, supports
    from mintorque.simulation.plants import make_plant

    fast = compiled and supports(e.robot)
    if fast and e.plant == "ideal" and e.receding is None:
        return simulate_fast(e.robot, e.task, e.scheme, e.q0, e.hold, progress, e.bounded)
    plant = make_plant(e.plant, e.robot, e.scheme.ts, e.substeps)
    if e.receding is not None:
        from mintorque.optimum.receding import RecedingController

        return RecedingController(e.robot, e.task, e.receding, e.hold).run(e.q0, progress, plant)
    if e.bounded:  # the reference bounded step (ProxSuite)
        from mintorque.schemes.bounded import BoundedScheme

        bounded = BoundedScheme.of(e.scheme, e.robot)
        run = simulate(e.robot, e.task, e.scheme, e.q0, e.hold, progress, plant, bounded.on(e.robot))
        return replace(run, origin=replace(run.origin, bounded=True))
    controller = CompiledStep(e.robot, e.scheme).on(e.task) if fast else None
    return simulate(e.robot, e.task, e.scheme, e.q0, e.hold, progress, plant, controller)


def _add_deviation(run: Run, ideal: Run) -> None:
    """peak_deviation_from_ideal: max end-effector distance to the ideal run of the experiment."""
    common = min(run.samples, ideal.samples)
    gap = np.linalg.norm(run.x[:common] - ideal.x[:common], axis=1)
    run.extra["peak_deviation_from_ideal"] = float(gap.max()) if common else float("nan")


def reference_simulator(experiment: Experiment, progress: Callable[[int], None] | None = None) -> Run:
    """Run an experiment through the readable NumPy path."""
    return _simulate(experiment, progress, compiled=False)


def compiled_simulator(experiment: Experiment, progress: Callable[[int], None] | None = None) -> Run:
    """Run an experiment through the compiled kernels when the robot has them, else the reference."""
    return _simulate(experiment, progress, compiled=True)


SIMULATORS: dict[str, Simulator] = {"compiled": compiled_simulator, "reference": reference_simulator}


def seed_experiments(
    robot: str = "planar", plant: str = "ideal", methods: Sequence[str] = SEED_ORDER
) -> list[Experiment]:
    """The seed's 24 runs: both paths × the six schemes × D = 0 and D = 10 I (or `methods`,
    e.g. `ALL_ORDER` for the torque-range weighted pair too, after the seed's six).

    For robot = "panda": the same comparison (the schemes, undamped and damped) on the Panda's
    default line in space, 12 runs.
    """
    experiments = []
    if robot == "panda":
        for damping in (0.0, SEED_DAMPING):
            for method in methods:
                config = parse_config(
                    {
                        "robot": {"model": "panda"},
                        "control": {"method": method, "damping": damping, "plant": plant},
                    }
                )
                experiments.append(build(config, name=f"line_{method}_d{damping:g}"))
        return experiments
    for path in SEED_PATHS:
        for damping in (0.0, SEED_DAMPING):
            for method in methods:
                config = parse_config(
                    {
                        "task": {"path": path},
                        "control": {"method": method, "damping": damping, "plant": plant},
                    }
                )
                experiments.append(build(config, name=f"{path}_{method}_d{damping:g}"))
    return experiments


def bounded_experiments(
    robot: str = "planar", plant: str = "ideal", methods: Sequence[str] = SEED_ORDER
) -> list[Experiment]:
    """The six schemes (or `methods`), undamped and damped, keeping torque, velocity and position
    limits: the seed's long path with the paper's torque limits and `SEED_VELOCITY_LIMITS`,
    `SEED_POSITION_LIMITS_DEG`, or the Panda's line with its URDF limits."""
    if robot == "panda":
        arm: dict[str, Any] = {"model": "panda"}
        task: dict[str, Any] = {}
        path = "line"
    else:
        arm = {
            "torque_limits": "paper",
            "velocity_limits": list(SEED_VELOCITY_LIMITS),
            "position_limits": [[math.radians(lo), math.radians(hi)] for lo, hi in SEED_POSITION_LIMITS_DEG],
        }
        task, path = {"path": "long"}, "long"
    experiments = []
    for damping in (0.0, SEED_DAMPING):
        for method in methods:
            control = {"method": method, "damping": damping, "plant": plant, "bounded": True}
            config = parse_config({"robot": arm, "task": task, "control": control})
            experiments.append(build(config, name=f"{path}_{method}_d{damping:g}_bounded"))
    return experiments


def ptr_experiments(plant: str = "ideal") -> list[Experiment]:
    """PTR on the seed's two paths, keeping the paper's torque limits (±54, ±24, ±6 N·m): the
    method whose unknown is the torque, beside the schemes that ignore or keep the limits."""
    arm = {"torque_limits": "paper"}
    return [
        build(
            parse_config({"robot": arm, "task": {"path": path}, "control": {"method": PTR, "plant": plant}}),
            name=f"{path}_PTR",
        )
        for path in SEED_PATHS
    ]


def seed_optima(runs: Sequence[Run], console: Console | None = None, own_starts: bool = False) -> list[Any]:
    """The whole-trajectory optimum of each path for each W of its runs (I, M⁻¹, M⁻², W_B), started from that
    path's undamped local runs (their best converged solution; see `mintorque.optimum`), or with
    `own_starts` from the undamped runs of that W's own schemes only (a third of the solves, for
    arms whose solves are long)."""
    from mintorque.optimum import TrajectoryProblem, multistart

    solves = []  # (what, problem, starts), each problem with the starts IPOPT solves it from
    for path in dict.fromkeys(r.task.name for r in runs):
        local = [r for r in runs if r.task.name == path and not r.origin.bounded]
        undamped = [r for r in local if r.origin.damping == 0] or local
        first = undamped[0]
        assert first.scheme is not None  # a scheme's run
        s = first.scheme
        for weighting in dict.fromkeys(r.origin.weighting for r in undamped):
            own = [r for r in undamped if r.origin.weighting is weighting]
            starts = (own or undamped) if own_starts else undamped
            problem = TrajectoryProblem(
                first.robot,
                first.task,
                tuple(first.q[0]),
                weighting,
                kp=s.kp,
                kd=s.kd,
                ts=s.ts,
                gravity_compensation=s.gravity_compensation,
            )
            solves.append((f"{path} path, W = {weighting.label}", problem, starts))
    optima = []
    with terminal.counted(console) as bar:  # counts the starts solved
        job = bar.add_task("whole-trajectory optima", total=sum(len(starts) for *_, starts in solves))
        for what, problem, starts in solves:
            bar.update(job, description=f"whole-trajectory optimum: {what} ({len(starts)} starts)")
            optima.append(multistart(problem, starts))
            bar.advance(job, len(starts))
    return optima


def local_starts(
    problem: TrajectoryProblem, methods: Sequence[str] | None = None, dampings: Sequence[float] = (0.0, 10.0)
) -> list[Run]:
    """The local runs on an optimum's task (compiled path), one per scheme and damping d: the
    starts of `mintorque.optimum.multistart`. The schemes default to the seed's six, and the
    torque-range weighted pair too for a robot with torque limits."""
    from mintorque.fast import simulate_fast

    if methods is None:
        methods = ALL_ORDER if torque_span(problem.robot.torque_limits) is not None else SEED_ORDER
    q0 = np.asarray(problem.q0)
    return [
        simulate_fast(problem.robot, problem.task, problem.scheme(m, d), q0, problem.hold)
        for d in dampings
        for m in methods
    ]


def run_experiments(
    experiments: Sequence[Experiment], simulator: Simulator, console: Console | None = None
) -> list[Run]:
    """Run each experiment with a progress bar over all their control steps."""
    total = sum(sample_count(e.task, e.scheme.ts, e.hold) for e in experiments)
    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed:,.0f}/{task.total:,.0f} steps"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
    )
    runs = []
    with terminal.progress(*columns, console=console) as bar:
        task_id = bar.add_task("simulating", total=total)
        for experiment in experiments:
            bar.update(task_id, description=f"simulating {experiment.name}")
            done_before = bar.tasks[0].completed
            run = simulator(experiment, lambda k: bar.advance(task_id, k))
            # a diverged run stops early: count its remaining steps as done
            bar.update(
                task_id,
                completed=done_before + sample_count(experiment.task, experiment.scheme.ts, experiment.hold),
            )
            runs.append(run)
    return runs
