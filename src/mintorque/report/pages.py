"""The command line's reports: the seed's runs and one experiment, each written as a results
folder (metrics.csv, time series, figures, index.html) and printed as a table."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console

from mintorque import plots
from mintorque.experiment import Experiment
from mintorque.files import results_folder
from mintorque.plots.render import Job, figure_job, render
from mintorque.report.html import write_index
from mintorque.report.outputs import run_filename, run_row, write_rows
from mintorque.report.table import print_table
from mintorque.schemes import RANGE_ORDER, SEED_ORDER, Weighting
from mintorque.schemes.registry import PTR
from mintorque.simulation import Run


def panda_intro(e: Experiment) -> str:
    """The index page's introduction for the Panda comparison."""
    return (
        f"{e.robot.describe()}, gravity on, from q0 = {np.round(np.degrees(e.q0), 1).tolist()} deg; "
        f"tool centre point along {e.task.describe()} with a bang-bang profile (peak {e.task.accel:g} m/s²). "
        "The seed's six schemes and the torque-range weighted MTNB and MBPB, undamped and with D = 10 I; "
        f"Ts = 1 ms, p = 100, K_P = 10 I, K_D = I; plant: {e.plant}. Then the same sixteen keeping the "
        "URDF's torque, velocity and position limits at every step (limits: yes), and the "
        "whole-trajectory optimum of each W (OPT, τ − g measured as the schemes do)."
    )


def add_cost_ratios(rows: Sequence[dict[str, Any]], runs: Sequence[Run], optima: Sequence[Any]) -> None:
    """cost_ratio of each local run: its Σ‖τ‖²_W Ts over the optimum's, W the scheme's own; none for
    PTR, whose task is held at the velocity level (J q̇_k+1 = ẋ_d + K_V e), so that its run is not
    one of the optimum's candidates and the ratio bounds nothing."""
    from mintorque.optimum import run_cost

    best = {(o.problem.task.name, o.problem.weighting): o.cost for o in optima}
    for row, run in zip(rows, runs, strict=True):
        weighting = run.origin.weighting
        key = (run.task.name, weighting)
        if run.origin.optimal:
            row["cost_ratio"] = 1.0
        elif key in best and run.origin.method != PTR:
            row["cost_ratio"] = run_cost(run, weighting) / best[key]


#: how the joint figure shows the arm's limits, for its caption
_LIMITS = "the arm's limits written in each panel, dotted where they are within 3× the data's range"


def _figure_set(
    jobs: list[Job], runs: Sequence[Run], folder: Path, title: str, suffix: str, optimal: Sequence[Run] = ()
) -> list[tuple[str, str]]:
    """The seed's four figures of `runs` (norms with the `optimal` runs, joints, motion, work and
    impulse) queued in `jobs`; their (file, caption) for the page."""
    norms_caption = "joint-velocity norm and torque norm over time" + (
        "; the whole-trajectory optimum (W = I) dotted" if optimal else ""
    )
    made = []
    for name, draw, shown, caption in (
        ("norms", plots.norms, [*runs, *optimal], norms_caption),
        ("joints", plots.joints, runs, f"joint positions, velocities and torques; {_LIMITS}"),
        (
            "motion",
            plots.motion,
            runs,
            "stroboscopic motion; start configuration black, end coloured, desired line dashed",
        ),
        ("work_impulse", plots.work_impulse, runs, "absolute mechanical work and torque impulse"),
    ):
        file = folder / f"{name}{suffix}.png"
        jobs.append(figure_job(file, draw, shown, title))
        made.append((file, caption))
    return [(f"{f.parent.name}/{f.name}", f"{title}{' damped' if suffix else ''}: {c}") for f, c in made]


SEED_INTRO = (
    "Planar 3R arm (m = 10 kg, l = 1 m per link, no gravity) from q0 = (−45°, 135°, −135°) along "
    "straight lines in direction (1, 1) with a bang-bang profile (peak 1 m/s² per axis): "
    "long 1.1738 m and short 0.2828 m. The seed's six schemes and the torque-range weighted MTNB and "
    "MBPB (W_B = diag(1/(τmax − τmin)²) of the paper's limits), undamped and with D = 10 I; Ts = 1 ms, "
    "p = 100, K_P = 10 I, K_D = I. Then the same sixteen runs of the long path keeping the paper's torque "
    "limits (±54, ±24, ±6 N·m), 2.5 rad/s per joint and the ranges ±170°, ±145°, ±145° at every step "
    "(limits: yes), PTR on both paths (its unknown the torque, within the paper's limits), and the "
    "whole-trajectory optimum of each path for "
    "W = I, M⁻¹, M⁻² and W_B (OPT); cost / optimum is a run's Σ‖τ‖²_W Ts over the optimum's with the "
    "scheme's own W. Time series in series/."
)


def write_seed_report(
    out: Path,
    runs: Sequence[Run],
    console: Console | None = None,
    title: str = "mintorque: the seed reproduced",
    intro: str = SEED_INTRO,
    optima: Sequence[Any] = (),
    animation: bool = True,
) -> list[dict[str, Any]]:
    """metrics.csv, the time series, every figure and index.html for the seed's runs (per path),
    with the whole-trajectory optima (`optima`) as rows of their own and each run's cost_ratio;
    with `animation`, MTN and MBP moving side by side on the long path (or the first one) too."""
    runs = [*runs, *(o.run for o in optima)]
    rows = [run_row(run) for run in runs]
    if optima:
        add_cost_ratios(rows, runs, optima)
    optimal = [r for r in runs if r.origin.optimal]
    with results_folder(out, {"command": "reproduce", "title": title}) as tmp:
        write_rows(tmp / "metrics.csv", rows)
        (tmp / "series").mkdir()
        for run in runs:
            run.write_csv(str(tmp / "series" / f"{run_filename(run)}.csv"))
        sections = []
        jobs: list[Job] = []  # the figures, drawn at the end on every core (`plots.render`)
        paths = list(dict.fromkeys(r.task.name for r in runs))
        animated = ("long" if "long" in paths else paths[0]) if animation and paths else None
        for path in paths:
            folder = tmp / path
            folder.mkdir()
            here = [r for r in runs if r.task.name == path]
            heading = f"{path.capitalize()} path"
            opt = [r for r in optimal if r.task.name == path and r.origin.weighting is Weighting.I]
            sections.append((heading, _path_figures(jobs, folder, here, heading, opt, path == animated)))
        render(jobs)
        write_index(tmp / "index.html", title, intro, rows, sections)
    print_table(rows, title, console)
    return rows


def _path_figures(
    jobs: list[Job], folder: Path, here: Sequence[Run], heading: str, opt: Sequence[Run], animated: bool
) -> list[tuple[str, str]]:
    """The figures of one seed path (added to `jobs`), as (file, caption): the seed's figure sets,
    undamped and damped, against the optimum `opt`, the damping, the torque-range weighted
    schemes, the limits kept and PTR; with `animated`, the motion too."""
    path = folder.name
    # PTR keeps the torque limits itself and has no damped form: beside the others, not among them
    ptr = [r for r in here if r.origin.method == PTR]
    local = [r for r in here if not r.origin.bounded and not r.origin.optimal and r not in ptr]
    undamped = [r for r in local if r.origin.damping == 0]
    damped = [r for r in local if r.origin.damping != 0]
    bounded = [r for r in here if r.origin.bounded and not r.origin.optimal]
    # the seed's figures show the seed's six; the torque-range weighted pair has its own
    seed = [r for r in undamped if r.origin.method in SEED_ORDER]
    seed_damped = [r for r in damped if r.origin.method in SEED_ORDER]
    figures = _animation(jobs, seed, folder, heading) if animated else []
    figures = _figure_set(jobs, seed, folder, heading, "", opt) + figures
    figures += _figure_set(jobs, seed_damped, folder, heading, "_damped", opt)
    jobs.append(figure_job(folder / "damping.png", plots.damping_comparison, undamped, damped, heading))
    figures.append((f"{path}/damping.png", f"{heading}: damped against undamped"))
    ranged = [r for r in undamped if r.origin.weighting is Weighting.B]
    if ranged:
        compared = ("MTN", "MBP", *RANGE_ORDER)
        free_u, free_d = ([r for r in runs if r.origin.method in compared] for runs in (undamped, damped))
        free_u += ptr
        jobs.append(figure_job(folder / "range.png", plots.range_comparison, free_u, free_d, heading))
        caption = f"{heading}: the torque-range weighted schemes, their speed and torque against the limits"
        figures.append((f"{path}/range.png", caption))
    for free, damping, suffix in ((seed, False, ""), (seed_damped, True, "_damped")):
        kept = [r for r in bounded if (r.origin.damping != 0) == damping and r.origin.method in SEED_ORDER]
        if kept and len(kept) == len(free):
            figures += _bounded_figures(jobs, folder, free, kept, f"{heading}{_suffix_text(kept)}", suffix)
    if ptr:
        limits = np.asarray(ptr[0].robot.torque_limits, dtype=float)
        compared_runs = [*local, *ptr, *bounded]
        jobs.append(figure_job(folder / "limits.png", plots.limits_and_rest, compared_runs, limits, heading))
        figures.append(
            (f"{path}/limits.png", f"{heading}: which schemes stay within the torque limits and stop")
        )
    return figures


def _bounded_figures(
    jobs: list[Job], folder: Path, free: Sequence[Run], kept: Sequence[Run], named: str, suffix: str
) -> list[tuple[str, str]]:
    """The limits kept against ignored: the torques, and the joint speeds where the arm has
    speed limits."""
    path = folder.name
    jobs.append(figure_job(folder / f"bounded{suffix}.png", plots.bounded_comparison, free, kept, named))
    figures = [(f"{path}/bounded{suffix}.png", f"{named}: limits kept against ignored, torques")]
    if kept[0].robot.velocity_limits is not None:
        jobs.append(figure_job(folder / f"speeds{suffix}.png", plots.speed_limits, free, kept, named))
        figures.append((f"{path}/speeds{suffix}.png", f"{named}: joint speeds against their limits"))
    return figures


def _animation(jobs: list[Job], runs: Sequence[Run], folder: Path, heading: str) -> list[tuple[str, str]]:
    """motion.gif of MTN and MBP side by side (those of `runs` there are), queued first in `jobs`
    (the costliest figure), as a figure of the page."""
    pair = [r for method in ("MTN", "MBP") for r in runs if r.origin.method == method]
    if not pair:
        return []
    jobs.insert(0, lambda: plots.animate(pair, heading, folder / "motion.gif"))
    names = " and ".join(r.origin.method for r in pair)
    return [(f"{folder.name}/motion.gif", f"{heading}: the motion of {names}, {_MOVING}")]


#: what the animation shows, for its caption
_MOVING = "animated: the arm, the desired path dashed and the path traced so far (gold)"


def write_run_report(
    out: Path,
    run: Run,
    name: str,
    console: Console | None = None,
    inputs: Sequence[Path] = (),
    animation: bool = True,
    command: str = "simulate",
) -> dict[str, Any]:
    """metrics.csv, series.csv, the figures and index.html for one run, as a results folder
    (`mintorque.files.results_folder`: never over a folder or file mintorque did not write) that
    names the `command` that wrote it; with `animation`, the run's motion as motion.gif too."""
    row = run_row(run)
    with results_folder(out, {"command": command, "name": name}, inputs) as tmp:
        write_rows(tmp / "metrics.csv", [row])
        run.write_csv(str(tmp / "series.csv"))
        drawn = (
            ("norms.png", plots.norms, "joint-velocity norm and torque norm over time"),
            ("joints.png", plots.joints, f"joint positions, velocities and torques; {_LIMITS}"),
            ("motion.png", plots.motion, "stroboscopic motion"),
        )
        figures = [(file, caption) for file, _, caption in drawn]
        jobs = [figure_job(tmp / file, draw, [run], name) for file, draw, _ in drawn]
        if animation:  # the costliest first (`plots.render` shares them out in order)
            jobs.insert(0, lambda: plots.animate([run], name, tmp / "motion.gif"))
            figures.append(("motion.gif", f"the motion, {_MOVING}"))
        render(jobs)
        write_index(
            tmp / "index.html",
            f"mintorque: {name}",
            f"{run.robot.describe()}; {run.origin.label} on {run.task.describe()}; "
            "time series in series.csv.",
            [row],
            [("Figures", figures)],
        )
    print_table([row], name, console)
    return row


def _suffix_text(runs: Sequence[Run]) -> str:
    """ ", D = 10 I" for damped runs, "" for undamped ones."""
    damping = runs[0].origin.damping
    return f", D = {damping:g} I" if damping else ""
