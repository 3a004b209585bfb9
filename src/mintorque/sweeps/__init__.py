"""Sweeps: many rollouts over a grid or random samples of experiment keys, into a Parquet dataset.

`spec` reads sweep files and expands them into rollouts; `chunks` runs a chunk of them,
`store` keeps the results folder, `executors` runs chunks on a Dask cluster (one of local
processes started for the sweep, or the user's), and `run` puts these together with a progress
bar; `plot` draws a metric over the swept keys, `commands` is the command line (`mintorque
sweep`, `mintorque plot-sweep`).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

#: each name's module, imported on first use: the command line loads none of it (nor NumPy, Numba
#: and Dask behind it) to start, or to answer `--help`
_HOMES = {
    "Axis": "spec",
    "ChunkDone": "run",
    "Sweep": "spec",
    "SweepError": "store",
    "SweepSummary": "run",
    "evaluate_chunk": "chunks",
    "load_sweep": "spec",
    "parse_sweep": "spec",
    "read_results": "store",
    "run_sweep": "run",
}

__all__ = [
    "Axis",
    "ChunkDone",
    "Sweep",
    "SweepError",
    "SweepSummary",
    "evaluate_chunk",
    "load_sweep",
    "parse_sweep",
    "read_results",
    "run_sweep",
]

if TYPE_CHECKING:
    from mintorque.sweeps.chunks import evaluate_chunk
    from mintorque.sweeps.run import ChunkDone, SweepSummary, run_sweep
    from mintorque.sweeps.spec import Axis, Sweep, load_sweep, parse_sweep
    from mintorque.sweeps.store import SweepError, read_results


def __dir__() -> list[str]:
    return sorted(__all__)


def __getattr__(name: str) -> Any:
    if name in _HOMES:
        value = getattr(importlib.import_module(f"mintorque.sweeps.{_HOMES[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'mintorque.sweeps' has no attribute {name!r}")
