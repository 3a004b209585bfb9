"""The console script `mintorque`: Ctrl-C at any moment, even while the program loads, is one
line and exit status 130."""

from __future__ import annotations

import signal
import sys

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


def entry() -> None:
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
    # the work is over (done or given up): a signal while the interpreter shuts down changes nothing
    _ignore_signals()
    sys.exit(code)
