"""The tables printed on the terminal: the metrics and the benchmark.

Every cell is plain text (a unit such as `[rad/s]` is not rich markup). A number is never cut
or wrapped: off a terminal (a pipe, a file) a table is printed at its own width, each row on one
line; on a terminal it takes the terminal's width, its label columns wrapping as needed, and a
table that cannot fit its numbers there is printed as wide as they need.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Collection, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from rich.cells import cell_len
from rich.console import Console, RenderableType
from rich.table import Table
from rich.text import Text

from mintorque.metrics import LIMIT_METRICS, metric_label
from mintorque.schemes.objectives import Weighting
from mintorque.schemes.registry import PTR
from mintorque.simulation.run import OPTIMUM

#: metrics shown in a smaller unit than their SI one (tables, sweep figures): (unit, factor)
DISPLAY_UNITS: dict[str, tuple[str, float]] = {
    "peak_tracking_error": ("mm", 1e3),
    "peak_orientation_error": ("mrad", 1e3),
    "peak_deviation_from_ideal": ("mm", 1e3),
}


def shown_unit(name: str) -> str | None:
    """The unit tables and figures show a metric in, if not its own (`DISPLAY_UNITS`)."""
    return DISPLAY_UNITS[name][0] if name in DISPLAY_UNITS else None


def shown(name: str, value: float) -> float:
    """A metric's value in the unit tables and figures show it in (`DISPLAY_UNITS`)."""
    return DISPLAY_UNITS[name][1] * value if name in DISPLAY_UNITS else value


def _header(name: str) -> str:
    """The column's label on lines of at most 14 characters, its unit (`shown_unit`) on a line of its own."""
    label, bracket, rest = metric_label(name, shown_unit(name)).partition(" [")
    return textwrap.fill(label, 14) + ("\n[" + rest if bracket else "")


#: the metrics' columns in the table, each (metric, format), headed by the metric's label (`_header`)
METRIC_FORMATS = (
    ("peak_torque_norm", "{:.2f}"),
    ("torque_norm_sq_integral", "{:.1f}"),
    ("impulse", "{:.2f}"),
    ("work", "{:.2f}"),
    ("peak_joint_speed", "{:.3f}"),
    ("final_joint_speed", "{:.4f}"),
    ("peak_tracking_error", "{:.3f}"),
    ("peak_orientation_error", "{:.3f}"),
    ("peak_speed_ratio", "{:.3f}"),
    ("peak_torque_ratio", "{:.3f}"),
    ("min_position_margin", "{:.3f}"),
    ("cost_ratio", "{:.3f}"),
)

COLUMNS = (
    ("path", "path", "{}"),
    ("method", "method", "{}"),
    ("damping", "d", "{:g}"),
    ("preview", "p", "{}"),
    ("bounded", "limits", "{}"),
    *((name, _header(name), fmt) for name, fmt in METRIC_FORMATS),
    ("diverged", "diverged", "{}"),
)


def cells(row: dict[str, Any]) -> list[str]:
    """The row's cells under `COLUMNS`, formatted: the one formatting of the terminal and the page."""
    out = []
    for key, _, fmt in COLUMNS:
        value = row.get(key, "")
        if key in LIMIT_METRICS and isinstance(value, float) and math.isnan(value):
            value = ""  # the arm has no such limit
        if key in DISPLAY_UNITS and value != "":
            value = shown(key, value)
        elif key == "bounded" and row.get("method") == PTR:  # it keeps the torque limits itself
            relaxed = row.get("relaxed_steps")
            value = "torque" + (f", task relaxed at {relaxed} steps" if relaxed else "")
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


#: the metrics table's columns of words, which may wrap on a narrow terminal (the rest hold numbers)
LABEL_COLUMNS = ("path", "method", "bounded")


def text_table(
    title: str, headers: Sequence[str], rows: Sequence[Sequence[str]], labels: Collection[int] = (0,)
) -> Table:
    """A table of plain text, right-aligned, whose number columns (all but those at `labels`)
    keep every cell whole: never wrapped, never cut, as wide as their longest line (the header's
    lines included). A label column may wrap its words, and folds a word longer than the column."""
    table = Table(title=title, header_style="bold")
    for j, header in enumerate(headers):
        if j in labels:
            table.add_column(Text(header), justify="right", overflow="fold")
            continue
        lines = [line for text in (header, *(row[j] for row in rows)) for line in text.split("\n")]
        table.add_column(Text(header), justify="right", no_wrap=True, min_width=max(map(cell_len, lines)))
    for row in rows:
        table.add_row(*(Text(cell) for cell in row))
    return table


def table_width(table: Table, console: Console, natural: bool) -> int:
    """The width `table` is printed at on `console`: its own width, its title's included, with
    `natural` (every row on one line); otherwise the console's width, or the least width that keeps
    its numbers whole if that is more."""
    unbounded = console.options.update_width(10**6)
    measured = console.measure(table, options=unbounded)
    if natural:
        title = max(map(cell_len, str(table.title or "").split("\n")))
        return max(measured.maximum, title)
    return max(console.width, measured.minimum)


@contextmanager
def _width(console: Console, width: int) -> Iterator[None]:
    """The console at `width` columns for a while."""
    before = console.width
    if width == before:
        yield
        return
    console.width = width
    try:
        yield
    finally:
        console.width = before


def print_fitted(renderable: RenderableType, console: Console | None = None) -> None:
    """Print a table (or a line of text) so that no number is cut or wrapped: off a terminal at
    the table's own width (a line of text unwrapped), on a terminal at its width unless the
    table's numbers need more (`table_width`)."""
    console = console or Console()
    natural = not console.is_terminal
    if not isinstance(renderable, Table):
        console.print(renderable, soft_wrap=natural)
        return
    with _width(console, table_width(renderable, console, natural)):
        console.print(renderable)


def metrics_table(rows: Sequence[dict[str, Any]], title: str = "metrics") -> Table:
    keys = [key for key, _, _ in COLUMNS]
    labels = {keys.index(key) for key in LABEL_COLUMNS}
    return text_table(title, [header for _, header, _ in COLUMNS], [cells(row) for row in rows], labels)


def print_table(rows: Sequence[dict[str, Any]], title: str, console: Console | None = None) -> None:
    """The metrics table, every number whole (`print_fitted`)."""
    print_fitted(metrics_table(rows, title), console)


def _scheme_table(title: str, arm: dict[str, Any], extra: list[tuple[str, str]]) -> Table:
    """One arm's schemes: µs per step, rollouts per second, the ratio to the Pinocchio step and the
    bounded step (µs, its ratio to the unbounded one, the share of steps that needed the QP), then
    `extra` rows (label, µs) and the Pinocchio and NumPy MBP steps."""
    pin_us = arm["pinocchio_mbp_us_per_step"]
    bounded = arm.get("bounded", {})
    headers = ["scheme", "µs / step", "rollouts / s", "× faster than\nPinocchio MBP"]
    headers += ["bounded\nµs / step", "bounded /\nunbounded", "QP steps"] if bounded else []
    rows = []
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
        rows.append(cells)
    blank = [""] * (len(headers) - 2)
    for label, value in extra:
        rows.append([label, value, *blank])
    rows.append(["MBP, Pinocchio + NumPy", f"{pin_us:.1f}", "", "1", *blank[2:]])
    rows.append(["MBP, NumPy reference", f"{arm['numpy_mbp_us_per_step']:.1f}", *blank])
    return text_table(title, headers, rows)


def _ptr_rows(arm: dict[str, Any]) -> list[tuple[str, str]]:
    """PTR's row, (label, µs per step), when it was measured: its step against MBP's."""
    row = arm.get("bounded", {}).get("PTR")
    if row is None:
        return []
    share = 100 * row["relaxed_fraction"]
    label = (
        f"PTR, keeping the torque limits ({row['ratio_to_mbp']:.1f}× MBP; relaxed on {share:.0f} % of steps)"
    )
    return [(label, f"{row['us_per_step']:.3f}")]


def _window_table(title: str, windows: dict[str, dict[str, float]]) -> Table:
    """µs per step of MBP with each window policy, and what choosing the window costs: one
    evaluation of a policy (features and network, timed alone) over its interval, or a
    look-ahead's rollouts (its run's time over MBP's at p = 100)."""
    headers = ("window", "µs / step", "choosing p_k,\nµs / step", "one evaluation,\nµs")
    rows = []
    for name, row in windows.items():
        once = row.get("policy_us_per_evaluation")
        cells = (f"{row['us_per_step']:.2f}", f"{row['policy_us_per_step']:.2f}")
        rows.append([name, *cells, "—" if once is None else f"{once:.2f}"])
    return text_table(title, headers, rows)


def print_bench(result: dict[str, Any], console: Console | None = None) -> None:
    """The benchmark as tables: per scheme on the 3R, batch throughput, per scheme on the Panda;
    every number whole, on a terminal or off one (`print_fitted`)."""
    console = console or Console()
    share = 100 * result["bounded_mbp_qp_fraction"]
    bounded = (
        f"MBP bounded, NumPy + ProxSuite (QP on {share:.0f} % of steps)",
        f"{result['bounded_mbp_us_per_step']:.1f}",
    )
    title = f"control step, seed's 3R, long path ({result['steps_per_rollout']} steps)"
    print_fitted(_scheme_table(title, result, [*_ptr_rows(result), bounded]), console)
    print_fitted(_window_table("MBP's window policies, seed's 3R", result["windows"]), console)
    b = result["batch"]
    per = result["steps_per_rollout"]
    batch = [
        ["1", f"{b['steps_per_s_1core']:,.0f}", f"{b['steps_per_s_1core'] / per:,.0f}"],
        [str(b["cores"]), f"{b['steps_per_s_all']:,.0f}", f"{b['steps_per_s_all'] / per:,.0f}"],
    ]
    title = f"batch of {b['rollouts']} long-path MBP rollouts"
    print_fitted(text_table(title, ("cores", "steps / s", "rollouts / s"), batch, labels=()), console)
    arm = result["arms"]["panda"]
    title = f"control step, Franka Panda (7 joints), its default line ({arm['steps_per_rollout']} steps)"
    step = ("MBP, CompiledStep from Python", f"{arm['compiled_step_from_python_us']:.2f}")
    print_fitted(_scheme_table(title, arm, [*_ptr_rows(arm), step]), console)
    print_fitted(_window_table("MBP's window policies, Franka Panda", arm["windows"]), console)
    pb = arm["batch"]
    c, m = result["compile"], result["machine"]
    origin = "loaded from the cache" if c["from_cache"] else "compiled"
    for line in (
        f"Panda batch of {pb['rollouts']} MBP rollouts: {pb['steps_per_s_1core']:,.0f} steps/s on 1 core, "
        f"{pb['steps_per_s_all']:,.0f} on {pb['cores']} ({pb['scaling']:.2f}×)",
        f"scaling {b['scaling']:.2f}× on {b['cores']} cores; first call {c['rollout_first_call_s']:.2f} s "
        f"(rollout) and {c['batch_first_call_s']:.2f} s (batch), {origin} ({c['cache_dir']}); "
        f"medians of {result['repeat']} runs; {m['cpu']}, {m['cores']} cores, Python {m['python']}",
    ):
        print_fitted(Text(line), console)
