"""The command line's jobs: the seed's 24 runs, and one experiment, each written as a report."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from mintorque import plots
from mintorque.experiment import Experiment, build, parse_config
from mintorque.files import results_folder
from mintorque.report.html import write_index
from mintorque.report.outputs import run_filename, run_row, write_rows
from mintorque.report.table import print_table
from mintorque.schemes import SEED_ORDER
from mintorque.simulation import Run, sample_count, simulate

#: the seed's damping, D = 10 I
SEED_DAMPING = 10.0
SEED_PATHS = ("long", "short")

Simulator = Callable[[Experiment, Callable[[int], None] | None], Run]


def _simulate(experiment: Experiment, progress: Callable[[int], None] | None, compiled: bool) -> Run:
    from mintorque.fast import CompiledStep, simulate_fast, supports
    from mintorque.simulation.plants import make_plant

    e = experiment
    fast = compiled and supports(e.robot)
    if e.bounded:
        from mintorque.schemes.bounded import BoundedScheme

        assert e.robot.torque_limits is not None
        bounded = BoundedScheme(e.scheme, e.robot.torque_limits)
        plant = make_plant(e.plant, e.robot, e.scheme.ts, e.substeps)
        run = simulate(e.robot, e.task, e.scheme, e.q0, e.hold, progress, plant=plant,
                       stepper=lambda q, qd, ref: bounded.step(e.robot, q, qd, ref))  # fmt: skip
        run.extra["bounded"] = True
        if e.plant != "ideal":
            _add_deviation(run, _simulate(replace(e, plant="ideal"), None, compiled))
        return run
    if e.plant == "ideal":
        if fast:
            return simulate_fast(e.robot, e.task, e.scheme, e.q0, e.hold, progress)
        return simulate(e.robot, e.task, e.scheme, e.q0, e.hold, progress)
    plant = make_plant(e.plant, e.robot, e.scheme.ts, e.substeps)
    stepper = CompiledStep(e.robot, e.scheme) if fast else None  # type: ignore[arg-type]
    run = simulate(e.robot, e.task, e.scheme, e.q0, e.hold, progress, plant=plant, stepper=stepper)
    _add_deviation(run, _simulate(replace(e, plant="ideal"), None, compiled))
    return run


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


def seed_experiments(robot: str = "planar", plant: str = "ideal") -> list[Experiment]:
    """The seed's 24 runs: both paths × the six schemes × D = 0 and D = 10 I.

    For robot = "panda": the same comparison (six schemes, undamped and damped) on the Panda's
    default line in space, 12 runs.
    """
    experiments = []
    if robot == "panda":
        for damping in (0.0, SEED_DAMPING):
            for method in SEED_ORDER:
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
            for method in SEED_ORDER:
                config = parse_config(
                    {
                        "task": {"path": path},
                        "control": {"method": method, "damping": damping, "plant": plant},
                    }
                )
                experiments.append(build(config, name=f"{path}_{method}_d{damping:g}"))
    return experiments


def panda_intro(e: Experiment) -> str:
    """The index page's introduction for the Panda comparison."""
    return (
        f"{e.robot.describe()}, gravity on, from q0 = {np.round(np.degrees(e.q0), 1).tolist()} deg; "
        f"tool centre point along a {e.task.length:g} m line in direction {list(e.task.direction)} with a "
        f"bang-bang profile (peak {e.task.profile.accel:g} m/s²). Six schemes, undamped and with D = 10 I; "
        f"Ts = 1 ms, p = 100, K_P = 10 I, K_D = I; plant: {e.plant}; torque limits from the URDF."
    )


def bounded_experiments(robot: str = "planar", plant: str = "ideal") -> list[Experiment]:
    """The six undamped schemes with the torque limits enforced: the seed's long path with the
    paper's limits, or the Panda's line with its URDF limits."""
    experiments = []
    for method in SEED_ORDER:
        control = {"method": method, "plant": plant, "bounded": True}
        if robot == "panda":
            config = parse_config({"robot": {"model": "panda", "torque_limits": "urdf"}, "control": control})
            name = f"line_{method}_bounded"
        else:
            config = parse_config(
                {"robot": {"torque_limits": "paper"}, "task": {"path": "long"}, "control": control}
            )
            name = f"long_{method}_bounded"
        experiments.append(build(config, name=name))
    return experiments


def seed_optima(runs: Sequence[Run], console: Console | None = None) -> list[Any]:
    """The whole-trajectory optimum of each path for W = I, M⁻¹ and M⁻², started from that
    path's undamped local runs (their best converged solution; see `mintorque.optimum`)."""
    from mintorque.optimum import TrajectoryProblem, multistart
    from mintorque.schemes import Weighting

    optima = []
    paths = list(dict.fromkeys(r.task.name for r in runs))
    with (console or Console(stderr=True)).status("") as status:
        for path in paths:
            local = [r for r in runs if r.task.name == path and not r.extra.get("bounded")]
            starts = [r for r in local if r.scheme.damping == 0] or local
            first = starts[0]
            for weighting in Weighting:
                status.update(
                    f"whole-trajectory optimum: {path} path, W = {weighting.label} ({len(starts)} starts)"
                )
                problem = TrajectoryProblem(
                    first.robot, first.task, tuple(first.q[0]), weighting,  # type: ignore[arg-type]
                    kp=first.scheme.kp, kd=first.scheme.kd, ts=first.scheme.ts,
                )  # fmt: skip
                optima.append(multistart(problem, starts))
    return optima


def add_cost_ratios(rows: Sequence[dict[str, Any]], runs: Sequence[Run], optima: Sequence[Any]) -> None:
    """cost_ratio of each local run: its Σ‖τ‖²_W Ts over the optimum's, W the scheme's own."""
    from mintorque.optimum import run_cost

    best = {(o.problem.task.name, o.problem.weighting): o.cost for o in optima}
    for row, run in zip(rows, runs, strict=True):
        weighting = run.scheme.info.weighting
        key = (run.task.name, weighting)
        if row["method"] == "OPT":
            row["cost_ratio"] = 1.0
        elif key in best:
            row["cost_ratio"] = run_cost(run, weighting) / best[key]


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
    with Progress(*columns, console=console or Console(stderr=True), transient=True) as bar:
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


def _figure_set(
    runs: Sequence[Run], folder: Path, title: str, suffix: str, optimal: Sequence[Run] = ()
) -> list[tuple[str, str]]:
    made = []
    file = folder / f"norms{suffix}.png"
    plots.save(plots.norms([*runs, *optimal], title), file)
    caption = "joint-velocity norm and torque norm over time" + (
        "; the whole-trajectory optimum (W = I) dotted" if optimal else ""
    )
    made.append((file, caption))
    for name, draw, caption in (
        ("joints", plots.joints, "joint positions, velocities and torques; the paper's torque limits dotted"),
        (
            "motion",
            plots.motion,
            "stroboscopic motion; start configuration black, end coloured, desired line dashed",
        ),
        ("work_impulse", plots.work_impulse, "absolute mechanical work and torque impulse"),
    ):
        file = folder / f"{name}{suffix}.png"
        plots.save(draw(runs, title), file)
        made.append((file, caption))
    return [(f"{f.parent.name}/{f.name}", f"{title}{' damped' if suffix else ''}: {c}") for f, c in made]


SEED_INTRO = (
    "Planar 3R arm (m = 10 kg, l = 1 m per link, no gravity) from q0 = (−45°, 135°, −135°) along "
    "straight lines in direction (1, 1) with a bang-bang profile (peak 1 m/s² per axis): "
    "long 1.1738 m and short 0.2828 m. Six schemes, undamped and with D = 10 I; Ts = 1 ms, p = 100, "
    "K_P = 10 I, K_D = I. Then the six undamped schemes with the paper's torque limits (±54, ±24, ±6 N·m) "
    "enforced on the long path (limits: yes), and the whole-trajectory optimum of each path for "
    "W = I, M⁻¹ and M⁻² (OPT); cost / optimum is a run's Σ‖τ‖²_W Ts over the optimum's with the "
    "scheme's own W. Time series in series/."
)


def write_seed_report(
    out: Path,
    runs: Sequence[Run],
    console: Console | None = None,
    title: str = "mintorque: the seed reproduced",
    intro: str = SEED_INTRO,
    optima: Sequence[Any] = (),
) -> list[dict[str, Any]]:
    """metrics.csv, the time series, every figure and index.html for the seed's runs (per path),
    with the whole-trajectory optima (`optima`) as rows of their own and each run's cost_ratio."""
    runs = [*runs, *(o.to_run() for o in optima)]
    rows = [run_row(run) for run in runs]
    if optima:
        add_cost_ratios(rows, runs, optima)
    optimal = [r for r in runs if r.extra.get("method") == "OPT"]
    with results_folder(out, {"command": "reproduce", "title": title}) as tmp:
        write_rows(tmp / "metrics.csv", rows)
        (tmp / "series").mkdir()
        for run in runs:
            run.write_csv(str(tmp / "series" / f"{run_filename(run)}.csv"))
        sections = []
        for path in dict.fromkeys(r.task.name for r in runs):
            folder = tmp / path
            folder.mkdir()
            local = [
                r
                for r in runs
                if r.task.name == path and not r.extra.get("bounded") and r.extra.get("method") != "OPT"
            ]
            undamped = [r for r in local if r.scheme.damping == 0]
            damped = [r for r in local if r.scheme.damping != 0]
            bounded = [r for r in runs if r.task.name == path and r.extra.get("bounded")]
            heading = f"{path.capitalize()} path"
            opt = [r for r in optimal if r.task.name == path and r.extra.get("weighting") == "I"]
            figures = _figure_set(undamped, folder, heading, "", opt)
            figures += _figure_set(damped, folder, heading, "_damped", opt)
            plots.save(plots.damping_comparison(undamped, damped, heading), folder / "damping.png")
            figures.append((f"{path}/damping.png", f"{heading}: damped against undamped"))
            if bounded:
                plots.save(plots.bounded_comparison(undamped, bounded, heading), folder / "bounded.png")
                figures.append((f"{path}/bounded.png", f"{heading}: torque limits enforced against ignored"))
            sections.append((heading, figures))
        write_index(tmp / "index.html", title, intro, rows, sections)
    print_table(rows, title, console)
    return rows


def write_run_report(
    out: Path, run: Run, name: str, console: Console | None = None, inputs: Sequence[Path] = ()
) -> dict[str, Any]:
    """metrics.csv, series.csv, the figures and index.html for one run, as a results folder
    (`mintorque.files.results_folder`: never over a folder or file mintorque did not write)."""
    row = run_row(run)
    with results_folder(out, {"command": "run", "name": name}, inputs) as tmp:
        write_rows(tmp / "metrics.csv", [row])
        run.write_csv(str(tmp / "series.csv"))
        figures = []
        for file, draw, caption in (
            ("norms.png", plots.norms, "joint-velocity norm and torque norm over time"),
            ("joints.png", plots.joints, "joint positions, velocities and torques"),
            ("motion.png", plots.motion, "stroboscopic motion"),
        ):
            plots.save(draw([run], name), tmp / file)
            figures.append((file, caption))
        write_index(
            tmp / "index.html",
            f"mintorque: {name}",
            f"{run.robot.describe()}; {run.scheme.label()} on a {run.task.length:.4f} m line "
            f"({run.task.name}); time series in series.csv.",
            [row],
            [("Figures", figures)],
        )
    print_table([row], name, console)
    return row
