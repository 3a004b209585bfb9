"""Writing results: a folder that appears whole or not at all, metrics rows and CSV files."""

from __future__ import annotations

import csv
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from mintorque.simulation.run import Run

#: leading columns of metrics.csv, before the metrics themselves
KEY_COLUMNS = ("path", "method", "damping", "preview", "plant", "bounded")


@contextmanager
def atomic_directory(target: Path) -> Iterator[Path]:
    """Yield a temporary folder beside `target`; on success it replaces `target` in one rename.

    On any error (or Ctrl-C) the temporary folder is removed and `target` is left as it was.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp-", dir=target.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if target.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
        target.rename(old / target.name)
    tmp.rename(target)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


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
    row.update(run.metrics())
    relaxed = run.extra.get("relaxed_steps", [])
    if row["bounded"]:
        row["relaxed_steps"] = len(relaxed)  # type: ignore[arg-type]
    row.update({k: v for k, v in run.extra.items() if k not in ("plant", "bounded", "relaxed_steps")})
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
