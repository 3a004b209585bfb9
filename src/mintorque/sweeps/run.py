"""Running a sweep: chunks of rollouts on Dask workers (local processes or a cluster), into Parquet.

The results folder is a Parquet dataset, one file per chunk, and what identifies the sweep:

    DIR/_sweep.json             the normalised sweep, its SHA-256 and its size
    DIR/chunk-000000.parquet    rollouts 0 … chunk − 1, one row each
    DIR/chunk-000001.parquet    …

(`pyarrow.parquet.read_table(DIR)` reads them all: names starting with "_" or "." are skipped.)
A row holds `run` (the rollout's id), the swept values (one column per key, named by it),
`status` ("ok", "diverged" or "failed"), `error` (why a failed rollout failed) and the metrics
of metrics.csv (see :mod:`mintorque.metrics`, null for a failed rollout) with `samples`.

Nothing is lost and nothing is done twice: each chunk file is written under a temporary name
and renamed when whole, and a sweep run again with the same DIR computes only the chunks that
are not on disk (a DIR that holds another sweep is refused). At most two chunks per worker are
in flight, so memory stays flat whatever the sweep's size. Local runs and `--cluster` runs take
the same path: a local run starts a Dask cluster of its own on this machine (`local_cluster`).
When a worker dies the scheduler reruns its chunks on the others (a local worker's nanny starts
a new one); a chunk that was running on `distributed.scheduler.allowed-failures` + 1 dead
workers (Dask's default: 3 + 1) stops the sweep with a SweepError naming it.

A chunk is a pure function of the sweep and its index (`evaluate_chunk`), so a local run and a
cluster run give the same rows, bit for bit on machines with the same CPU and libraries: rows that
the compiled batch takes (planar and URDF arms, ideal plant, unbounded) run through
`mintorque.fast.run_batch` grouped by robot, one thread each (its rollouts are independent, so the
thread count changes nothing but speed), the others one by one through
`mintorque.runner.compiled_simulator`.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import ExitStack, closing
from dataclasses import dataclass
from itertools import chain
from pathlib import Path
from typing import TYPE_CHECKING

from rich.console import Console
from rich.progress import Progress, ProgressColumn, TextColumn
from rich.text import Text

from mintorque import terminal
from mintorque.sweeps.chunks import ChunkResult
from mintorque.sweeps.executors import _dask_results, connect, default_workers, local_cluster
from mintorque.sweeps.spec import Sweep
from mintorque.sweeps.store import (
    check_folder,
    init_folder,
    read_results,
    write_chunk,
)

if TYPE_CHECKING:
    from rich.progress import Task


@dataclass(frozen=True)
class ChunkDone:
    """What `run_sweep` reports after a chunk's file is written."""

    index: int
    path: Path
    rows: int
    diverged: int
    failed: int
    pid: int
    seconds: float


@dataclass(frozen=True)
class SweepSummary:
    """A sweep's rollouts by status (all of them on disk), what this run computed and how long it took."""

    out: Path
    rollouts: int
    computed: int
    skipped: int
    ok: int
    diverged: int
    failed: int
    wall_seconds: float
    compute_seconds: float
    example_error: str | None

    def line(self) -> str:
        failed = f", {self.failed:,} failed" if self.failed else ""
        error = self.example_error or ""
        error = error if len(error) <= 80 else error[:79] + "…"
        example = f" (e.g. {error})" if error else ""
        skipped = f"; {self.skipped:,} were on disk already" if self.skipped else ""
        return (
            f"wrote {self.out}: {self.rollouts:,} rollouts, {self.ok:,} ok, {self.diverged:,} diverged"
            f"{failed}{example}; computed {self.computed:,} in {self.wall_seconds:.1f} s{skipped}"
        )


class RateColumn(ProgressColumn):
    """Rollouts per second."""

    def render(self, task: Task) -> Text:
        speed = task.speed
        return Text("" if speed is None else f"{speed:,.0f}/s", style="progress.data.speed")


def _progress(console: Console) -> Progress:
    """The sweep's bar: rollouts done / total, how many diverged and failed, the rate, the time so
    far and the time left (`mintorque.terminal.counted`)."""
    failures = TextColumn("{task.fields[diverged]:,} diverged · {task.fields[failed]:,} failed")
    return terminal.counted(console, failures, RateColumn(), remaining=True)


def _summary(
    out: Path, sweep: Sweep, computed: int, skipped: int, wall: float, compute: float
) -> SweepSummary:
    table = read_results(out, ["status", "error"])
    status = Counter(table.column("status").to_pylist())
    errors = [e for e in table.column("error").to_pylist() if e is not None]
    return SweepSummary(
        out,
        table.num_rows,
        computed,
        skipped,
        status["ok"],
        status["diverged"],
        status["failed"],
        wall,
        compute,
        Counter(errors).most_common(1)[0][0] if errors else None,
    )


def run_sweep(
    sweep: Sweep,
    out: Path,
    *,
    workers: int | None = None,
    cluster: str | None = None,
    console: Console | None = None,
    on_chunk: Callable[[ChunkDone], None] | None = None,
) -> SweepSummary:
    """Run every rollout of `sweep` not yet in `out`, on a Dask cluster of `workers` local
    processes (default: all cores) or on the Dask scheduler at `cluster`, writing each chunk as
    it finishes.

    Checks the folder and reaches the scheduler before anything is written; raises SweepError
    (one line) when either fails. `on_chunk` is called after each chunk's file is written.
    """
    out = Path(out)
    done = check_folder(out, sweep)
    processes = workers or default_workers()
    with ExitStack() as stack:
        client = connect(cluster) if cluster is not None else None
        if client is not None:
            stack.callback(client.close)
        init_folder(out, sweep)
        skipped = sum(len(sweep.chunk_runs(i)) for i in done)
        pending = (i for i in range(sweep.chunks) if i not in done)
        where = f"on {cluster}" if cluster is not None else f"on {processes} processes"
        started = time.perf_counter()
        bar = stack.enter_context(_progress(console or Console(stderr=True)))
        task = bar.add_task(
            f"{sweep.name} {where}", total=sweep.size, completed=skipped, diverged=0, failed=0
        )
        results: Iterator[ChunkResult] = iter(())
        if (first := next(pending, None)) is not None:  # no workers started for a sweep that is done
            if client is None:
                client = stack.enter_context(local_cluster(processes))
            results = stack.enter_context(closing(_dask_results(sweep, chain([first], pending), client)))
        computed, compute = 0, 0.0
        diverged = failed = 0
        for result in results:
            path = write_chunk(out, result)
            status = Counter(result.table.column("status").to_pylist())
            diverged += status["diverged"]
            failed += status["failed"]
            computed += result.table.num_rows
            compute += result.seconds
            bar.update(task, advance=result.table.num_rows, diverged=diverged, failed=failed)
            if on_chunk is not None:
                rows, pid, seconds = result.table.num_rows, result.pid, result.seconds
                on_chunk(
                    ChunkDone(result.index, path, rows, status["diverged"], status["failed"], pid, seconds)
                )
    return _summary(out, sweep, computed, skipped, time.perf_counter() - started, compute)
