"""Sweeps: many rollouts over a grid or random samples of experiment keys, into a Parquet dataset.

`spec` reads sweep files and expands them into rollouts; `chunks` runs a chunk of them,
`store` keeps the results folder, `executors` runs chunks on a Dask cluster (one of local
processes started for the sweep, or the user's), and `run` puts these together with a progress
bar; `plot` draws a metric over the swept keys, `commands` is the command line (`mintorque
sweep`, `mintorque plot-sweep`).
"""

from mintorque.sweeps.chunks import evaluate_chunk
from mintorque.sweeps.run import ChunkDone, SweepSummary, run_sweep
from mintorque.sweeps.spec import Axis, Sweep, load_sweep, parse_sweep
from mintorque.sweeps.store import SweepError, read_results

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
