"""The metrics table printed on the terminal."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

from rich.console import Console
from rich.table import Table

COLUMNS = (
    ("path", "path", "{}"),
    ("method", "method", "{}"),
    ("damping", "d", "{:g}"),
    ("preview", "p", "{}"),
    ("peak_torque_norm", "peak ‖τ‖\n[N·m]", "{:.2f}"),
    ("torque_norm_sq_integral", "∫‖τ‖²\n[N²m²s]", "{:.1f}"),
    ("impulse", "impulse\n[N·m·s]", "{:.2f}"),
    ("work", "work\n[J]", "{:.2f}"),
    ("peak_joint_speed", "peak ‖q̇‖\n[rad/s]", "{:.3f}"),
    ("final_joint_speed", "final ‖q̇‖\n[rad/s]", "{:.4f}"),
    ("peak_tracking_error", "track err\n[mm]", "{:.3f}"),
    ("diverged", "diverged", "{}"),
)


def metrics_table(rows: Sequence[dict[str, Any]], title: str = "metrics") -> Table:
    table = Table(title=title, header_style="bold")
    for _, header, _ in COLUMNS:
        table.add_column(header, justify="right")
    for row in rows:
        cells = []
        for key, _, fmt in COLUMNS:
            value = row.get(key, "")
            if key == "peak_tracking_error":
                value = 1e3 * value
            elif key == "diverged":
                value = "yes" if value else "no"
            cells.append(fmt.format(value) if value != "" else "")
        table.add_row(*cells)
    return table


def print_table(rows: Sequence[dict[str, Any]], title: str, console: Console | None = None) -> None:
    if console is None:
        console = Console() if sys.stdout.isatty() else Console(width=200)
    console.print(metrics_table(rows, title))
