"""What each worker process of a local sweep cluster runs first (a Dask worker preload): it
leaves Ctrl-C, which the terminal sends to the whole process group, to the parent, which stops
the cluster. (On POSIX the workers start with SIGINT blocked already; this covers the rest.)"""

from __future__ import annotations

import signal
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from distributed import Worker


def dask_setup(worker: Worker) -> None:
    """Ignore SIGINT (Dask calls this in the worker's main thread as it starts)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
