"""The console script `mintorque`: Ctrl-C at any moment, even while the program loads, is one
line and exit status 130."""

from __future__ import annotations

import signal
import sys

INTERRUPTED = "mintorque: interrupted; earlier results are left as they were\n"
TERMINATED = "mintorque: terminated; earlier results are left as they were\n"


class Terminated(BaseException):
    """SIGTERM: unwinds like Ctrl-C, so that what was half written is removed."""


def _terminate(signum: int, frame: object) -> None:
    raise Terminated


def _ignore_signals() -> None:
    """SIGINT and SIGTERM ignored from now on; a signal that lands while this is being done (its
    Python handler runs between two statements) is absorbed, and the ignoring done again."""
    while True:
        try:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
            return
        except (KeyboardInterrupt, Terminated):
            continue


def entry() -> None:
    signal.signal(signal.SIGTERM, _terminate)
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
        # a second signal while the first was being reported, or one that lands just as the work
        # returns (a Ctrl-C sent to the whole process group can reach this process late): the
        # status already says what happened, and nothing more is written
        pass
    # the work is over (done or given up): a Ctrl-C while the interpreter shuts down changes nothing
    _ignore_signals()
    sys.exit(code)
