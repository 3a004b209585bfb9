"""Where a sweep's chunks run: a Dask cluster, the user's (`connect`) or one of worker processes
on this machine (`local_cluster`), at most `IN_FLIGHT` chunks per worker thread in flight. Both
go through `_dask_results`: a worker that dies has its chunks rerun by the scheduler (on the local
cluster its nanny starts a new one), and a chunk that was running on more dead workers than
Dask's `distributed.scheduler.allowed-failures` stops the sweep."""

from __future__ import annotations

import asyncio
import logging
import os
import signal
import threading
from collections.abc import Generator, Iterator
from contextlib import ExitStack, contextmanager
from multiprocessing import resource_tracker
from typing import TYPE_CHECKING, Any

from mintorque.sweeps import local_worker
from mintorque.sweeps.chunks import ChunkResult, evaluate_chunk
from mintorque.sweeps.spec import Sweep
from mintorque.sweeps.store import SweepError

if TYPE_CHECKING:
    from distributed import Client, LocalCluster


CONNECT_TIMEOUT = 5.0
#: chunks in flight per worker thread: one, so that a chunk waits on the scheduler, not in a
#: worker's queue, where Dask would count the worker's death against it too
IN_FLIGHT = 1
#: how long a local worker is given to exit on its own when the cluster stops [s]
STOP_SECONDS = 0.2


@contextmanager
def _signals_held() -> Iterator[None]:
    """Ctrl-C and SIGTERM that come during the block take effect at its end: a cluster whose start
    or stop is cut short cannot be closed any more. (Signals are the main thread's only.)"""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []

    def hold(signum: int, frame: object) -> None:
        held.append(signum)

    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    for s, handler in previous.items():
        if handler is not signal.SIG_IGN:
            signal.signal(s, hold)
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if held:  # what the signal does now (KeyboardInterrupt, Terminated), before any error
            signal.raise_signal(held[0])


def _stop(cluster: LocalCluster) -> None:
    """Stop the workers of `cluster` (a chunk still running is given up after `STOP_SECONDS`:
    the sweep is over), then the cluster."""

    async def stop_workers() -> None:
        nannies = list(cluster.workers.values())
        await asyncio.gather(*(n.close(timeout=STOP_SECONDS) for n in nannies), return_exceptions=True)

    with _signals_held():
        try:
            cluster.sync(stop_workers)
        finally:
            cluster.close()


@contextmanager
def _sigint_blocked() -> Iterator[None]:
    """SIGINT blocked in this thread during the block: the threads started in it inherit the mask,
    and so do the processes they start (Dask's event loop thread starts the worker processes,
    then and when it restarts one), which never see the Ctrl-C the terminal sends to the whole
    process group, not even while they start."""
    if not hasattr(signal, "pthread_sigmask"):  # not on POSIX: the workers' preload does it
        yield
        return
    # started now: starting it later unblocks SIGINT in the thread that does (Dask's event loop)
    resource_tracker.ensure_running()
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


@contextmanager
def local_cluster(workers: int) -> Iterator[Client]:
    """A client of a Dask cluster of `workers` single-threaded processes on this machine, stopped
    when the block is left for whatever reason (done, an error, Ctrl-C, SIGTERM).

    Listens on 127.0.0.1 only, with no dashboard, no memory limit (as plain processes have) and
    no log lines. The workers leave Ctrl-C to this process (SIGINT blocked from their start, and
    ignored by `local_worker`) and exit when it dies (Dask's worker processes watch a pipe that
    their parent holds open).
    """
    from distributed import Client, LocalCluster

    with ExitStack() as stack:
        with _signals_held():
            with _sigint_blocked():
                cluster = LocalCluster(
                    n_workers=workers,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address=None,
                    # its HTTP server (health, metrics) on a free port, not 8787 with a warning if taken
                    scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                    silence_logs=logging.CRITICAL,
                    memory_limit=0,
                    preload=[local_worker.__name__],
                )
            stack.callback(_stop, cluster)
            client = stack.enter_context(Client(cluster, set_as_default=False))
        yield client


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
    """Chunks computed on a Dask cluster, as they finish; the scheduler reruns a dead worker's
    tasks, and SweepError names the chunk that was running on too many of them."""
    from distributed import KilledWorker, as_completed

    slots = IN_FLIGHT * max(1, sum(client.nthreads().values()))
    prefix = f"mintorque-sweep-{sweep.digest[:16]}"
    live: dict[Any, int] = {}

    def submit(index: int) -> Any:
        future = client.submit(evaluate_chunk, sweep, index, key=f"{prefix}-{index}", pure=False)
        live[future] = index
        return future

    futures = as_completed([submit(i) for _, i in zip(range(slots), pending, strict=False)], loop=client.loop)
    try:
        for future in futures:
            index = live.pop(future)
            try:
                result: ChunkResult = future.result()
            except KilledWorker as error:
                runs = sweep.chunk_runs(index)
                raise SweepError(
                    f"chunk {index} (runs {runs.start}–{runs.stop - 1}): a worker process died "
                    f"{error.allowed_failures + 1} times while it was running"
                ) from None
            except ImportError as error:
                raise SweepError(
                    f"a Dask worker cannot run mintorque: {error} (install it on the workers)"
                ) from None
            future.release()
            following = next(pending, None)
            if following is not None:
                futures.add(submit(following))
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
