"""Running a sweep: chunks of rollouts on a local process pool or a Dask cluster, into Parquet.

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
in flight, so memory stays flat whatever the sweep's size. A local worker that dies breaks the
pool: it is restarted and the chunks that were in flight are submitted again; on Dask the
scheduler reruns a dead worker's tasks elsewhere.

A chunk is a pure function of the sweep and its index (`evaluate_chunk`), so a local run and a
cluster run give the same rows, bit for bit on machines with the same CPU and libraries: rows that
the compiled batch takes (planar arms, ideal plant, unbounded) run through
`mintorque.fast.run_batch` grouped by robot, one thread each (its rollouts are independent, so the
thread count changes nothing but speed), the others one by one through
`mintorque.runner.compiled_simulator`.
"""

from __future__ import annotations

import json
import os
import re
import signal
import threading
import time
from collections import Counter
from collections.abc import Callable, Generator, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import closing
from dataclasses import dataclass
from itertools import chain
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    ProgressColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.text import Text

from mintorque.exceptions import MintorqueError, WorkspaceError
from mintorque.experiment import Experiment, build, parse_config
from mintorque.metrics import METRIC_NAMES
from mintorque.simulation.loop import sample_count
from mintorque.sweeps.spec import Kind, Sweep

if TYPE_CHECKING:
    import pyarrow as pa
    from distributed import Client
    from rich.progress import Task

SPEC_FILE = "_sweep.json"
CHUNK_GLOB = "chunk-*.parquet"
#: a chunk's file name: at least six digits, as many as its index needs
CHUNK_NAME = re.compile(r"chunk-(\d{6,})\.parquet")
#: seconds to wait for a Dask scheduler to answer, and for it to have a worker
CONNECT_TIMEOUT = 5.0
#: a Dask scheduler's address: [tcp|tls|ws|wss|ucx://]HOST:PORT
ADDRESS = re.compile(r"^((tcp|tls|ws|wss|ucx)://)?(\[[0-9a-fA-F:]+\]|[^:/\s]+):([1-9][0-9]{0,4})$")
#: chunks in flight per worker
IN_FLIGHT = 2
#: a chunk in flight when this many local pools broke stops the sweep
MAX_POOL_BREAKS = 3
STATUSES = ("ok", "diverged", "failed")


class SweepError(MintorqueError):
    """A sweep that cannot run as asked: its folder, its cluster, its workers."""


def chunk_name(index: int) -> str:
    return f"chunk-{index:06d}.parquet"


def metric_columns(joints: int) -> list[str]:
    """The metric columns of a row: metrics.csv's, then `samples` and the optional ones."""
    per_joint = [f"peak_torque_j{i + 1}" for i in range(joints)]
    return [*METRIC_NAMES, *per_joint, "diverged", "samples", "peak_deviation_from_ideal", "relaxed_steps"]


def schema(sweep: Sweep) -> pa.Schema:
    """The columns of every chunk file: run, the swept keys, status, error, the metrics."""
    import pyarrow as pa

    types: dict[Kind, pa.DataType] = {
        "float": pa.float64(), "int": pa.int64(), "str": pa.string(), "bool": pa.bool_(),
        "floats": pa.list_(pa.float64()), "strs": pa.list_(pa.string()),
    }  # fmt: skip
    special = {"diverged": pa.bool_(), "samples": pa.int64(), "relaxed_steps": pa.int64()}
    fields = [pa.field("run", pa.int64(), nullable=False)]
    fields += [pa.field(axis.key, types[axis.kind]) for axis in sweep.axes]
    fields += [pa.field("status", pa.string(), nullable=False), pa.field("error", pa.string())]
    fields += [pa.field(name, special.get(name, pa.float64())) for name in metric_columns(sweep.joints)]
    return pa.schema(fields)


@dataclass(frozen=True)
class ChunkResult:
    """The rows of one chunk, the process that computed them and its compute time [s]."""

    index: int
    table: pa.Table
    pid: int
    seconds: float


def _batchable(e: Experiment) -> bool:
    from mintorque.fast import supports

    return supports(e.robot) and e.plant == "ideal" and not e.bounded


def _in_batch_reach(e: Experiment) -> bool:
    """Whether run_batch's exact line check accepts this rollout (it rejects a whole batch)."""
    from mintorque.fast.simulate import check_lines

    try:
        check_lines(
            e.robot,  # type: ignore[arg-type]
            np.asarray([e.task.x0]),
            np.asarray([e.task.direction]),
            np.asarray([e.task.length]),
        )
    except WorkspaceError:
        return False
    return True


def _robot_key(e: Experiment) -> tuple[tuple[float, ...], ...]:
    from mintorque.fast.simulate import arm_record

    return tuple(tuple(a.tolist()) for a in arm_record(e.robot))  # type: ignore[arg-type]


def _failure(error: BaseException) -> str:
    text = str(error).splitlines()[0] if str(error) else ""
    return text if isinstance(error, MintorqueError) else f"{type(error).__name__}: {text}"


def _run_batch(group: list[Experiment], joints: int) -> list[dict[str, Any]]:
    """Metrics of rollouts of one planar arm, run together by the compiled batch on one thread."""
    from mintorque.fast import run_batch

    s = [e.scheme for e in group]
    cols = run_batch(
        group[0].robot,  # type: ignore[arg-type]
        np.stack([e.q0 for e in group]),
        np.asarray([e.task.direction for e in group]),
        np.asarray([e.task.length for e in group]),
        np.asarray([e.task.profile.accel for e in group]),
        method=[x.method for x in s],
        damping=np.asarray([x.damping for x in s]),
        preview=np.asarray([x.preview for x in s]),
        weights=np.asarray([x.weights for x in s]),
        kp=np.asarray([x.kp for x in s]),
        kd=np.asarray([x.kd for x in s]),
        ts=np.asarray([x.ts for x in s]),
        hold=np.asarray([e.hold for e in group]),
        gravity_compensation=np.asarray([x.gravity_compensation for x in s]),
        threads=1,
    )
    names = [name for name in metric_columns(joints) if name in cols]
    return [{name: cols[name][i].item() for name in names} for i in range(len(group))]


def _run_one(e: Experiment) -> dict[str, Any]:
    from mintorque.runner import compiled_simulator

    run = compiled_simulator(e)
    row = run.results()
    out = {name: row[name] for name in metric_columns(run.robot.n) if name in row}
    out["samples"] = run.samples
    return out


#: a sweep of at least this many rollouts is announced with an estimate of its time
LARGE_SWEEP = 100_000
#: rough cost of one control step [s]: compiled batches of planar arms, and every other rollout
#: (URDF arms, MuJoCo, torque bounds), from `mintorque bench` on a 2-core machine
STEP_SECONDS = {"compiled": 1.5e-6, "other": 4e-4}


def estimate(sweep: Sweep, workers: int | None) -> str:
    """One line: the sweep's rollouts and chunks, and a rough time from its first rollout
    (on `workers` processes; None: a cluster, whose size is not known here)."""
    line = f"{sweep.size:,} rollouts in {sweep.chunks:,} chunks"
    if workers is None:
        return line
    try:
        e = build(parse_config(sweep.config(sweep.rows(0, 1)[0])))
    except MintorqueError:
        return line
    steps = sample_count(e.task, e.scheme.ts, e.hold)
    cost = STEP_SECONDS["compiled" if _batchable(e) else "other"]
    seconds = sweep.size * steps * cost / max(workers, 1)
    return f"{line}, about {_duration(seconds)} on {workers} workers ({steps:,} steps each)"


def _duration(seconds: float) -> str:
    for unit, size in (("days", 86400.0), ("hours", 3600.0), ("minutes", 60.0)):
        if seconds >= 2 * size:
            return f"{seconds / size:,.0f} {unit}"
    return f"{seconds:.0f} s"


def evaluate_chunk(sweep: Sweep, index: int) -> ChunkResult:
    """Run the rollouts of chunk `index`; every rollout gives a row, failed or not."""
    import pyarrow as pa

    started = time.perf_counter()
    runs = sweep.chunk_runs(index)
    rows: list[dict[str, Any]] = []
    built: dict[int, Experiment] = {}
    for run, values in zip(runs, sweep.rows(runs.start, runs.stop), strict=True):
        rows.append({"run": run, **values, "status": "failed", "error": None})
        try:
            built[len(rows) - 1] = build(parse_config(sweep.config(values)), name=f"run{run}")
        except Exception as error:  # a rollout that cannot be built is a row saying why
            rows[-1]["error"] = _failure(error)
    groups: dict[tuple[tuple[float, ...], ...], list[int]] = {}
    singles = []
    for i, e in built.items():
        if _batchable(e) and _in_batch_reach(e):
            groups.setdefault(_robot_key(e), []).append(i)
        else:
            singles.append(i)
    for members in groups.values():
        try:
            metrics = _run_batch([built[i] for i in members], sweep.joints)
        except MintorqueError:  # one rollout the batch refuses: run them one by one instead
            singles.extend(members)
            continue
        for i, m in zip(members, metrics, strict=True):
            rows[i].update(m)
    for i in sorted(singles):
        try:
            rows[i].update(_run_one(built[i]))
        except Exception as error:  # a rollout that raises is a row saying so
            rows[i]["error"] = _failure(error)
    for row in rows:
        if row["error"] is None:
            row["status"] = "diverged" if row["diverged"] else "ok"
    table = pa.Table.from_pylist(rows, schema=schema(sweep))
    return ChunkResult(index, table, os.getpid(), time.perf_counter() - started)


# ---------------------------------------------------------------------------- the results folder


def _document(sweep: Sweep) -> dict[str, Any]:
    return {
        "mintorque_sweep": sweep.digest,
        "name": sweep.name,
        "rollouts": sweep.size,
        "chunks": sweep.chunks,
        "joints": sweep.joints,
        "sweep": sweep.document(),
    }


def read_document(out: Path) -> dict[str, Any]:
    """The `_sweep.json` of a results folder; SweepError if it is not one."""
    path = Path(out) / SPEC_FILE
    try:
        doc = json.loads(path.read_text())
        if not isinstance(doc, dict) or "mintorque_sweep" not in doc:
            raise KeyError("mintorque_sweep")
    except FileNotFoundError:
        raise SweepError(f"{out}: not a sweep's results folder (no {SPEC_FILE})") from None
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise SweepError(f"{out}/{SPEC_FILE}: cannot be read: {error}") from None
    return doc


def done_chunks(out: Path) -> set[int]:
    """Indices of the chunks whose files are on disk (each written whole, then renamed)."""
    done = set()
    for path in Path(out).glob(CHUNK_GLOB):
        match = CHUNK_NAME.fullmatch(path.name)
        if match and chunk_name(index := int(match.group(1))) == path.name:
            done.add(index)
    return done


def check_folder(out: Path, sweep: Sweep) -> set[int]:
    """The chunks already done in `out` (none if it does not exist); SweepError if it holds another sweep."""
    out = Path(out)
    if not out.exists():
        return set()
    if not out.is_dir():
        raise SweepError(f"{out}: exists and is not a folder")
    if not (out / SPEC_FILE).exists():
        if any(out.iterdir()):
            raise SweepError(f"{out}: exists and is not a sweep's results folder; choose another --out")
        return set()
    doc = read_document(out)
    if doc["mintorque_sweep"] != sweep.digest:
        raise SweepError(
            f"{out}: holds another sweep ({doc.get('name')}, {doc['mintorque_sweep'][:12]}), not this one "
            f"({sweep.digest[:12]}); choose another --out or remove it"
        )
    return done_chunks(out)


def _write_atomic(path: Path, write: Callable[[Path], None]) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def init_folder(out: Path, sweep: Sweep) -> None:
    """Create `out` with the sweep's document, and drop temporary files an interrupted run left."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.glob(".*.tmp-*"):
        stale.unlink(missing_ok=True)
    if not (out / SPEC_FILE).exists():
        text = json.dumps(_document(sweep), indent=1)

        def write(path: Path) -> None:
            path.write_text(text)

        _write_atomic(out / SPEC_FILE, write)


def write_chunk(out: Path, result: ChunkResult) -> Path:
    """Write a chunk's rows as out/chunk-NNNNNN.parquet: a temporary name, then a rename."""
    import pyarrow.parquet as pq

    path = Path(out) / chunk_name(result.index)
    _write_atomic(path, lambda p: pq.write_table(result.table, p))
    return path


def read_results(out: Path, columns: list[str] | None = None) -> pa.Table:
    """The rows on disk in a results folder, sorted by run."""
    import pyarrow.parquet as pq

    files = sorted(Path(out).glob(CHUNK_GLOB))
    if not files:
        raise SweepError(f"{out}: no results yet; run the sweep first")
    tables = [pq.read_table(f, columns=columns) for f in files]
    import pyarrow as pa

    table = pa.concat_tables(tables)
    return table.sort_by("run") if "run" in table.column_names else table


# ---------------------------------------------------------------------------- where chunks run


def _start_worker(parent: int) -> None:
    """Local workers leave Ctrl-C to the parent, which stops them, and exit when it is gone (killed)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    # terminate the workers: shutdown() alone would wait for the chunks they are running
    for process in list(getattr(pool, "_processes", {}).values()):
        process.terminate()
    pool.shutdown(wait=True, cancel_futures=True)


def _local_results(sweep: Sweep, pending: Iterator[int], workers: int) -> Generator[ChunkResult]:
    """Chunks computed by a pool of `workers` processes, as they finish; a broken pool is restarted."""
    import multiprocessing

    context = multiprocessing.get_context("spawn")

    def start() -> ProcessPoolExecutor:
        return ProcessPoolExecutor(
            workers, mp_context=context, initializer=_start_worker, initargs=(os.getpid(),)
        )

    pool = start()
    running: dict[Future[ChunkResult], int] = {}
    breaks: Counter[int] = Counter()
    try:
        while True:
            while len(running) < IN_FLIGHT * workers and (index := next(pending, None)) is not None:
                running[pool.submit(evaluate_chunk, sweep, index)] = index
            if not running:
                return
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            if not any(isinstance(f.exception(), BrokenProcessPool) for f in done):
                for future in done:
                    del running[future]
                    yield future.result()
                continue
            # a worker died: the pool is broken and every chunk in flight without a result is lost
            wait(running)
            lost = []
            for future, index in running.items():
                if future.exception() is None:
                    yield future.result()
                elif isinstance(future.exception(), BrokenProcessPool):
                    lost.append(index)
                else:
                    future.result()
            running.clear()
            for index in lost:
                breaks[index] += 1
                if breaks[index] >= MAX_POOL_BREAKS:
                    runs = sweep.chunk_runs(index)
                    raise SweepError(
                        f"chunk {index} (runs {runs.start}–{runs.stop - 1}): a worker process died "
                        f"{MAX_POOL_BREAKS} times while it was running"
                    )
            _stop_pool(pool)
            pool = start()
            pending = chain(lost, pending)
    finally:
        _stop_pool(pool)


def connect(address: str, timeout: float | None = None) -> Client:
    """A client of the Dask scheduler at `address` that has at least one worker; SweepError if not."""
    from distributed import Client

    timeout = CONNECT_TIMEOUT if timeout is None else timeout
    if not ADDRESS.match(address):
        raise SweepError(f"--cluster {address}: not a scheduler address like tcp://HOST:PORT")
    try:
        client = Client(address, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as error:
        text = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise SweepError(f"cannot reach the Dask scheduler at {address}: {text}") from None
    try:
        client.wait_for_workers(1, timeout=timeout)
    except (OSError, TimeoutError):
        client.close()
        raise SweepError(f"the Dask scheduler at {address} has no workers (waited {timeout:g} s)") from None
    return client


def _dask_results(sweep: Sweep, pending: Iterator[int], client: Client) -> Generator[ChunkResult]:
    """Chunks computed on a Dask cluster, as they finish; the scheduler reruns a dead worker's tasks."""
    from distributed import KilledWorker, as_completed

    slots = IN_FLIGHT * max(1, sum(client.nthreads().values()))
    prefix = f"mintorque-sweep-{sweep.digest[:16]}"

    def submit(index: int) -> Any:
        return client.submit(evaluate_chunk, sweep, index, key=f"{prefix}-{index}", pure=False)

    first = [submit(i) for _, i in zip(range(slots), pending, strict=False)]
    futures = as_completed(first, loop=client.loop)
    live = set(first)
    try:
        for future in futures:
            live.discard(future)
            try:
                result: ChunkResult = future.result()
            except KilledWorker as error:
                raise SweepError(f"{future.key}: {error}".splitlines()[0]) from None
            except ImportError as error:
                raise SweepError(
                    f"a Dask worker cannot run mintorque: {error} (install it on the workers)"
                ) from None
            future.release()
            index = next(pending, None)
            if index is not None:
                nxt = submit(index)
                live.add(nxt)
                futures.add(nxt)
            yield result
    finally:
        if live:
            client.cancel(list(live))


# ---------------------------------------------------------------------------- the sweep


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
    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[diverged]:,} diverged · {task.fields[failed]:,} failed"),
        RateColumn(),
        TimeElapsedColumn(),
        TextColumn("left"),
        TimeRemainingColumn(),
        console=console,
        transient=True,
    )


def _summary(
    out: Path, sweep: Sweep, computed: int, skipped: int, wall: float, compute: float
) -> SweepSummary:
    table = read_results(out, ["status", "error"])
    status = Counter(table.column("status").to_pylist())
    errors = [e for e in table.column("error").to_pylist() if e is not None]
    return SweepSummary(
        out, table.num_rows, computed, skipped, status["ok"], status["diverged"], status["failed"],
        wall, compute, Counter(errors).most_common(1)[0][0] if errors else None,
    )  # fmt: skip


def default_workers() -> int:
    """All the cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def run_sweep(
    sweep: Sweep,
    out: Path,
    *,
    workers: int | None = None,
    cluster: str | None = None,
    console: Console | None = None,
    on_chunk: Callable[[ChunkDone], None] | None = None,
) -> SweepSummary:
    """Run every rollout of `sweep` not yet in `out`, on `workers` local processes (default: all
    cores) or on the Dask scheduler at `cluster`, writing each chunk as it finishes.

    Checks the folder and reaches the scheduler before anything is written; raises SweepError
    (one line) when either fails. `on_chunk` is called after each chunk's file is written.
    """
    out = Path(out)
    done = check_folder(out, sweep)
    client = connect(cluster) if cluster is not None else None
    try:
        init_folder(out, sweep)
        skipped = sum(len(sweep.chunk_runs(i)) for i in done)
        pending = (i for i in range(sweep.chunks) if i not in done)
        where = f"on {cluster}" if client is not None else f"on {workers or default_workers()} processes"
        results = (
            _dask_results(sweep, pending, client)
            if client is not None
            else _local_results(sweep, pending, workers or default_workers())
        )
        started = time.perf_counter()
        computed, compute = 0, 0.0
        with (
            closing(results),
            _progress(console or Console(stderr=True)) as bar,
        ):
            task = bar.add_task(
                f"{sweep.name} {where}", total=sweep.size, completed=skipped, diverged=0, failed=0
            )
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
                        ChunkDone(
                            result.index, path, rows, status["diverged"], status["failed"], pid, seconds
                        )
                    )
        return _summary(out, sweep, computed, skipped, time.perf_counter() - started, compute)
    finally:
        if client is not None:
            client.close()
