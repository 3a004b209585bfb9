"""The seed's figures: norms over time, joint profiles, stroboscopic motion, work and impulse,
and the comparison of damped and undamped schemes."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, MaxNLocator

from mintorque.plots.style import color, linestyle
from mintorque.robots.limits import joint_limits
from mintorque.simulation.run import Run
from mintorque.tasks.base import Task
from mintorque.tasks.circle import CircleTask
from mintorque.tasks.line import LineTask


def _method(run: Run) -> str:
    """The scheme's name, or OPT for a whole-trajectory optimum."""
    return run.origin.method


def _title(run: Run) -> str:
    return run.origin.label


def damping_suffix(runs: Sequence[Run]) -> str:
    """ ", D = 10 I" when every run has the same non-zero damping, "" otherwise."""
    d = {r.origin.damping for r in runs}
    return f", D = {d.pop():g} I" if len(d) == 1 and 0 not in d else ""


def norms(runs: Sequence[Run], title: str) -> Figure:
    """‖q̇‖ and ‖τ‖ over time, one line per scheme."""
    fig, (ax_v, ax_t) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True, constrained_layout=True)
    for run in runs:
        style = {"color": color(_method(run)), "ls": linestyle(_method(run)), "lw": 1.4}
        ax_v.plot(run.t, np.linalg.norm(run.qd, axis=1), label=_title(run), **style)
        ax_t.plot(run.t, np.linalg.norm(run.tau, axis=1), label=_title(run), **style)
    ax_v.set_ylabel("joint velocity norm ‖q̇‖ [rad/s]")
    ax_t.set_ylabel("torque norm ‖τ‖ [N·m]")
    ax_t.set_xlabel("time t [s]")
    for ax in (ax_v, ax_t):
        ax.grid(alpha=0.3)
    ax_v.legend(ncol=3, fontsize=8)
    ax_v.set_title(f"{title}: velocity and torque norm{damping_suffix(runs)}")
    return fig


#: a limit is drawn as a line when the axis that shows it spans at most this many times the
#: data's range; one further away is only written in the panel, and the panel keeps its data's scale
LIMIT_REACH = 3.0
#: the room above a panel's data for its note on the limits, as a share of the data's span
NOTE_ROOM = 0.22


def _within_reach(data: Sequence[np.ndarray], values: Sequence[float]) -> bool:
    """Whether an axis fitted to `data` and showing every one of `values` too spans at most
    `LIMIT_REACH` × the data's range (False: no finite data)."""
    finite = np.concatenate([np.ravel(d) for d in data]) if len(data) else np.zeros(0)
    finite = finite[np.isfinite(finite)]
    if not len(finite):
        return False
    low, high = float(finite.min()), float(finite.max())
    return max(high, *values) - min(low, *values) <= LIMIT_REACH * (high - low)


def _limit_lines(
    ax: Any, data: Sequence[np.ndarray], low: float, high: float, text: str, right: bool = False
) -> None:
    """A joint's limits (the finite ones) written at the top of its panel (left, or `right`), and
    drawn as dotted lines if they are within reach of the panel's `data` (`_within_reach`); if not,
    the panel keeps its data's scale and the text says the limits are off it."""
    finite = [v for v in (low, high) if np.isfinite(v)]
    if not finite:
        return
    if _within_reach(data, finite):
        for value in finite:
            ax.axhline(value, color="k", ls=":", lw=1.0)
    else:
        text += " (off the scale)"
    x, ha = (0.98, "right") if right else (0.02, "left")
    box = {"boxstyle": "square,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.75}
    ax.annotate(text, (x, 0.95), xycoords="axes fraction", va="top", ha=ha, fontsize=8, bbox=box)
    # headroom above the data (and the limits drawn) for the note, so that it hides none of them
    bottom, top = ax.get_ylim()
    ax.set_ylim(bottom, top + NOTE_ROOM * (top - bottom))


#: the most joints side by side in `joints`: an arm with more has its joints on two or more rows
JOINT_COLUMNS = 4


def joint_grid(n: int) -> tuple[int, int]:
    """(rows, columns) of the joints' panel blocks: at most `JOINT_COLUMNS` joints a row, the rows
    filled evenly (7 joints: 4 and 3; 5: 3 and 2)."""
    rows = -(-n // JOINT_COLUMNS)
    return rows, -(-n // rows)


def joints(runs: Sequence[Run], title: str) -> Figure:
    """q_i, q̇_i and τ_i of every joint over time, a column of three panels per joint, at most
    `JOINT_COLUMNS` joints a row; the arm's position, velocity and torque limits dotted where they
    are within reach of the data (`LIMIT_REACH`), written in the panel in any case."""
    n = runs[0].robot.n
    blocks, cols = joint_grid(n)
    height = 7.5 if blocks == 1 else 6.6 * blocks
    fig, grid = plt.subplots(
        3 * blocks, cols, figsize=(3.6 * cols, height), sharex=True, constrained_layout=True, squeeze=False
    )
    lim = joint_limits(runs[0].robot)
    panels = [grid[3 * (i // cols) : 3 * (i // cols) + 3, i % cols] for i in range(n)]
    for i in range(n, blocks * cols):
        for ax in grid[3 * (i // cols) : 3 * (i // cols) + 3, i % cols]:
            ax.set_visible(False)
    for run in runs:
        style = {"color": color(_method(run)), "ls": linestyle(_method(run)), "lw": 1.1}
        for i, (ax_q, ax_v, ax_t) in enumerate(panels):
            ax_q.plot(run.t, run.q[:, i], label=_title(run), **style)
            ax_v.plot(run.t, run.qd[:, i], **style)
            ax_t.plot(run.t, run.tau[:, i], **style)
    for i, (ax_q, ax_v, ax_t) in enumerate(panels):
        ax_q.set_title(f"joint {i + 1}")
        ax_q.set_ylabel(f"q{i + 1} [rad]")
        ax_v.set_ylabel(f"q̇{i + 1} [rad/s]")
        ax_t.set_ylabel(f"τ{i + 1} [N·m]")
        ax_t.set_xlabel("time t [s]")
        ax_t.tick_params(labelbottom=True)  # the times under every block of panels
        q_text = f"limits [{lim.lower[i]:.4g}, {lim.upper[i]:.4g}] rad"
        _limit_lines(ax_q, [r.q[:, i] for r in runs], lim.lower[i], lim.upper[i], q_text)
        v, t = lim.velocity[i], lim.torque[i]
        _limit_lines(ax_v, [r.qd[:, i] for r in runs], -v, v, f"limit ±{v:g} rad/s")
        _limit_lines(ax_t, [r.tau[:, i] for r in runs], -t, t, f"limit ±{t:g} N·m")
        for ax in (ax_q, ax_v, ax_t):
            ax.grid(alpha=0.3)
    handles, labels = panels[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 6), fontsize=8)
    fig.suptitle(f"{title}: joint profiles{damping_suffix(runs)}")
    return fig


def speed_limits(unbounded: Sequence[Run], bounded: Sequence[Run], title: str) -> Figure:
    """Each joint's speed against its velocity limit, q̇_i / q̇max_i over time (q̇max the bounded runs'
    limits): the schemes without bounds (left) beside the same schemes keeping the limits (right)."""
    n = unbounded[0].robot.n
    lim = joint_limits(bounded[0].robot)  # the limits the bounded runs kept
    fig, axes = plt.subplots(
        n, 2, figsize=(11, 1.7 * n + 1.2), sharex=True, sharey="row", constrained_layout=True, squeeze=False
    )
    for col, runs in enumerate((unbounded, bounded)):
        for run in runs:
            style = {"color": color(_method(run)), "ls": linestyle(_method(run)), "lw": 1.1}
            for i in range(n):
                axes[i, col].plot(run.t, run.qd[:, i] / lim.velocity[i], label=run.origin.method, **style)
        for i in range(n):
            for sign in (1, -1):
                axes[i, col].axhline(sign, color="k", ls=":", lw=1.0)
            axes[i, col].grid(alpha=0.3)
        axes[n - 1, col].set_xlabel("time t [s]")
    for i in range(n):
        axes[i, 0].set_ylabel(f"q̇{i + 1} / {lim.velocity[i]:g}")
        top = max(
            1.1, min(3.0, max(float(np.abs(r.qd[:, i]).max(initial=0)) / lim.velocity[i] for r in unbounded))
        )
        axes[i, 0].set_ylim(-top * 1.05, top * 1.05)
    axes[0, 0].set_title("without bounds (clipped at 3× the limit)")
    axes[0, 1].set_title("bounded: torque, velocity and position limits kept")
    axes[0, 1].legend(ncol=6, fontsize=7, loc="upper right")
    fig.suptitle(f"{title}: joint speeds against the velocity limits (dotted: ±q̇max)")
    return fig


def strobe(run: Run, frames: int) -> list[int]:
    """The samples of a run drawn as `frames` or so configurations: every few samples, and the last."""
    if not run.samples:
        return []
    return [*range(0, run.samples, max(1, run.samples // frames)), run.samples - 1]


def motion_box(runs: Sequence[Run], drawn: Sequence[Sequence[int]]) -> tuple[np.ndarray, np.ndarray]:
    """One box (lowest, highest corner) for every panel of a motion: fitted to the configurations
    `drawn[i]` of `runs[i]`, the desired lines, the base and the start, with a margin."""
    rows = runs[0].robot.position_rows  # a pose task's figures draw its positions
    spatial = rows == 3
    points = np.vstack(
        [r.robot.joint_positions(r.q[k]) for r, ks in zip(runs, drawn, strict=True) for k in ks]
        + [r.x_d for r in runs if r.samples]
        + [np.zeros((1, rows)), np.asarray(runs[0].task.x0)[None, :]]  # the base, the start
    )
    margin = 0.05 if spatial else 0.15
    return points.min(axis=0) - margin, points.max(axis=0) + margin


def motion_axes(fig: Figure, runs: Sequence[Run], rows: int, cols: int) -> list[Any]:
    """One panel per run, 3-D for spatial arms (a position in 3-D), planar ones otherwise."""
    spatial = runs[0].robot.position_rows == 3
    return [
        fig.add_subplot(rows, cols, i + 1, projection="3d" if spatial else None) for i in range(len(runs))
    ]


def frame_axes(ax: Any, lo: np.ndarray, hi: np.ndarray, zoom: float = 0.88) -> None:
    """The box, axis labels and aspect of a motion panel (planar or 3-D, by the box's size; a 3-D
    box drawn at `zoom` of its panel, leaving room for the labels around it)."""
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if len(lo) == 3:
        ax.set_zlim(lo[2], hi[2])
        ax.set_zlabel("z [m]")
        ax.set_box_aspect(tuple(hi - lo), zoom=zoom)
        spans = hi - lo
        for axis, span in zip((ax.xaxis, ax.yaxis, ax.zaxis), spans, strict=True):
            # a 3-D axis crowds its ticks: four at most, fewer on a short side of the box
            axis.set_major_locator(MaxNLocator(max(2, min(4, round(5 * span / spans.max())))))
    else:
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)


def desired_label(task: Task) -> str:
    """What the desired path is, for a legend: a line, a circle, an arc, or a path."""
    if isinstance(task, LineTask):
        return "desired line"
    if isinstance(task, CircleTask):
        return "desired circle" if abs(task.angle) >= 2 * np.pi - 1e-9 else "desired arc"
    return "desired path"


def nothing_to_draw(ax: Any, fontsize: float | None = None) -> None:
    """A panel of a run that diverged at its first sample: a sentence instead of the arm."""
    say = ax.text2D if ax.name == "3d" else ax.text  # 3-D axes: text2D
    say(
        0.5,
        0.5,
        "diverged at its first sample:\nnothing to draw",
        ha="center",
        va="center",
        transform=ax.transAxes,
        fontsize=fontsize,
    )
    ax.set_axis_off()


def motion(runs: Sequence[Run], title: str, frames: int = 25) -> Figure:
    """Stroboscopic picture of the arm for each scheme, in the seed's panel order.

    Planar tasks are drawn in the plane; spatial ones (m = 3) as 3-D plots of the joint
    origins, the frame and its path.
    """
    spatial = runs[0].robot.position_rows == 3  # a pose task's figures draw its positions
    dims = 3 if spatial else 2
    cols = 2 if len(runs) > 1 else 1
    rows = -(-len(runs) // cols)
    fig = plt.figure(figsize=(5.2 * cols, 4.6 * rows), constrained_layout=True)
    axes = motion_axes(fig, runs, rows, cols)
    # one box for every panel, fitted to every drawn configuration and the desired line
    lo, hi = motion_box(runs, [strobe(r, frames) for r in runs])
    for ax, run, letter in zip(axes, runs, "abcdefghijkl", strict=False):
        c = color(run.origin.method)
        if not run.samples:
            ax.set_title(f"({letter}) {_title(run)} (diverged)")
            nothing_to_draw(ax)
            continue

        def draw(p: np.ndarray, *args: object, ax: Any = ax, **kwargs: object) -> None:
            ax.plot(*(p[:, i] for i in range(dims)), *args, **kwargs)

        for q in run.q[:: max(1, len(run.q) // frames)]:
            draw(run.robot.joint_positions(q), "-", color=c, lw=0.8, alpha=0.35)
        for q, style, label in ((run.q[0], "k", "start"), (run.q[-1], c, "end")):
            draw(
                run.robot.joint_positions(q), "o-", color=style, lw=2.4, ms=4, label=f"{label} configuration"
            )
        draw(run.x_d, "k--", lw=1.2, label=desired_label(run.task))
        draw(run.x, color="gold", lw=1.2, label="end-effector path")
        draw(np.zeros((1, dims)), "ks", ms=7)
        frame_axes(ax, lo, hi)
        status = " (diverged)" if run.diverged else ""
        ax.set_title(f"({letter}) {_title(run)}{status}")
    labelled = [ax for ax in axes if ax.get_legend_handles_labels()[0]]
    if labelled:  # below the panels, where it covers neither the arm nor the ticks
        handles, labels = labelled[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside lower center", ncol=2 * cols, fontsize=8)
    fig.suptitle(f"{title}: motions{damping_suffix(runs)}")
    return fig


def _bars(ax: plt.Axes, names: Sequence[str], groups: Sequence[tuple[str, Sequence[float], float]]) -> None:
    width = 0.8 / len(groups)
    x = np.arange(len(names))
    for j, (label, values, alpha) in enumerate(groups):
        offset = (j - (len(groups) - 1) / 2) * width
        bars = ax.bar(
            x + offset,
            values,
            width,
            color=[color(m) for m in names],
            alpha=alpha,
            label=label,
            edgecolor="k",
            linewidth=0.5,
        )
        ax.bar_label(bars, fmt="%.3g", fontsize=7)
    ax.set_xticks(x, names)
    ax.grid(alpha=0.3, axis="y")


def work_impulse(runs: Sequence[Run], title: str) -> Figure:
    """Absolute mechanical work Σ|τ·q̇|T_s and torque impulse Σ‖τ‖T_s, one bar per scheme."""
    fig, (ax_w, ax_i) = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    names = [r.origin.method for r in runs]
    metrics = [r.metrics() for r in runs]
    _bars(ax_w, names, [("", [float(m["work"]) for m in metrics], 1.0)])
    _bars(ax_i, names, [("", [float(m["impulse"]) for m in metrics], 1.0)])
    ax_w.set_ylabel("work Σ|τᵢ q̇ᵢ| Tₛ [J]")
    ax_i.set_ylabel("impulse Σ‖τ‖ Tₛ [N·m·s]")
    ax_w.set_title("work")
    ax_i.set_title("impulse")
    fig.suptitle(f"{title}: work and impulse{damping_suffix(runs)}")
    return fig


def damping_comparison(undamped: Sequence[Run], damped: Sequence[Run], title: str) -> Figure:
    """‖q̇‖ over time with and without damping for each scheme, and the metrics side by side."""
    fig = plt.figure(figsize=(13, 9), constrained_layout=True)
    grid = fig.add_gridspec(2, 1, height_ratios=[1.6, 1])
    top, bottom = fig.add_subfigure(grid[0]), fig.add_subfigure(grid[1])
    axes = top.subplots(2, -(-len(undamped) // 2), sharex=True, squeeze=False)  # a column per W
    d = damped[0].origin.damping
    for ax, u, r in zip(axes.T.flat, undamped, damped, strict=False):
        c = color(u.origin.method)
        ax.plot(u.t, np.linalg.norm(u.qd, axis=1), color=c, ls="--", lw=1.2, label="D = 0")
        ax.plot(r.t, np.linalg.norm(r.qd, axis=1), color=c, lw=1.8, label=f"D = {d:g} I")
        ax.set_title(u.origin.method)
        ax.set_ylabel("‖q̇‖ [rad/s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("time t [s]")
    top.suptitle(f"{title}: joint velocity norm, undamped (dashed) and damped (solid)")
    bars = bottom.subplots(1, 4)
    names = [r.origin.method for r in undamped]
    mu, md = [r.metrics() for r in undamped], [r.metrics() for r in damped]
    for ax, key, label in zip(
        bars,
        ("peak_torque_norm", "impulse", "work", "final_joint_speed"),
        ("peak ‖τ‖ [N·m]", "impulse [N·m·s]", "work [J]", "final ‖q̇‖ [rad/s]"),
        strict=True,
    ):
        _bars(
            ax,
            names,
            [("D = 0", [float(m[key]) for m in mu], 0.4), (f"D = {d:g} I", [float(m[key]) for m in md], 1.0)],
        )
        ax.set_title(label, fontsize=9)
        ax.tick_params(axis="x", labelsize=7, rotation=45)
        if key == "final_joint_speed":
            ax.set_yscale("log")
    bars[0].legend(fontsize=7)
    return fig


def range_comparison(undamped: Sequence[Run], damped: Sequence[Run], title: str) -> Figure:
    """‖q̇‖ and the torque against its limits, max_i |τ_i| / τmax_i, over time for each run,
    undamped and damped side by side; the limit (1) dotted."""
    fig, axes = plt.subplots(2, 2, figsize=(12, 6.5), sharex=True, constrained_layout=True)
    for col, (runs, label) in enumerate(((undamped, "D = 0"), (damped, f"D = {_damping(damped)} I"))):
        for run in runs:
            m = run.origin.method
            style = {"color": color(m), "ls": linestyle(m), "lw": 1.5, "label": m}
            axes[0, col].plot(run.t, np.linalg.norm(run.qd, axis=1), **style)
            limits = np.asarray(run.robot.torque_limits, dtype=float)
            axes[1, col].plot(run.t, np.max(np.abs(run.tau) / limits, axis=1), **style)
        axes[0, col].set_title(label)
        axes[1, col].axhline(1.0, color="k", ls=":", lw=1.0)
        axes[1, col].set_yscale("log")
        axes[1, col].set_xlabel("time t [s]")
    axes[0, 0].set_ylabel("‖q̇‖ [rad/s]")
    axes[1, 0].set_ylabel("max_i |τ_i| / τmax_i")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8, ncol=2)
    fig.suptitle(f"{title}: torque-range weighted schemes against MTN and MBP, the torque limit dotted")
    return fig


def _damping(runs: Sequence[Run]) -> str:
    return f"{runs[0].origin.damping:g}" if runs else "d"


def bounded_comparison(unbounded: Sequence[Run], bounded: Sequence[Run], title: str) -> Figure:
    """Joint torques of each scheme with (solid) and without (dashed) the torque limits, the
    limits dotted, and the tracking error of the bounded schemes."""
    n = unbounded[0].robot.n
    limits = bounded[0].robot.torque_limits
    fig, axes = plt.subplots(n + 1, 1, figsize=(9, 2.3 * (n + 1)), sharex=True, constrained_layout=True)
    for u, b in zip(unbounded, bounded, strict=True):
        c = color(u.origin.method)
        for i in range(n):
            axes[i].plot(u.t, u.tau[:, i], color=c, ls="--", lw=0.9, alpha=0.5)
            axes[i].plot(b.t, b.tau[:, i], color=c, lw=1.5, label=b.origin.method if i == 0 else None)
        axes[n].plot(b.t, 1e3 * np.linalg.norm(b.x_d - b.x, axis=1), color=c, lw=1.3)
    for i in range(n):
        if limits is not None:
            torques = [r.tau[:, i] for r in (*unbounded, *bounded)]
            _limit_lines(axes[i], torques, -limits[i], limits[i], f"limit ±{limits[i]:g} N·m", right=True)
        axes[i].set_ylabel(f"τ{i + 1} [N·m]")
        axes[i].grid(alpha=0.3)
    axes[0].legend(ncol=6, fontsize=7, loc="upper left")
    axes[n].set_ylabel("tracking error\n(bounded) [mm]")
    axes[n].set_xlabel("time t [s]")
    axes[n].grid(alpha=0.3)
    fig.suptitle(f"{title}: bounded schemes (solid) against unbounded (dashed); limits dotted")
    return fig


#: a run has stopped when its final joint speed ‖q̇_N‖ is at most this [rad/s]
AT_REST = 0.05


def limits_and_rest(runs: Sequence[Run], limits: np.ndarray, title: str) -> Figure:
    """Which schemes stay within the torque limits *and* stop: for each run (a row) its peak torque
    against the limits, max_k,i |τ_k,i| / τmax_i (left, the limit 1 dotted), and its final joint
    speed ‖q̇_N‖ (right, `AT_REST` dotted); green where a run is within both, red where not."""
    tmax = np.asarray(limits, dtype=float)
    rows = []
    for run in runs:
        ratio = float(np.max(np.abs(run.tau) / tmax)) if run.samples else math.nan
        speed = float(np.linalg.norm(run.qd[-1])) if run.samples else math.nan
        kept = "limits kept" if run.origin.bounded else ""
        name = ", ".join(part for part in (run.origin.label, kept) if part)
        rows.append((name, ratio, speed, run.diverged))
    height = 1.2 + 0.24 * len(rows)
    fig, axes = plt.subplots(1, 2, figsize=(11, height), sharey=True, constrained_layout=True)
    y = np.arange(len(rows))[::-1]
    for (_, ratio, speed, diverged), yi in zip(rows, y, strict=True):
        good = ratio <= 1.0 + 1e-9 and speed <= AT_REST and not diverged
        c = "#2ca02c" if good else "#d62728"
        axes[0].plot([max(ratio, 1e-3)], [yi], "o", color=c, ms=6)
        axes[1].plot([max(speed, 1e-6)], [yi], "o", color=c, ms=6)
        if diverged:
            axes[1].annotate("diverged", (1e-6, yi), xytext=(4, -3), textcoords="offset points", fontsize=7)
    axes[0].axvline(1.0, color="k", ls=":", lw=1.0)
    axes[1].axvline(AT_REST, color="k", ls=":", lw=1.0)
    axes[0].set_yticks(y, [r[0] for r in rows], fontsize=7)
    for ax, label in zip(
        axes,
        ("peak torque / limit, max_k,i |τ_k,i| / τmax_i", "final joint speed ‖q̇_N‖ [rad/s]"),
        strict=True,
    ):
        ax.set_xscale("log")
        ax.set_xlabel(label)
        ax.grid(alpha=0.3, which="both", axis="x")
    limit_text = ", ".join(f"±{v:g}" for v in tmax)
    fig.suptitle(
        f"{title}: within the torque limits ({limit_text} N·m) and stopped (‖q̇_N‖ ≤ {AT_REST:g} rad/s): green"
    )
    return fig


def frontier_figure(points: Sequence[Any], at_rest: float = AT_REST) -> Figure:
    """Cost ratio to the optimum against µs per control step (`mintorque.frontier.Point`s), free
    end (undamped runs) and rest to rest (damped runs, and a receding horizon's condition "rest");
    circles: one step, squares: N previewed steps, triangles: receding horizons; a hollow marker:
    the run did not end at rest (‖q̇_N‖ > `at_rest`)."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 5), sharey=True, constrained_layout=True)
    titles = ("free end: D = 0", "rest to rest: D = 10 I (RH: its terminal condition, D = 0)")
    for ax, end, title in zip(axes, ("free", "rest"), titles, strict=True):
        for i, p in enumerate(p for p in points if p.end == end):
            receding = p.entry.receding is not None
            c = color("RH" if receding else p.entry.scheme.method)
            marker = "^" if receding else "o" if p.entry.scheme.previewed <= 1 else "s"
            filled = p.final_speed <= at_rest
            ax.plot(p.us_per_step, p.ratio, marker, color=c, mfc=c if filled else "none", ms=8)
            offset = (6, 4) if i % 2 == 0 else (6, -10)  # alternate sides: neighbours' labels apart
            ax.annotate(
                p.entry.label, (p.us_per_step, p.ratio), textcoords="offset points", xytext=offset, fontsize=8
            )
        ax.axhline(1.0, color="k", ls=":", lw=1.0)
        ax.set_xscale("log")
        ax.set_yscale("log")
        for axis, shown in ((ax.xaxis, "25"), (ax.yaxis, "235")):  # plain numbers on the log axes
            axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            axis.set_minor_formatter(
                FuncFormatter(lambda v, _, s=shown: f"{v:g}" if f"{v:g}"[0] in s else "")
            )
        ax.set_xlabel("µs per control step (median run)")
        ax.set_title(title)
        ax.grid(alpha=0.3, which="both")
    axes[0].set_ylabel("cost / whole-trajectory optimum (own W)")
    fig.suptitle(
        "The seed's long path: cost against computation "
        f"(hollow: ‖q̇_N‖ > {at_rest:g} rad/s; the optimum dotted)"
    )
    return fig


#: the resolution of the PNG figures [dots per inch]
DPI = 110


def save(fig: Figure, path: Path) -> None:
    """Write the figure as PNG, marked as mintorque's (its Software text chunk)."""
    from mintorque.files import PNG_SOFTWARE

    fig.savefig(path, dpi=DPI, format="png", metadata={"Software": PNG_SOFTWARE})
    plt.close(fig)
