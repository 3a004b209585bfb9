"""The console script `mintorque`: Ctrl-C at any moment, even while the program loads, is one
line and exit status 130."""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import os
import select
import signal
import sys
import threading
from typing import NoReturn

from mintorque.exceptions import INTERRUPTED, SIGNALLED, TERMINATED, Terminated


def _signal(signum: int, frame: object) -> None:
    """The first SIGINT raises KeyboardInterrupt, the first SIGTERM Terminated; a signal of a
    kind already raised is absorbed: the program is unwinding, and a Ctrl-C sent to a whole
    process group can reach this process again while it reports the first or shuts its workers
    down. A SIGTERM after a Ctrl-C still ends a clean-up that hangs."""
    if signum in SIGNALLED:
        return
    SIGNALLED.add(signum)
    raise KeyboardInterrupt if signum == signal.SIGINT else Terminated


def _ignore_signals() -> None:
    """SIGINT and SIGTERM ignored from now on."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


def entry() -> NoReturn:
    """The console script: the command's exit status (`status`), then out of the process (`leave`)."""
    leave(status())


def status() -> int:
    """Run the command line (`mintorque.cli.run`) and return its exit status, signals included;
    SIGINT and SIGTERM are ignored from its end on."""
    SIGNALLED.clear()
    signal.signal(signal.SIGINT, _signal)
    signal.signal(signal.SIGTERM, _signal)
    code = 130
    try:
        try:
            from mintorque.cli import run

            code = run()
        except KeyboardInterrupt:
            code = 130
            sys.stderr.write(INTERRUPTED)
        except Terminated:
            code = 143
            sys.stderr.write(TERMINATED)
    except (KeyboardInterrupt, Terminated):
        # raised by other code than the handler (which raises once) while the first was reported:
        # the status already says what happened, and nothing more is written
        pass
    # the work is over (done or given up): a signal while the process ends changes nothing
    _ignore_signals()
    return code


def leave(code: int) -> NoReturn:
    """End the process with status `code` once the command has written everything: the exit
    handlers run and the standard streams are flushed (C's too), as at any exit, but the
    interpreter's teardown, which frees every module and Numba's compiled code one object at a time
    (about half a second after a run), is skipped. Where a thread besides this one still runs, or a
    profiler or tracer watches (cProfile, a debugger, a coverage tool: they write their results
    after the script returns), the ordinary exit is taken instead."""
    code = _flushed(code)
    if threading.active_count() > 1 or _watched():
        sys.exit(code)
    atexit._run_exitfuncs()
    code = _flushed(code)  # what the exit handlers wrote
    with contextlib.suppress(OSError, AttributeError):  # no C library to name (not POSIX)
        ctypes.CDLL(None).fflush(None)  # the C library's buffers: what extensions wrote through stdio
    os._exit(code)


def _flushed(code: int) -> int:
    """Flush standard output and error; the exit status then: `code`, or 1 where a stream failed
    (a reader of the output that has gone: `reader_gone`)."""
    for stream in (sys.stdout, sys.stderr):
        if stream is None:  # started with the stream closed (`mintorque methods >&-`)
            continue
        try:
            stream.flush()
        except BrokenPipeError:
            code = code or (reader_gone() if stream is sys.stdout else 1)
        except (OSError, ValueError):  # a failing or closed stream: nothing more can be said on it
            code = code or 1
    return code


def stdout_gone() -> bool:
    """Whether the reader of standard output has gone (a pipe whose reading end is closed: the
    write end reports an error to `poll`)."""
    try:
        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLOUT)
        return any(events & select.POLLERR for _, events in poller.poll(0))
    except (AttributeError, OSError, ValueError):  # no stdout, no poll (not Linux): not known
        return False


def reader_gone() -> int:
    """The exit status once the reader of standard output has gone (`stdout_gone`: `mintorque
    methods` into a pipe its reader has closed): 1, with standard output pointed at the null
    device so that nothing more written to it fails, as Python's documentation of SIGPIPE advises."""
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        with contextlib.suppress(AttributeError, OSError, ValueError):  # no stdout, or no descriptor
            os.dup2(null, sys.stdout.fileno())
    finally:
        os.close(null)
    return 1


def _watched() -> bool:
    """Whether a profiler or tracer is attached: `sys.setprofile`, `sys.settrace`, or (Python ≥ 3.12)
    a tool of `sys.monitoring`, which cProfile uses there."""
    if sys.getprofile() is not None or sys.gettrace() is not None:
        return True
    monitoring = getattr(sys, "monitoring", None)
    return monitoring is not None and any(monitoring.get_tool(i) is not None for i in range(6))
