"""Writing results: metrics rows and CSV files (the folders they go in: `mintorque.files`)."""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mintorque.metrics import LIMIT_METRICS
from mintorque.simulation.run import Run

#: leading columns of metrics.csv, before the metrics themselves
KEY_COLUMNS = ("path", "method", "damping", "preview", "preview_steps", "plant", "bounded")


def run_row(run: Run) -> dict[str, Any]:
    """One row of metrics.csv: path, method, damping, preview p and steps N, plant, bounded, then
    the metrics."""
    row: dict[str, Any] = {
        "path": run.task.name,
        "method": run.origin.method,
        "damping": run.origin.damping,
        "preview": run.origin.preview,
        "preview_steps": run.origin.preview_steps,
        "plant": run.origin.plant,
        "bounded": run.origin.bounded,
    }
    row.update(run.results())
    return row


def run_filename(run: Run) -> str:
    """A file stem naming the run: path_method_dD, with _bounded or _mujoco when so."""
    o = run.origin
    if o.optimal:
        return f"{run.task.name}_{o.method}_{o.weighting.name}{'_rest' if o.rest else ''}"
    stem = f"{run.task.name}_{o.method}_d{o.damping:g}"
    if o.preview_steps > 1:
        stem += f"_N{o.preview_steps}"
    if o.bounded:
        stem += "_bounded"
    if o.plant != "ideal":
        stem += f"_{o.plant}"
    return stem


def write_rows(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    columns: list[str] = []
    for row in rows:
        columns.extend(key for key in row if key not in columns)
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: _cell(k, v) for k, v in row.items()})


def _cell(key: str, value: Any) -> Any:
    """A CSV cell: floats exactly (repr), and an empty cell for the metric of a limit the arm lacks."""
    if not isinstance(value, float):
        return value
    return "" if key in LIMIT_METRICS and math.isnan(value) else repr(value)
