"""Writing results: metrics rows and CSV files (the folders they go in: `mintorque.files`)."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mintorque.simulation.run import Run

#: leading columns of metrics.csv, before the metrics themselves
KEY_COLUMNS = ("path", "method", "damping", "preview", "plant", "bounded")


def run_row(run: Run) -> dict[str, Any]:
    """One row of metrics.csv: path, method, damping, preview, then the metrics."""
    row: dict[str, Any] = {
        "path": run.task.name,
        "method": run.scheme.method,
        "damping": run.scheme.damping,
        "preview": run.scheme.preview_name,
        "plant": run.extra.get("plant", "ideal"),
        "bounded": bool(run.extra.get("bounded", False)),
    }
    row.update(run.results())
    return row


def run_filename(run: Run) -> str:
    """A file stem naming the run: path_method_dD, with _bounded or _mujoco when so."""
    if run.extra.get("method") == "OPT":
        return f"{run.task.name}_OPT_{run.extra['weighting']}{'_rest' if run.extra.get('rest') else ''}"
    stem = f"{run.task.name}_{run.scheme.method}_d{run.scheme.damping:g}"
    if run.extra.get("bounded"):
        stem += "_bounded"
    if run.extra.get("plant", "ideal") != "ideal":
        stem += f"_{run.extra['plant']}"
    return stem


def write_rows(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    columns: list[str] = []
    for row in rows:
        columns.extend(key for key in row if key not in columns)
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
