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


def entry() -> None:
    signal.signal(signal.SIGTERM, _terminate)
    try:
        from mintorque.cli import run

        code = run()
    except KeyboardInterrupt:
        sys.stderr.write(INTERRUPTED)
        code = 130
    except Terminated:
        sys.stderr.write(TERMINATED)
        code = 143
    # the work is over (done or given up): a Ctrl-C while the interpreter shuts down changes nothing
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    sys.exit(code)
