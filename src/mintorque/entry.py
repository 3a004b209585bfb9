"""The console script `mintorque`: Ctrl-C at any moment, even while the program loads, is one
line and exit status 130."""

from __future__ import annotations

import signal
import sys

INTERRUPTED = "mintorque: interrupted; earlier results are left as they were\n"


def entry() -> None:
    try:
        from mintorque.cli import run

        code = run()
    except KeyboardInterrupt:
        sys.stderr.write(INTERRUPTED)
        code = 130
    # the work is over (done or given up): a Ctrl-C while the interpreter shuts down changes nothing
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    sys.exit(code)
