"""Where a sweep's chunks run: a local process pool (restarted when a worker dies) or a Dask
cluster (which reruns a dead worker's tasks), with at most `IN_FLIGHT` chunks per worker."""

from __future__ import annotations

import os
import signal
import threading
import time
from collections import Counter
from collections.abc import Generator, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from itertools import chain
from typing import TYPE_CHECKING, Any

from mintorque.sweeps.chunks import ChunkResult, evaluate_chunk
from mintorque.sweeps.spec import Sweep
from mintorque.sweeps.store import SweepError

if TYPE_CHECKING:
    from distributed import Client


CONNECT_TIMEOUT = 5.0
#: chunks in flight per worker
IN_FLIGHT = 2
#: a chunk in flight when this many local pools broke stops the sweep
MAX_POOL_BREAKS = 3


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


def _is_address(address: str) -> bool:
    """Whether Dask reads `address` as PROTOCOL://HOST:PORT of a network protocol it has."""
    from distributed.comm.addressing import parse_address, parse_host_port
    from distributed.comm.registry import backends

    try:
        protocol, location = parse_address(address)
        host, port = parse_host_port(location)
    except ValueError:
        return False
    return protocol in backends and protocol != "inproc" and bool(host) and 0 < int(port) < 65536


def connect(address: str, timeout: float | None = None) -> Client:
    """A client of the Dask scheduler at `address` that has at least one worker; SweepError if not."""
    from distributed import Client

    timeout = CONNECT_TIMEOUT if timeout is None else timeout
    if not _is_address(address):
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


def default_workers() -> int:
    """All the cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1
