"""`--cluster` at an address that is not a Dask scheduler: a server that says nothing, an HTTP
server, a protocol other than tcp:// and tls://, a port where nothing listens. Each is one line on
stderr and exit status 2 within seconds, with nothing written; a real scheduler, over TCP and TLS,
still connects."""

from __future__ import annotations

import contextlib
import http.server
import io
import logging
import os
import shutil
import socket
import struct
import subprocess
import sys
import threading
import time
import tracemalloc
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import dask
import distributed  # noqa: F401  (Dask's defaults for it, before any setting is changed)
import pytest

from mintorque.cli import run
from mintorque.sweeps import executors as sweep_executors
from mintorque.sweeps.store import SweepError

#: 2 × 2 short-path rollouts in 2 chunks
TINY = """
[task]
path = "short"
[sweep]
chunk = 2
[grid]
control.method = ["MTN", "MBP"]
robot.q0_deg.2 = { start = 20.0, stop = 160.0, num = 2 }
"""

HTTP_STATUS = b"HTTP/1.1 200 OK\r\nContent-Type: text/plain\r\nContent-Length: 2\r\n\r\nok"

#: what a test run of the command line in this process may take at most [s]: far longer than
#: its one-second connection time-out, far shorter than waiting for ever
IN_PROCESS_LIMIT = 20.0
#: the same for the real executable, with its default time-out of CONNECT_TIMEOUT seconds
SUBPROCESS_LIMIT = 60.0

NO_TLS = {
    "distributed.comm.tls.ca-file": None,
    "distributed.comm.tls.client.cert": None,
    "distributed.comm.tls.client.key": None,
    "distributed.comm.require-encryption": None,
}


@contextlib.contextmanager
def tcp_server(greeting: bytes | None) -> Iterator[int]:
    """A TCP server on 127.0.0.1 that sends `greeting` (if any) to each client as soon as it
    connects, then holds the connection open and reads nothing; yields its port."""
    listener = socket.create_server(("127.0.0.1", 0))
    listener.settimeout(0.1)
    held: list[socket.socket] = []
    stop = threading.Event()

    def serve() -> None:
        while not stop.is_set():
            try:
                conn, _ = listener.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            held.append(conn)
            if greeting:
                with contextlib.suppress(OSError):
                    conn.sendall(greeting)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield listener.getsockname()[1]
    finally:
        stop.set()
        thread.join(5)
        listener.close()
        for conn in held:
            conn.close()


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: Any) -> None:
        pass


@contextlib.contextmanager
def http_server() -> Iterator[int]:
    """Python's own HTTP server (what `python -m http.server` runs) on 127.0.0.1; yields its port."""
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _QuietHandler)
    thread = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.1}, daemon=True)
    thread.start()
    try:
        yield server.server_address[1]
    finally:
        server.shutdown()
        server.server_close()
        thread.join(5)


def free_port() -> int:
    """A port on 127.0.0.1 where nothing listens (one that was just free)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def within(seconds: float, call: Callable[[], Any]) -> Any:
    """What `call()` returns or raises, in a thread of its own; fails the test if it takes longer
    than `seconds`, instead of waiting for it."""
    outcome: list[Any] = []

    def target() -> None:
        try:
            outcome.append(("value", call()))
        except BaseException as error:
            outcome.append(("error", error))

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(seconds)
    assert outcome, f"still running after {seconds:g} s"
    kind, value = outcome[0]
    if kind == "error":
        raise value
    return value


def cli(args: list[str]) -> tuple[int, str]:
    """Run the command line in this process, within `IN_PROCESS_LIMIT`; its status and stderr."""
    err = io.StringIO()

    def call() -> int:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            return run(args)

    status = within(IN_PROCESS_LIMIT, call)
    return status, err.getvalue()


def sweep_args(tmp_path: Path, address: str) -> tuple[list[str], Path]:
    file = tmp_path / "sweep.toml"
    file.write_text(TINY)
    out = tmp_path / "out"
    return ["sweep", str(file), "--out", str(out), "--cluster", address], out


def assert_one_line(err: str, address: str, *expected: str) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("mintorque: error: ") and address in lines[0], err
    for text in expected:
        assert text in lines[0], err


@pytest.fixture
def quick(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """A one-second connection time-out, and no TLS settings from the environment."""
    monkeypatch.setattr(sweep_executors, "CONNECT_TIMEOUT", 1.0)
    with dask.config.set(NO_TLS):
        yield


# ---------------------------------------------------------------------------- the command line, in process


@pytest.mark.usefixtures("quick")
def test_a_server_that_says_nothing_is_one_line_within_the_timeout(tmp_path: Path) -> None:
    with tcp_server(None) as port:
        address = f"tcp://127.0.0.1:{port}"
        args, out = sweep_args(tmp_path, address)
        started = time.monotonic()
        status, err = cli(args)
    assert status == 2, err
    assert time.monotonic() - started < 10
    assert_one_line(err, address, "not a Dask scheduler", "nothing")
    assert not out.exists()


@pytest.mark.usefixtures("quick")
def test_python_http_server_is_one_line(tmp_path: Path) -> None:
    with http_server() as port:
        address = f"tcp://127.0.0.1:{port}"
        args, out = sweep_args(tmp_path, address)
        status, err = cli(args)
    assert status == 2, err
    assert_one_line(err, address, "not a Dask scheduler")
    assert not out.exists()


@pytest.mark.usefixtures("quick")
def test_a_server_that_speaks_http_first_is_one_line(tmp_path: Path) -> None:
    with tcp_server(HTTP_STATUS) as port:
        address = f"tcp://127.0.0.1:{port}"
        args, out = sweep_args(tmp_path, address)
        status, err = cli(args)
    assert status == 2, err
    assert_one_line(err, address, "not a Dask scheduler", "HTTP")
    assert "MemoryError" not in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.usefixtures("quick")
@pytest.mark.parametrize("protocol", ["ucx", "ws", "wss"])
def test_a_protocol_other_than_tcp_and_tls_is_refused_in_one_line(protocol: str, tmp_path: Path) -> None:
    with tcp_server(None) as port:
        address = f"{protocol}://127.0.0.1:{port}"
        args, out = sweep_args(tmp_path, address)
        status, err = cli(args)
    assert status == 2, err
    assert_one_line(err, address, "only tcp:// and tls://")
    assert not out.exists()


@pytest.mark.usefixtures("quick")
def test_tls_without_dask_tls_settings_is_refused_in_one_line(tmp_path: Path) -> None:
    with tcp_server(HTTP_STATUS) as port:
        address = f"tls://127.0.0.1:{port}"
        args, out = sweep_args(tmp_path, address)
        status, err = cli(args)
    assert status == 2, err
    assert_one_line(err, address, "distributed.comm.tls")
    assert not out.exists()


def test_tcp_when_dask_requires_encryption_is_refused_in_one_line() -> None:
    settings = {**NO_TLS, "distributed.comm.require-encryption": True}
    with dask.config.set(settings), pytest.raises(SweepError, match="requires encryption") as error:
        within(IN_PROCESS_LIMIT, lambda: sweep_executors.connect("tcp://127.0.0.1:1", 0.5))
    assert "\n" not in str(error.value)


@pytest.mark.usefixtures("quick")
def test_a_port_where_nothing_listens_is_one_line_saying_so(tmp_path: Path) -> None:
    address = f"tcp://127.0.0.1:{free_port()}"
    args, out = sweep_args(tmp_path, address)
    started = time.monotonic()
    status, err = cli(args)
    assert status == 2, err
    assert time.monotonic() - started < 10
    assert_one_line(err, address, "cannot reach", "refused")
    assert not out.exists()


# ---------------------------------------------------------------------------- `connect`, peers that lie


@pytest.mark.parametrize(
    "greeting",
    [
        HTTP_STATUS,
        b"\xff" * 64,  # a length of 2**64 - 1 bytes
        struct.pack("Q", 1 << 40) + b"\0" * 8,  # a terabyte
        struct.pack("Q", 24) + struct.pack("QQ", 1, 8) + b"\xc1" * 8,  # the right size, not msgpack
        struct.pack("Q", 1000) + b"\0" * 10,  # cut short: the rest never comes
        b"HTT",  # less than a length, then nothing
    ],
    ids=["http", "huge-length", "terabyte", "not-msgpack", "cut-short", "three-bytes"],
)
def test_a_peer_that_is_not_a_scheduler_is_refused_without_allocating(greeting: bytes) -> None:
    with tcp_server(greeting) as port, pytest.MonkeyPatch.context() as patch:
        patch.setattr(sweep_executors, "CONNECT_TIMEOUT", 1.0)
        address = f"tcp://127.0.0.1:{port}"
        tracemalloc.start()
        try:
            started = time.monotonic()
            with dask.config.set(NO_TLS), pytest.raises(SweepError, match="not a Dask scheduler") as error:
                within(IN_PROCESS_LIMIT, lambda: sweep_executors.connect(address, timeout=1.0))
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
    assert time.monotonic() - started < 10
    assert address in str(error.value) and "\n" not in str(error.value)
    assert peak < 8 * 2**20, f"{peak} bytes allocated"


def test_a_message_with_arrays_as_keys_reads_as_dask_reads_it() -> None:
    """A scheduler's identity holds, after some work, maps whose keys are arrays (tuples)."""
    from mintorque.sweeps.executors import _decode, _encode

    message = {"type": "Scheduler", "workers": {"tcp://w:1": {"metrics": {("compute", "sum"): 1.0}}}}
    body = _encode(message)[struct.calcsize("Q") :]
    assert _decode(body) == message


# ---------------------------------------------------------------------------- real schedulers


class _Records(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)


@contextlib.contextmanager
def dask_logs() -> Iterator[_Records]:
    """What Dask logs in this process during the block: its comms' INFO lines, and every warning."""
    records = _Records()
    top, comm = logging.getLogger("distributed"), logging.getLogger("distributed.comm.tcp")
    level = comm.level
    top.addHandler(records)
    comm.setLevel(logging.DEBUG)
    try:
        yield records
    finally:
        top.removeHandler(records)
        comm.setLevel(level)


def test_a_real_scheduler_still_connects_and_is_left_without_a_complaint() -> None:
    from distributed import LocalCluster

    with (
        LocalCluster(
            n_workers=1,
            threads_per_worker=1,
            processes=False,
            protocol="tcp://",
            host="127.0.0.1",
            dashboard_address=None,
            silence_logs=False,
        ) as local,
        dask_logs() as logs,
    ):
        client = within(IN_PROCESS_LIMIT, lambda: sweep_executors.connect(local.scheduler_address, 5.0))
        try:
            assert len(client.nthreads()) == 1
            assert client.submit(sum, [1, 2, 3]).result(timeout=10) == 6
        finally:
            client.close()
    complaints = [
        r.getMessage() for r in logs.records if r.levelno >= logging.WARNING or "handshake" in r.getMessage()
    ]
    assert not complaints


def test_a_worker_address_is_one_line_naming_a_worker() -> None:
    from distributed import LocalCluster

    with LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=False,
        protocol="tcp://",
        host="127.0.0.1",
        dashboard_address=None,
    ) as local:
        (worker,) = local.scheduler.workers
        with dask.config.set(NO_TLS), pytest.raises(SweepError, match="it says it is a Dask Worker") as error:
            within(IN_PROCESS_LIMIT, lambda: sweep_executors.connect(worker, 2.0))
    assert worker in str(error.value) and "\n" not in str(error.value)


def _certificate(folder: Path) -> tuple[Path, Path]:
    """A self-signed certificate for 127.0.0.1 and a file with it and its key."""
    cert, key = folder / "cert.pem", folder / "key.pem"
    command = ["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "1"]
    command += ["-subj", "/CN=127.0.0.1", "-keyout", str(key), "-out", str(cert)]
    subprocess.run(
        command,
        check=True,
        capture_output=True,
        timeout=60,
    )
    both = folder / "both.pem"
    both.write_text(key.read_text() + cert.read_text())
    return cert, both


@pytest.mark.skipif(shutil.which("openssl") is None, reason="needs openssl to make a certificate")
def test_a_real_tls_scheduler_connects_with_dask_tls_settings(tmp_path: Path) -> None:
    from distributed import LocalCluster, Security

    cert, both = _certificate(tmp_path)
    security = Security(
        tls_ca_file=str(cert),
        tls_scheduler_cert=str(both),
        tls_worker_cert=str(both),
        tls_client_cert=str(both),
        require_encryption=True,
    )
    settings = {"distributed.comm.tls.ca-file": str(cert), "distributed.comm.tls.client.cert": str(both)}
    with LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=False,
        protocol="tls://",
        host="127.0.0.1",
        dashboard_address=None,
        security=security,
    ) as local:
        address = local.scheduler_address
        assert address.startswith("tls://")
        with dask.config.set(settings):
            client = within(IN_PROCESS_LIMIT, lambda: sweep_executors.connect(address, 5.0))
            try:
                assert client.submit(sum, [1, 2]).result(timeout=10) == 3
            finally:
                client.close()
        # the same address without the settings, and over plain TCP: one line each
        with dask.config.set(NO_TLS):
            with pytest.raises(SweepError, match=r"distributed\.comm\.tls"):
                sweep_executors.connect(address, 1.0)
            with pytest.raises(SweepError, match="not a Dask scheduler"):
                within(IN_PROCESS_LIMIT, lambda: sweep_executors.connect("tcp" + address[3:], 1.0))


@pytest.mark.skipif(shutil.which("openssl") is None, reason="needs openssl to make a certificate")
def test_tls_at_a_server_that_is_not_a_scheduler_is_one_line(tmp_path: Path) -> None:
    cert, both = _certificate(tmp_path)
    settings = {"distributed.comm.tls.ca-file": str(cert), "distributed.comm.tls.client.cert": str(both)}
    for greeting in (None, HTTP_STATUS):
        with tcp_server(greeting) as port, dask.config.set(settings):
            address = f"tls://127.0.0.1:{port}"
            with pytest.raises(SweepError, match="TLS handshake failed") as error:
                within(IN_PROCESS_LIMIT, lambda: sweep_executors.connect(address, 1.0))  # noqa: B023
        assert address in str(error.value) and "\n" not in str(error.value)


# ---------------------------------------------------------------------------- the real executable


def mintorque(args: list[str]) -> tuple[subprocess.CompletedProcess[str], float]:
    """The installed command line with `args` (and no Dask settings from the environment), killed
    after `SUBPROCESS_LIMIT`; and the time it took."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("DASK_")}
    started = time.monotonic()
    done = subprocess.run(
        [str(Path(sys.executable).parent / "mintorque"), *args],
        capture_output=True,
        text=True,
        timeout=SUBPROCESS_LIMIT,
        check=False,
        env=env,
    )
    return done, time.monotonic() - started


@pytest.mark.slow  # the real executable and its default five-second time-out
@pytest.mark.parametrize("server", ["silent", "http-status", "http.server"])
def test_the_executable_at_a_server_that_is_not_a_scheduler(server: str, tmp_path: Path) -> None:
    context = (
        http_server()
        if server == "http.server"
        else tcp_server(HTTP_STATUS if server == "http-status" else None)
    )
    with context as port:
        address = f"tcp://127.0.0.1:{port}"
        args, out = sweep_args(tmp_path, address)
        done, seconds = mintorque(args)
    assert done.returncode == 2, done.stderr
    assert seconds < sweep_executors.CONNECT_TIMEOUT + 25
    assert_one_line(done.stderr, address, "not a Dask scheduler")
    assert not out.exists()


@pytest.mark.slow  # the real executable
@pytest.mark.parametrize("protocol", ["tls", "ucx"])
def test_the_executable_refuses_tls_without_settings_and_ucx(protocol: str, tmp_path: Path) -> None:
    with tcp_server(HTTP_STATUS) as port:
        address = f"{protocol}://127.0.0.1:{port}"
        args, out = sweep_args(tmp_path, address)
        done, _ = mintorque(args)
    assert done.returncode == 2, done.stderr
    assert_one_line(done.stderr, address)
    assert "Traceback" not in done.stderr
    assert not out.exists()
