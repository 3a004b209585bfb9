"""The command line: `mintorque reproduce | simulate | optimal | bench | methods | train-preview |
train-compare | evaluate-preview | evaluate-tasks | frontier | sweep | plot-sweep`.

Exit statuses: 0 done; 2 bad input, one line on stderr, before anything is written; 1 an
internal error, one line (the traceback with --debug); 130 interrupted (Ctrl-C), earlier
results left as they were. `--out` never replaces what mintorque did not write
(see `mintorque.files`).
"""

from __future__ import annotations

import dataclasses
import errno
import os
import sys
from pathlib import Path
from typing import Any

import click

from mintorque.entry import reader_gone, stdout_gone
from mintorque.exceptions import INTERRUPTED, TERMINATED, ConfigError, MintorqueError, Terminated
from mintorque.files import check_output_file, check_results_folder
from mintorque.options import (
    ANIMATION,
    ENGINE,
    choice,
    integer,
    out_option,
    robot_option,
    seed_option,
    tasks_option,
)
from mintorque.terminal import progress, status


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="mintorque")
@click.option(
    "--debug", is_flag=True, help="Print the traceback of an internal error (also after the command)."
)
def main(debug: bool) -> None:
    """Torque-optimal redundancy resolution: the seed's six local schemes (and more) and their runs."""


@main.command()
@out_option(
    Path("results"),
    "Folder for metrics.csv, figures, time series and index.html (a re-run replaces the files it wrote).",
)
@robot_option("planar: the seed's 3R and its two paths; panda: the same comparison on a line in space.")
@choice(
    "--plant",
    ["ideal", "mujoco"],
    "ideal",
    "ideal: the schemes' own integration; mujoco: MuJoCo integrates the applied torques.",
)
@click.option(
    "--optimum/--no-optimum",
    default=True,
    show_default=True,
    help="Solve the whole-trajectory optimum of each path (W = I, M⁻¹, M⁻², W_B) and add cost_ratio "
    "(the Panda: a few minutes).",
)
@ENGINE
@ANIMATION
def reproduce(out: Path, robot: str, plant: str, optimum: bool, engine: str, animation: bool) -> None:
    """The seed's 24 runs (six schemes, undamped and D = 10 I, long and short paths) with the
    torque-range weighted MTNB and MBPB beside them, the whole-trajectory optima, and the schemes
    keeping the paper's torque limits on the long path."""
    from rich.console import Console

    from mintorque.report.pages import panda_intro, write_seed_report
    from mintorque.runner import (
        SIMULATORS,
        bounded_experiments,
        ptr_experiments,
        run_experiments,
        seed_experiments,
        seed_optima,
    )
    from mintorque.schemes import ALL_ORDER
    from mintorque.terminal import held

    check_results_folder(out)
    experiments = seed_experiments(robot, plant, ALL_ORDER) + bounded_experiments(robot, plant, ALL_ORDER)
    if robot == "planar":
        experiments += ptr_experiments(plant)
    runs = run_experiments(experiments, SIMULATORS[engine])
    page: dict[str, str] = {}
    if robot == "panda":
        page = {"title": "mintorque: the seed's comparison on the Franka Panda"}
        optima = seed_optima(runs, own_starts=True) if optimum else []
        page["intro"] = panda_intro(experiments[0])
    else:
        optima = seed_optima(runs) if optimum else []
    # the table printed once the status line is gone (the console `print_table` makes)
    table = Console() if sys.stdout.isatty() else Console(width=200)
    gif = ", motion.gif" if animation else ""
    with held(table), status(f"writing {out}: metrics.csv, time series, figures{gif}, index.html"):
        write_seed_report(out, runs, console=table, optima=optima, animation=animation, **page)
    folders = ", ".join(f"{out}/{name}" for name in dict.fromkeys(e.task.name for e in experiments))
    click.echo(f"wrote {out}/index.html, {out}/metrics.csv, figures in {folders}", err=True)


@main.command()
@click.argument("experiment", type=click.Path(path_type=Path))
@out_option(None, "Folder for the results (default: runs/<experiment name>).")
@ENGINE
@ANIMATION
@click.option(
    "--optimum",
    is_flag=True,
    help="Solve the whole-trajectory optimum of the same task and W (bounded runs: with the torque "
    "limits) and add cost / optimum, both in the scheme's own measure (τ − g where it compensates gravity).",
)
def simulate(experiment: Path, out: Path | None, engine: str, animation: bool, optimum: bool) -> None:
    """One experiment described by a TOML file."""
    from mintorque.experiment import load
    from mintorque.report.arm import run_warnings, start_warnings
    from mintorque.report.pages import write_run_report
    from mintorque.runner import SIMULATORS, run_experiments

    setup = load(experiment)
    out = out or default_out(setup.name, experiment)
    inputs = _inputs(experiment, setup)
    check_results_folder(out, inputs)
    problem = _optimum_problem(setup, experiment) if optimum else None  # its errors before any run
    _warn(start_warnings(setup.robot, setup.q0))
    (run,) = run_experiments([setup], SIMULATORS[engine])
    _warn(run_warnings(len(run.extra.get("relaxed_steps", [])), run.samples))  # type: ignore[arg-type]
    if problem is not None:
        run.extra["cost_ratio"] = _cost_ratio(problem, run)
    write_run_report(out, run, setup.name, inputs=inputs, animation=animation, command="simulate")
    click.echo(f"wrote {out}/index.html", err=True)


def _optimum_problem(setup: Any, experiment: Path) -> Any:
    """The optimum `simulate --optimum` measures the run against (`TrajectoryProblem.of`)."""
    from mintorque.optimum import TrajectoryProblem
    from mintorque.optimum.trajectory import check_model

    if setup.receding is not None:
        raise ConfigError(f"{experiment}: --optimum: a receding horizon reports its own cost ratio")
    try:
        check_model(setup.robot)
        return TrajectoryProblem.of(setup, bounded=setup.bounded and setup.robot.torque_limits is not None)
    except ConfigError as error:
        raise ConfigError(f"{experiment}: --optimum: {error}") from None


def _cost_ratio(problem: Any, run: Any) -> float:
    """The run's Σ‖τ‖²_W Ts over the optimum's (multi-start from the local schemes); exit status 1
    when no start converges (`NoOptimum`)."""
    from mintorque.optimum import multistart, run_cost
    from mintorque.runner import local_starts

    label = problem.weighting.label
    with status(f"whole-trajectory optimum, W = {label}: IPOPT from the local schemes' runs"):
        result = multistart(problem, local_starts(problem))
    ratio = run_cost(run, problem.weighting) / result.cost
    measured = "τ − g" if problem.gravity_compensation else "τ"
    click.echo(
        f"cost / optimum = {ratio:.6g} (Σ‖{measured}‖²_W Ts, W = {label}: the run's "
        f"{run_cost(run, problem.weighting):.6g}, the optimum's {result.cost:.6g})",
        err=True,
    )
    return ratio


def _warn(lines: list[str]) -> None:
    """Each warning as one line on stderr."""
    for line in lines:
        click.echo(f"mintorque: warning: {_one_line(line)}", err=True)


@main.command()
@click.argument("experiment", type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of the lines.")
def inspect(experiment: Path, as_json: bool) -> None:
    """The arm of an experiment (or robot) file: its joints in q0's order with their limits, the
    locked joints, the task frame and f(q0), the redundancy, g(q0) against the torque limits."""
    import json

    from mintorque.experiment import inspect_robot
    from mintorque.report.arm import format_summary, json_ready

    info = inspect_robot(experiment)
    click.echo(json.dumps(json_ready(info), indent=2) if as_json else format_summary(info))


@main.command()
@click.argument("experiment", type=click.Path(path_type=Path))
@click.option("--rest", is_flag=True, help="Require the self-motion to have stopped at the end.")
@choice(
    "--weight",
    ["I", "Minv", "Minv2", "B"],
    None,
    "W of Σ‖τ‖²_W Ts (τ − g where the scheme compensates gravity; default: the scheme's W).",
)
@click.option("--bounded", is_flag=True, help="Keep |τ_i| within the robot's torque limits too.")
@integer("--max-iter", 1, 100_000, 500, "IPOPT iterations per start.")
@out_option(None, "Folder for the results (default: runs/<experiment name>_opt).")
def optimal(
    experiment: Path, rest: bool, weight: str | None, bounded: bool, max_iter: int, out: Path | None
) -> None:
    """The whole-trajectory optimum of an experiment (CasADi + IPOPT, multi-start from the
    local schemes); exit status 1 when no start converges."""
    from mintorque.experiment import load
    from mintorque.optimum import TrajectoryProblem, multistart
    from mintorque.optimum.trajectory import check_model
    from mintorque.report.pages import write_run_report
    from mintorque.runner import local_starts
    from mintorque.schemes import Weighting

    setup = load(experiment)
    try:
        check_model(setup.robot)
    except ConfigError as error:
        raise ConfigError(f"{experiment}: {error}") from None
    weighting = Weighting.parse(weight) if weight else setup.scheme.info.weighting
    name = f"{setup.name}_opt"
    out = out or default_out(name, experiment)
    inputs = _inputs(experiment, setup)
    check_results_folder(out, inputs)
    try:
        problem = TrajectoryProblem.of(setup, weighting, rest, bounded)
    except ConfigError as error:
        raise ConfigError(f"{experiment}: {error}") from None
    with status(f"whole-trajectory optimum, W = {weighting.label}: IPOPT from the local schemes' runs"):
        result = multistart(problem, local_starts(problem), max_iter=max_iter)
    write_run_report(out, result.run, name, inputs=inputs, command="optimal")
    converged = sum(a.success for a in result.attempts)
    starts = f"{converged} of {len(result.attempts)} starts converged"
    measured = "τ − g" if setup.scheme.gravity_compensation else "τ"
    click.echo(
        f"IPOPT {result.status} from {result.start} ({starts}), "
        f"{result.iterations} iterations, cost Σ‖{measured}‖²_W Ts = {result.cost:.6g}, "
        f"constraint violation {result.violation:.1e}; wrote {out}/index.html",
        err=True,
    )


@main.command()
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of the table.")
@choice(
    "--arm",
    ["planar", "panda"],
    None,
    "An arm to measure, repeatable: the seed's 3R on its long path, the Panda on its line [default: both].",
    "arms",
    multiple=True,
)
@choice(
    "--scheme",
    [
        *("MTN", "MBP", "MTIWN", "MBIWP", "MTSIWN", "MBSIWP", "MTNB", "MBPB", "PTR"),
        *("MBP-N2", "MBP-N4", "MBP-N8", "RH", "RH-long"),
    ],
    None,
    "A scheme whose rollouts are measured, repeatable (bounded: the first eight; PTR, which keeps "
    "the torque limits itself, in the bounded section only) "
    "[default: all but the receding horizons RH, RH-long; with --full: all].",
    "schemes",
    multiple=True,
)
@choice(
    "--section",
    ["rollouts", "bounded", "windows", "step", "batch"],
    None,
    "What to measure, repeatable: the rollouts, the same keeping the limits, MBP's window policies, "
    "the MBP step called from Python (compiled, Pinocchio, NumPy), batch throughput [default: all].",
    "sections",
    multiple=True,
)
@integer("--repeat", 3, 1000, None, "Repetitions behind each median [default: 5; with --full: 20].")
@integer(
    "--batch-size",
    10,
    100_000,
    None,
    "Rollouts in the batch-throughput measurement [default: 200; with --full: 1000].",
)
@click.option(
    "--full", is_flag=True, help="The thorough run: 20 repetitions, batches of 1000 rollouts, every scheme."
)
def bench(
    as_json: bool,
    arms: tuple[str, ...],
    schemes: tuple[str, ...],
    sections: tuple[str, ...],
    repeat: int | None,
    batch_size: int | None,
    full: bool,
) -> None:
    """Cost of a control step and of rollouts: compiled, NumPy and Pinocchio, and batch throughput."""
    import json

    from mintorque import bench as measures
    from mintorque.report.table import print_bench
    from mintorque.terminal import counted

    with counted() as bar:
        job = bar.add_task("benchmarking", total=None)
        result = measures.run_bench(
            repeat=repeat or (measures.FULL_REPEAT if full else measures.REPEAT),
            batch_size=batch_size or (measures.FULL_BATCH_SIZE if full else measures.BATCH_SIZE),
            arms=arms or measures.ARMS,
            schemes=schemes or (measures.SCHEMES if full else measures.DEFAULT_SCHEMES),
            sections=sections or measures.SECTIONS,
            progress=lambda what, done, total: bar.update(job, description=what, completed=done, total=total),
        )
    if as_json:
        click.echo(json.dumps(result))
    elif measures.complete(result):
        print_bench(result)
    else:
        measures.print_partial(result)


@main.command("train-preview")
@choice(
    "--algorithm",
    ["cma", "ppo"],
    "cma",
    "cma: CMA-ES over the linear θ; ppo: the RL agent (PPO, needs the rl extra), a tanh network.",
)
@integer(
    "--steps",
    1,
    1_000_000,
    None,
    "cma: candidate policies evaluated (each one a batch of compiled rollouts; default 600); "
    "ppo: environment steps (each one window held for 25 samples; default 300,000).",
)
@seed_option("Seed of the training tasks and of the algorithm.")
@tasks_option(
    192,
    100_000,
    "cma: random training tasks each candidate is scored on (ppo draws a new task every episode).",
)
@out_option(None, "JSON file for the trained window policy (default: learned.json, or rl.json with ppo).")
def train_preview(algorithm: str, steps: int | None, seed: int, tasks: int, out: Path | None) -> None:
    """Train the preview-window policy (CMA-ES or PPO) on random line tasks of the seed's 3R."""

    from mintorque.files import write_file
    from mintorque.schemes.window import is_policy_file

    if out is None:
        out = Path("rl.json" if algorithm == "ppo" else "learned.json")
    if algorithm == "ppo":
        from mintorque.learning.rl import require, train_ppo

        require()
    check_output_file(out, is_policy_file)
    if algorithm == "ppo":
        total = 300_000 if steps is None else steps
        with progress() as bar:
            job = bar.add_task("PPO over the window network", total=total)
            trained = train_ppo(total, seed, progress=lambda k: bar.advance(job, k))
        policy = trained.policy
        tail = [e.cost_ratio for e in trained.episodes[-100:]]
        mean = sum(tail) / len(tail) if tail else float("nan")
        line = (
            f"{trained.steps:,} steps, {len(trained.episodes):,} episodes: the last {len(tail)} cost "
            f"{mean:.4f} of the fixed p = 100"
        )
    else:
        from mintorque.learning.train import train

        total = 600 if steps is None else steps
        with progress() as bar:
            job = bar.add_task("CMA-ES over the window policy", total=total)
            result = train(total, seed, tasks, progress=lambda k: bar.advance(job, k))
        policy = result.policy
        line = (
            f"{result.evaluations} candidates: score {result.score:.4f} "
            f"(fixed p = 100: {result.baseline:.4f}), θ = {[round(v, 3) for v in result.policy.theta]}"
        )
    text = policy.to_json()

    def write(path: Path) -> None:
        path.write_text(text)

    write_file(out, write, is_policy_file)
    click.echo(f"{line}; wrote {out}", err=True)


@main.command("train-compare")
@integer(
    "--rollouts",
    1,
    1_000_000,
    4000,
    "Rollouts (episodes) each algorithm gets with each seed; a CMA-ES candidate costs --tasks.",
)
@integer("--seeds", 1, 100, 3, "Seeds 0 … seeds − 1.")
@tasks_option(25, 100_000, "Random training tasks each CMA-ES candidate is scored on.")
@out_option(
    Path("results/compare"), "Folder for curves.csv, summary.csv, learning_curves.png and the policies."
)
def train_compare(rollouts: int, seeds: int, tasks: int, out: Path) -> None:
    """PPO against CMA-ES at equal rollouts, with several seeds (needs the rl extra)."""
    from rich.table import Table

    from mintorque.learning.rl import compare, require, write_compare
    from mintorque.report.table import print_fitted

    require()
    check_results_folder(out, [])
    with progress() as bar:
        job = bar.add_task("PPO and CMA-ES, rollouts", total=2 * seeds * rollouts)
        runs = compare(rollouts, seeds, tasks, lambda k: bar.advance(job, k))
    rows = write_compare(out, runs, tasks)
    table = Table(title=f"cost ratio to the fixed p = 100 after {rollouts:,} rollouts")
    for header in ("algorithm", "seed", "rollouts", "training", "held-out mean", "held-out worst"):
        table.add_column(header, justify="right")
    for r in rows:
        cells = (
            r["algorithm"],
            r["seed"],
            f"{r['rollouts']:,}",
            f"{r['final_train_ratio']:.4f}",
            f"{r['held_out_mean_ratio']:.4f}",
            f"{r['held_out_worst_ratio']:.4f}",
        )
        table.add_row(*(str(c) for c in cells))
    print_fitted(table)  # every digit kept, on a terminal or off one
    click.echo(f"wrote {out}/curves.csv, {out}/summary.csv, {out}/learning_curves.png", err=True)


@main.command("evaluate-preview")
@click.option(
    "--set",
    "sets",
    multiple=True,
    default=("lines:0", "lines:7", "harder:0"),
    show_default=True,
    help="Held-out sets (repeatable): lines:S, random lines of stream (S, evaluate); harder:S, "
    "random circles and waypoint paths. Never the training tasks.",
)
@tasks_option(20, 10_000, "Tasks per set (each one a whole-trajectory optimum).", dest="count")
@out_option(Path("results/preview"), "Folder for summary.csv, tasks.csv, verdicts.csv and cost_ratio.png.")
@click.option(
    "--policy",
    "policies",
    multiple=True,
    type=click.Path(path_type=Path),
    help="A policy file from train-preview (repeatable): one more row, named by the file's stem.",
)
@choice(
    "--method",
    ["MBP", "MBIWP", "MBSIWP"],
    ("MBP",),
    "Preview schemes to evaluate (repeatable).",
    "methods",
    multiple=True,
)
@click.option(
    "--receding",
    is_flag=True,
    help="Also run the receding horizons RH and RH-long (20 and 40 knots of 25 ms) with each scheme's W.",
)
def evaluate_preview(
    sets: tuple[str, ...],
    count: int,
    out: Path,
    policies: tuple[Path, ...],
    methods: tuple[str, ...],
    receding: bool,
) -> None:
    """Fixed windows, adaptive, learned (CMA-ES), RL and look-ahead against the optimum on held-out sets."""
    from rich.console import Console
    from rich.table import Table

    from mintorque.learning.evaluate import default_policies, evaluate, held_out, set_name, verdicts, write
    from mintorque.report.table import print_fitted
    from mintorque.schemes.registry import HORIZONS
    from mintorque.schemes.window import load_policy

    check_results_folder(out, list(policies))
    names = list(dict.fromkeys(set_name(spec) for spec in sets))
    methods = tuple(dict.fromkeys(methods))
    windows = default_policies()
    taken = {w.name for w in windows} | {label for label, _ in HORIZONS}
    for path in policies:
        if path.stem in taken or path.stem.isdigit():
            raise ConfigError(
                f"--policy {path}: a row is named {path.stem!r} already (or a fixed window); rename the file"
            )
        taken.add(path.stem)
        windows.append(dataclasses.replace(load_policy(path), name=path.stem))
    held = [held_out(name, count) for name in names]
    with progress() as bar:
        job = bar.add_task("whole-trajectory optima", total=count * len(held) * len(methods))
        rows = evaluate(held, methods, windows, lambda k: bar.advance(job, k), receding)
    write(out, rows, inputs=list(policies))
    console = Console()
    for tasks in held:
        table = Table(title=f"{tasks.name}: cost ratio against the optimum, {len(tasks)} held-out tasks")
        for header in ("scheme", "window", "mean", "median", "worst", "diverged", "final ‖q̇‖", "mean p"):
            table.add_column(header, justify="right", no_wrap=True)
        for r in rows:
            if r.set != tasks.name:
                continue
            s = r.summary()
            cells = (
                s["method"],
                s["window"],
                f"{s['mean_cost_ratio']:.4g}",
                f"{s['median_cost_ratio']:.4g}",
                f"{s['worst_cost_ratio']:.4g}",
                s["diverged"],
                f"{s['mean_final_joint_speed']:.3f}",
                f"{s['mean_window']:.1f}" if s["mean_window"] == s["mean_window"] else "—",  # nan: no window
            )
            table.add_row(*(str(c) for c in cells))
        print_fitted(table, console)
    for v in verdicts(rows):
        side = "lower" if v.gain > 0 else "higher"
        click.echo(
            f"{v.set} {v.method} {v.window}: beats the best fixed window (p = {v.best_fixed}) on {v.won} of "
            f"{v.scored} tasks; mean {100 * abs(v.gain):.2f} % {side}, worst {v.worst:.3f} against "
            f"{v.fixed_worst:.3f}" + (" — wins the set" if v.wins else "")
        )
    click.echo(f"wrote {out}/summary.csv, tasks.csv, verdicts.csv, cost_ratio.png", err=True)


@main.command("evaluate-tasks")
@tasks_option(20, 10_000, "Random tasks: circles and waypoint paths in turn.", dest="count")
@seed_option("Seed of the tasks.")
@out_option(Path("results/harder"), "Folder for summary.csv and tasks.csv.")
@robot_option("planar: the seed's 3R (Ts = 1 ms); panda: the Franka Panda in space (Ts = 5 ms, p = 20).")
def evaluate_tasks(count: int, seed: int, out: Path, robot: str) -> None:
    """Every scheme against the whole-trajectory optimum on random circles and waypoint paths."""
    from rich.table import Table

    from mintorque.learning.harder import harder_tasks, score, write
    from mintorque.report.table import print_fitted
    from mintorque.robots.planar import PlanarArm
    from mintorque.robots.urdf import panda

    check_results_folder(out, [])
    arm = panda() if robot == "panda" else PlanarArm.seed()
    tasks = harder_tasks(count, seed, arm)
    with progress() as bar:
        job = bar.add_task("tasks (three optima each)", total=count)
        scores = score(tasks, arm, progress=lambda k: bar.advance(job, k))
    rows = write(out, scores, robot)
    name = "the Panda's" if robot == "panda" else "the 3R's"
    table = Table(
        title=f"cost ratio against the optimum, {count} of {name} circles and waypoint paths (seed {seed})"
    )
    for header in ("scheme", "d", "mean", "median", "worst", "diverged", "final ‖q̇‖"):
        table.add_column(header, justify="right")
    for r in rows:
        ratios = (f"{r[k]:.3f}" for k in ("mean_cost_ratio", "median_cost_ratio", "worst_cost_ratio"))
        cells = (
            r["method"],
            f"{r['damping']:g}",
            *ratios,
            r["diverged"],
            f"{r['mean_final_joint_speed']:.3f}",
        )
        table.add_row(*(str(c) for c in cells))
    print_fitted(table)  # every digit kept, on a terminal or off one
    click.echo(f"wrote {out}/summary.csv, {out}/tasks.csv", err=True)


@main.command()
@out_option(Path("results/frontier"), "Folder for frontier.csv and frontier.png.")
@integer("--repeat", 1, 1000, 5, "Timed runs per scheme.")
def frontier(out: Path, repeat: int) -> None:
    """Cost ratio to the optimum against µs per step, every scheme on the seed's long path."""
    from rich.table import Table

    from mintorque.frontier import frontier as measure
    from mintorque.frontier import write
    from mintorque.report.table import print_fitted

    check_results_folder(out, [])
    with status("") as line:
        points = measure(repeat=repeat, progress=line.update)
    write(out, points)
    table = Table(title="the seed's long path: cost / optimum of the same W, and µs per control step")
    for header in ("scheme", "d", "end", "cost / optimum", "final ‖q̇‖", "µs / step"):
        table.add_column(header, justify="right")
    for p in points:
        row = p.row()
        cells = (
            row["scheme"],
            f"{row['damping']:g}",
            row["end"],
            f"{p.ratio:.3f}",
            f"{p.final_speed:.4f}",
            f"{p.us_per_step:.2f}",
        )
        table.add_row(*cells)
    print_fitted(table)  # every digit kept, on a terminal or off one
    click.echo(f"wrote {out}/frontier.csv, {out}/frontier.png", err=True)


@main.command()
def methods() -> None:
    """The schemes and the receding horizon, one line each."""
    from mintorque.schemes import METHODS
    from mintorque.schemes.receding import SUMMARY

    for info in METHODS.values():
        click.echo(info.summary)
    click.echo(SUMMARY)


def default_out(name: str, experiment: Path) -> Path:
    """runs/<name>, the default results folder of an experiment named after its file; a name that
    is not one folder's (the stem of `..toml` is `.`) is refused: it would make `runs` itself, or
    its parent, the results folder."""
    if name.strip(".") == "" or "/" in name or os.sep in name:
        raise ConfigError(f"{experiment}: its name {name!r} cannot name a results folder; give --out")
    return Path("runs") / name


def _inputs(experiment: Path, setup: object) -> list[Path]:
    """The files a run reads: the experiment file and, for URDF arms, the URDF."""
    urdf = getattr(getattr(setup, "robot", None), "source", None)
    return [experiment, *([Path(urdf)] if urdf else [])]


def _one_line(text: str) -> str:
    """A message as one line: a newline inside it (a path may hold one) is shown as \\n."""
    return text.replace("\r", "\\r").replace("\n", "\\n")


#: what the machine refuses, not a bug: a full disk or quota, a read-only or forbidden place
REFUSED_BY_THE_MACHINE = (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM)


def run(argv: list[str] | None = None) -> int:
    """Entry point: run the command line and map errors to exit statuses (0, 1, 2, 130)."""
    args = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args
    args = [a for a in args if a != "--debug"]
    import numpy as np

    try:
        # overflow in a run that diverges is reported in its metrics (diverged), not as warnings
        # the context made and invoked here, not by click's `main`, which writes a blank line before
        # re-raising a Ctrl-C: the message below is the only output of an interrupt
        with np.errstate(all="ignore"), main.make_context("mintorque", args) as context:
            code = main.invoke(context)
    except click.exceptions.Exit as stop:
        return int(stop.exit_code)
    except click.exceptions.NoArgsIsHelpError as bare:  # `mintorque` alone: its help, as --help shows it
        assert bare.ctx is not None
        click.echo(bare.ctx.get_help())
        return 0
    except click.UsageError as error:
        message = error.format_message().replace("\n", " ")
        click.echo(f"mintorque: error: {_one_line(message)}", err=True)
        return 2
    except (click.Abort, KeyboardInterrupt):
        # on a terminal the message starts a line of its own, after the "^C" the terminal echoed
        click.echo(("\n" if sys.stderr.isatty() else "") + INTERRUPTED, err=True, nl=False)
        return 130
    except Terminated:
        click.echo(TERMINATED, err=True, nl=False)
        return 143
    except MintorqueError as error:
        click.echo(f"mintorque: error: {_one_line(str(error))}", err=True)
        return error.exit_status
    except Exception as error:  # a bug (or the machine's refusal): one line, the traceback on request
        if isinstance(error, BrokenPipeError) and stdout_gone():  # the reader of the output has gone
            return reader_gone()
        if isinstance(error, OSError) and error.errno in REFUSED_BY_THE_MACHINE:
            where = f"{error.filename}: " if error.filename else ""
            click.echo(f"mintorque: error: {_one_line(where)}{error.strerror}", err=True)
            return 1
        if debug:
            import traceback

            traceback.print_exc()
        message = str(error).strip().splitlines()[0] if str(error).strip() else ""
        hint = "" if debug else "; rerun with --debug for the traceback"
        click.echo(f"mintorque: internal error: {type(error).__name__}: {_one_line(message)}{hint}", err=True)
        return 1
    return code if isinstance(code, int) else 0


from mintorque.sweeps.commands import plot_sweep, sweep  # noqa: E402

main.add_command(sweep)
main.add_command(plot_sweep, "plot-sweep")
