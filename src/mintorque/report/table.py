"""The metrics table printed on the terminal."""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from typing import Any

from rich.console import Console
from rich.table import Table

from mintorque.metrics import LIMIT_METRICS, metric_label
from mintorque.schemes.objectives import Weighting
from mintorque.simulation.run import OPTIMUM


def _header(name: str, unit: str | None = None) -> str:
    return metric_label(name, unit).replace(" [", "\n[")


COLUMNS = (
    ("path", "path", "{}"),
    ("method", "method", "{}"),
    ("damping", "d", "{:g}"),
    ("preview", "p", "{}"),
    ("bounded", "limits", "{}"),
    ("peak_torque_norm", _header("peak_torque_norm"), "{:.2f}"),
    ("torque_norm_sq_integral", _header("torque_norm_sq_integral"), "{:.1f}"),
    ("impulse", _header("impulse"), "{:.2f}"),
    ("work", _header("work"), "{:.2f}"),
    ("peak_joint_speed", _header("peak_joint_speed"), "{:.3f}"),
    ("final_joint_speed", _header("final_joint_speed"), "{:.4f}"),
    ("peak_tracking_error", _header("peak_tracking_error", "mm"), "{:.3f}"),
    ("peak_orientation_error", _header("peak_orientation_error", "mrad"), "{:.3f}"),
    ("peak_speed_ratio", _header("peak_speed_ratio"), "{:.3f}"),
    ("peak_torque_ratio", _header("peak_torque_ratio"), "{:.3f}"),
    ("min_position_margin", _header("min_position_margin"), "{:.3f}"),
    ("cost_ratio", _header("cost_ratio"), "{:.3f}"),
    ("diverged", "diverged", "{}"),
)


def cells(row: dict[str, Any]) -> list[str]:
    """The row's cells under `COLUMNS`, formatted: the one formatting of the terminal and the page."""
    out = []
    for key, _, fmt in COLUMNS:
        value = row.get(key, "")
        if key in LIMIT_METRICS and isinstance(value, float) and math.isnan(value):
            value = ""  # the arm has no such limit
        if key in ("peak_tracking_error", "peak_orientation_error") and value != "":
            value = 1e3 * value
        elif key == "bounded" and value and row.get("relaxed_steps"):
            value = f"yes, task relaxed at {row['relaxed_steps']} steps"  # what the tracking error says
        elif key in ("diverged", "bounded"):
            value = "yes" if value else "no"
        elif key == "method" and value == OPTIMUM and row.get("weighting") in Weighting.__members__:
            value = f"{OPTIMUM} {Weighting[row['weighting']].label}"
        if isinstance(value, float) and abs(value) >= 1e6:  # a diverged run's 1e147 N·m, readable
            out.append(f"{value:.3g}")
            continue
        out.append(fmt.format(value) if value != "" else "")
    return out


def metrics_table(rows: Sequence[dict[str, Any]], title: str = "metrics") -> Table:
    table = Table(title=title, header_style="bold")
    for _, header, _ in COLUMNS:
        table.add_column(header, justify="right")
    for row in rows:
        table.add_row(*cells(row))
    return table


def print_table(rows: Sequence[dict[str, Any]], title: str, console: Console | None = None) -> None:
    if console is None:
        console = Console() if sys.stdout.isatty() else Console(width=200)
    console.print(metrics_table(rows, title))


def _scheme_table(title: str, arm: dict[str, Any], extra: list[tuple[str, str]]) -> Table:
    """One arm's schemes: µs per step, rollouts per second, the ratio to the Pinocchio step and the
    bounded step (µs, its ratio to the unbounded one, the share of steps that needed the QP), then
    `extra` rows (label, µs) and the Pinocchio and NumPy MBP steps."""
    pin_us = arm["pinocchio_mbp_us_per_step"]
    bounded = arm.get("bounded", {})
    table = Table(title=title, header_style="bold")
    headers = ["scheme", "µs / step", "rollouts / s", "× faster than Pinocchio MBP"]
    headers += ["bounded µs / step", "bounded / unbounded", "QP steps"] if bounded else []
    for header in headers:
        table.add_column(header, justify="right")
    for name, row in arm["schemes"].items():
        cells = [
            name,
            f"{row['us_per_step']:.3f}",
            f"{row['rollouts_per_s']:,.0f}",
            f"{pin_us / row['us_per_step']:,.0f}",
        ]
        if bounded and name in bounded:
            b = bounded[name]
            cells += [f"{b['us_per_step']:.3f}", f"{b['ratio']:.2f}×", f"{100 * b['qp_fraction']:.0f} %"]
        elif bounded:  # a scheme benchmarked unbounded only (the multi-step previews)
            cells += ["", "", ""]
        table.add_row(*cells)
    blank = [""] * (len(headers) - 2)
    for label, value in extra:
        table.add_row(label, value, *blank)
    table.add_row("MBP, Pinocchio + NumPy", f"{pin_us:.1f}", "", "1", *blank[2:])
    table.add_row("MBP, NumPy reference", f"{arm['numpy_mbp_us_per_step']:.1f}", *blank)
    return table


def _window_table(title: str, windows: dict[str, dict[str, float]]) -> Table:
    """µs per step of MBP with each window policy, and what choosing the window costs: one
    evaluation of a policy (features and network, timed alone) over its interval, or a
    look-ahead's rollouts (its run's time over MBP's at p = 100)."""
    table = Table(title=title, header_style="bold")
    for header in ("window", "µs / step", "choosing p_k, µs / step", "one evaluation, µs"):
        table.add_column(header, justify="right")
    for name, row in windows.items():
        once = row.get("policy_us_per_evaluation")
        cells = (f"{row['us_per_step']:.2f}", f"{row['policy_us_per_step']:.2f}")
        table.add_row(name, *cells, "—" if once is None else f"{once:.2f}")
    return table


def print_bench(result: dict[str, Any], console: Console | None = None) -> None:
    """The benchmark as tables: per scheme on the 3R, batch throughput, per scheme on the Panda."""
    console = console or Console()
    share = 100 * result["bounded_mbp_qp_fraction"]
    bounded = (
        f"MBP bounded, NumPy + ProxSuite (QP on {share:.0f} % of steps)",
        f"{result['bounded_mbp_us_per_step']:.1f}",
    )
    title = f"control step, seed's 3R, long path ({result['steps_per_rollout']} steps)"
    console.print(_scheme_table(title, result, [bounded]))
    console.print(_window_table("MBP's window policies, seed's 3R", result["windows"]))
    b = result["batch"]
    batch = Table(title=f"batch of {b['rollouts']} long-path MBP rollouts", header_style="bold")
    for header in ("cores", "steps / s", "rollouts / s"):
        batch.add_column(header, justify="right")
    per = result["steps_per_rollout"]
    batch.add_row("1", f"{b['steps_per_s_1core']:,.0f}", f"{b['steps_per_s_1core'] / per:,.0f}")
    batch.add_row(str(b["cores"]), f"{b['steps_per_s_all']:,.0f}", f"{b['steps_per_s_all'] / per:,.0f}")
    console.print(batch)
    arm = result["arms"]["panda"]
    title = f"control step, Franka Panda (7 joints), its default line ({arm['steps_per_rollout']} steps)"
    step = ("MBP, CompiledStep from Python", f"{arm['compiled_step_from_python_us']:.2f}")
    console.print(_scheme_table(title, arm, [step]))
    console.print(_window_table("MBP's window policies, Franka Panda", arm["windows"]))
    pb = arm["batch"]
    console.print(
        f"Panda batch of {pb['rollouts']} MBP rollouts: {pb['steps_per_s_1core']:,.0f} steps/s on 1 core, "
        f"{pb['steps_per_s_all']:,.0f} on {pb['cores']} ({pb['scaling']:.2f}×)"
    )
    c, m = result["compile"], result["machine"]
    origin = "loaded from the cache" if c["from_cache"] else "compiled"
    console.print(
        f"scaling {b['scaling']:.2f}× on {b['cores']} cores; first call {c['rollout_first_call_s']:.2f} s "
        f"(rollout) and {c['batch_first_call_s']:.2f} s (batch), {origin} ({c['cache_dir']}); "
        f"medians of {result['repeat']} runs; {m['cpu']}, {m['cores']} cores, Python {m['python']}"
    )
