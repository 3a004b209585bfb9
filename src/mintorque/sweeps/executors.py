"""Where a sweep's chunks run: a Dask cluster, the user's (`connect`) or one of worker processes
on this machine (`local_cluster`), at most `IN_FLIGHT` chunks per worker thread in flight. Both
go through `_dask_results`: a worker that dies has its chunks rerun by the scheduler (on the local
cluster its nanny starts a new one), and a chunk that was running on more dead workers than
Dask's `distributed.scheduler.allowed-failures` stops the sweep."""

from __future__ import annotations

import asyncio
import logging
import os
import pickle
import signal
import socket
import ssl
import struct
import sys
import threading
import time
from collections.abc import Generator, Iterator
from contextlib import ExitStack, contextmanager, suppress
from multiprocessing import resource_tracker
from typing import TYPE_CHECKING, Any

from mintorque.sweeps import local_worker
from mintorque.sweeps.chunks import ChunkResult, evaluate_chunk
from mintorque.sweeps.spec import Sweep
from mintorque.sweeps.store import SweepError

if TYPE_CHECKING:
    from distributed import Client, LocalCluster, Security


#: how long reaching a scheduler, its handshake and its first worker may each take [s]
CONNECT_TIMEOUT = 5.0
#: the network protocols of a `--cluster` address
PROTOCOLS = ("tcp", "tls")
#: the most bytes a scheduler's handshake, its first message on a connection, may take (it takes
#: about 60); a peer that announces more is not a scheduler
MAX_HANDSHAKE = 64 * 1024
#: the most bytes a scheduler's description of itself may take (a few hundred for each worker)
MAX_IDENTITY = 64 * 2**20
#: the wait before a refused connection is tried again [s]
PROBE_RETRY = 0.1
#: Dask's size of a message and of a frame: an unsigned 8-byte integer
_FRAME_SIZE = "Q"
_SPEAKS_FIRST = "a scheduler sends one at once, an HTTP server (such as Dask's dashboard) waits for a request"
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


def _security(address: str) -> tuple[Security, dict[str, Any]]:
    """The Dask security settings a client of `address` uses (Dask's configuration, or its
    `distributed.client.security-loader`), and the connection arguments they give a client."""
    from distributed import Security
    from distributed import client as dask_client

    try:
        loader = getattr(dask_client, "_maybe_call_security_loader", None)
        security = loader(address) if loader is not None else None
        if not isinstance(security, Security):
            security = Security()
        return security, security.get_connection_args("client")
    except (ImportError, OSError, TypeError, ValueError) as error:
        raise SweepError(f"--cluster {address}: Dask's security settings cannot be used: {error}") from None


def _resolve(address: str, host: str, port: int, deadline: float) -> list[tuple[Any, ...]]:
    """The socket addresses of `host`, looked up in a thread of its own: a name server that does
    not answer is given up at `deadline` like any other part of the connection."""
    found: list[Any] = []

    def lookup() -> None:
        try:
            found.append(socket.getaddrinfo(host, port, type=socket.SOCK_STREAM))
        except (OSError, UnicodeError) as error:
            found.append(error)

    thread = threading.Thread(target=lookup, name="mintorque-resolve", daemon=True)
    thread.start()
    thread.join(max(0.0, deadline - time.monotonic()))
    if not found:
        raise SweepError(f"cannot reach the Dask scheduler at {address}: cannot look up {host} in time")
    if isinstance(found[0], BaseException) or not found[0]:
        raise SweepError(f"cannot reach the Dask scheduler at {address}: cannot look up {host}: {found[0]}")
    return list(found[0])


def _open(address: str, host: str, port: int, timeout: float, deadline: float) -> socket.socket:
    """A TCP connection to `host`:`port`, tried again (as Dask does) until `deadline` while it is
    refused: a scheduler that is starting listens a moment later."""
    infos = _resolve(address, host, port, deadline)
    last: OSError | None = None
    while True:
        for family, kind, proto, _, sockaddr in infos:
            left = deadline - time.monotonic()
            if left <= 0:
                break
            sock = socket.socket(family, kind, proto)
            sock.settimeout(left)
            try:
                sock.connect(sockaddr)
            except OSError as error:
                sock.close()
                last = error
                continue
            return sock
        left = deadline - time.monotonic()
        if left <= 0:
            reason = (last.strerror or str(last)) if last is not None else "timed out"
            raise SweepError(
                f"cannot reach the Dask scheduler at {address}: {reason} (tried for {timeout:g} s)"
            )
        time.sleep(min(PROBE_RETRY, left))


def _receive(sock: socket.socket, size: int, deadline: float) -> bytes:
    """The next `size` bytes the peer sends; fewer if it closes or breaks the connection or
    `deadline` passes first."""
    data = bytearray()
    while len(data) < size:
        left = deadline - time.monotonic()
        if left <= 0:
            break
        sock.settimeout(left)
        try:
            part = sock.recv(min(size - len(data), MAX_HANDSHAKE))
        except OSError:  # a time-out too
            break
        if not part:
            break
        data += part
    return bytes(data)


def _decode(body: bytes) -> dict[Any, Any] | None:
    """The message in the frames of `body` (Dask's framing: the number of frames, their sizes,
    then the frames, the first one the message in msgpack) if it is a map, as Dask's are."""
    import msgpack

    word = struct.calcsize(_FRAME_SIZE)
    if len(body) < 2 * word:
        return None
    (frames,) = struct.unpack_from(_FRAME_SIZE, body)
    if not 1 <= frames <= len(body) // word - 1:
        return None
    sizes = struct.unpack_from(f"{frames}{_FRAME_SIZE}", body, word)
    start = word * (1 + frames)
    if start + sizes[0] > len(body):
        return None
    try:  # as Dask reads it: arrays as tuples, which may be keys
        message = msgpack.unpackb(
            body[start : start + sizes[0]], raw=False, strict_map_key=False, use_list=False
        )
    except (ValueError, TypeError, OverflowError, msgpack.UnpackException):
        return None
    return message if isinstance(message, dict) else None


def _encode(message: dict[str, Any]) -> bytes:
    """`message` in Dask's framing: its size, the number of frames and their sizes, the frames."""
    from distributed.protocol import dumps
    from distributed.protocol.utils import pack_frames_prelude

    frames = [bytes(f) for f in dumps(message)]
    prelude = pack_frames_prelude(frames)
    size = len(prelude) + sum(len(f) for f in frames)
    return struct.pack(_FRAME_SIZE, size) + prelude + b"".join(frames)


def _read(
    sock: socket.socket, address: str, deadline: float, seconds: float, limit: int, expected: str
) -> dict[Any, Any]:
    """The next message of Dask's protocol that the peer sends, at most `limit` bytes; SweepError
    if it sends something else, or not all of it before `deadline`, `seconds` after the connection
    was opened (`expected`: the message that is due)."""
    not_dask = f"--cluster {address}: not a Dask scheduler"
    word = struct.calcsize(_FRAME_SIZE)
    head = _receive(sock, word, deadline)
    if head.startswith(b"HTTP/"):
        raise SweepError(f"{not_dask}: it answers like an HTTP server")
    if len(head) < word:
        what = f"it sent only {len(head)} bytes" if head else "it sent nothing"
        if time.monotonic() < deadline:
            raise SweepError(f"{not_dask}: {what} and closed the connection")
        hint = f"; {_SPEAKS_FIRST}" if expected == "handshake" else ""
        raise SweepError(f"{not_dask}: no {expected} in {seconds:g} s ({what}){hint}")
    (size,) = struct.unpack(_FRAME_SIZE, head)
    if not 2 * word <= size <= limit:
        raise SweepError(f"{not_dask}: what it sends is not Dask's protocol")
    body = _receive(sock, size, deadline)
    if len(body) < size:
        raise SweepError(f"{not_dask}: its {expected} was cut short")
    message = _decode(body)
    if message is None:
        raise SweepError(f"{not_dask}: what it sends is not Dask's protocol")
    return message


def _probe(address: str, timeout: float, context: ssl.SSLContext | None) -> None:
    """SweepError unless the server at `address` is a Dask scheduler: it opens the conversation
    with Dask's handshake (a scheduler sends it as soon as a connection is accepted) and calls
    itself a scheduler when asked, all within `timeout`.

    Dask's client waits for that handshake without a time limit, and reads its first 8 bytes as
    the size of a buffer it allocates at once: from an HTTP server, which waits for a request, it
    would wait for ever, and from one that sends a status line first it would ask for exabytes.
    Here every read ends at the deadline, and a message may take at most `MAX_HANDSHAKE` bytes
    (`MAX_IDENTITY` for the scheduler's description), held only as they arrive."""
    from distributed.comm.addressing import parse_address, parse_host_port

    deadline = time.monotonic() + timeout
    host, port = parse_host_port(parse_address(address)[1])
    sock = _open(address, host, int(port), timeout, deadline)
    not_dask = f"--cluster {address}: not a Dask scheduler"
    try:
        if context is not None:
            sock = context.wrap_socket(sock, server_hostname=host, do_handshake_on_connect=False)
            sock.settimeout(max(0.001, deadline - time.monotonic()))
            try:
                sock.do_handshake()
            except (OSError, ValueError) as error:
                reason = "timed out" if isinstance(error, TimeoutError) else str(error)
                raise SweepError(f"--cluster {address}: TLS handshake failed: {reason}") from None
        _read(sock, address, deadline, timeout, MAX_HANDSHAKE, "handshake")
        handshake = {
            "compression": None,
            "python": tuple(sys.version_info)[:3],
            "pickle-protocol": pickle.HIGHEST_PROTOCOL,
        }
        try:
            sock.settimeout(max(0.001, deadline - time.monotonic()))
            sock.sendall(_encode(handshake) + _encode({"op": "identity", "reply": True}))
        except OSError:
            raise SweepError(f"{not_dask}: it closed the connection after its handshake") from None
        identity = _read(sock, address, deadline, timeout, MAX_IDENTITY, "answer to Dask's identity call")
        kind = identity.get("type")
        if not isinstance(kind, str) or "Scheduler" not in kind:
            named = isinstance(kind, str) and kind.isidentifier() and len(kind) <= 40
            what = f"a Dask {kind}" if named else "no scheduler"
            raise SweepError(f"{not_dask}: it says it is {what}")
        with suppress(OSError):  # the connection ends as Dask's own do
            sock.sendall(_encode({"op": "close", "reply": False}))
    finally:
        sock.close()


def connect(address: str, timeout: float | None = None) -> Client:
    """A client of the Dask scheduler at `address` that has at least one worker; SweepError if not.

    Only tcp:// and tls:// addresses (TLS with Dask's configuration, `distributed.comm.tls.*`),
    and only a server that sends Dask's handshake and says it is a scheduler, are handed to Dask's
    client: see `_probe`."""
    from distributed import Client
    from distributed.comm.addressing import parse_address

    timeout = CONNECT_TIMEOUT if timeout is None else timeout
    if not _is_address(address):
        raise SweepError(f"--cluster {address}: not a scheduler address like tcp://HOST:PORT")
    protocol = parse_address(address)[0]
    if protocol not in PROTOCOLS:
        raise SweepError(f"--cluster {address}: only tcp:// and tls:// scheduler addresses are supported")
    security, args = _security(address)
    context = args.get("ssl_context")
    if protocol == "tls" and not isinstance(context, ssl.SSLContext):
        raise SweepError(
            f"--cluster {address}: tls:// needs Dask's TLS settings distributed.comm.tls.ca-file and "
            f"distributed.comm.tls.client.cert (and .key if the key is in a file of its own)"
        )
    if protocol == "tcp" and args.get("require_encryption"):
        raise SweepError(
            f"--cluster {address}: Dask's configuration requires encryption "
            f"(distributed.comm.require-encryption): use a tls:// address"
        )
    _probe(address, timeout, context if protocol == "tls" else None)
    try:
        client = Client(address, timeout=timeout, set_as_default=False, security=security)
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
