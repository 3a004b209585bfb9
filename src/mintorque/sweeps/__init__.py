"""Sweeps: many rollouts over a grid or random samples of experiment keys, into a Parquet dataset.

`spec` reads sweep files and expands them into rollouts, `run` computes them in chunks on local
processes or a Dask cluster, `plot` draws a metric over the swept keys, `commands` is the
command line (`mintorque sweep`, `mintorque plot-sweep`).
"""

from mintorque.sweeps.run import ChunkDone, SweepError, SweepSummary, evaluate_chunk, read_results, run_sweep
from mintorque.sweeps.spec import Axis, Sweep, load_sweep, parse_sweep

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
