"""Drawing a report's figures on every core: each figure is a job that draws and writes one file.

Matplotlib draws in Python, one figure at a time, and a report's figures are independent of one
another. So where a process can be forked safely (Linux, one thread running, more than one CPU
usable) the jobs are shared out among the process and forked copies of it, each taking the next job
not yet taken; a forked copy has the runs and the imported modules already, so it pays for neither.
Any job a copy did not finish (it raised, or the copy was killed) is then run again by the process
itself, so that its error is raised as it would be without copies, and no file is missing.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

#: a figure to write: draws and writes its file
Job = Callable[[], None]


def figure_job(path: Path, draw: Callable[..., Figure], *args: Any) -> Job:
    """The job that draws `draw(*args)` and saves it as PNG at `path` (`figures.save`)."""
    from mintorque.plots.figures import save

    return lambda: save(draw(*args), path)


def workers(jobs: int) -> int:
    """How many processes draw `jobs` figures: one per usable CPU (at most one per job), or 1 where
    forking is not safe (not Linux, or a thread besides this one runs: a progress bar's, a test
    runner's)."""
    if jobs < 2 or sys.platform != "linux" or threading.active_count() != 1:
        return 1
    return max(1, min(jobs, len(os.sched_getaffinity(0))))


def render(jobs: Sequence[Job]) -> None:
    """Run every job (in order of the list, the costliest best first), on `workers` processes."""
    count = workers(len(jobs))
    if count == 1:
        for job in jobs:
            job()
        return
    context = multiprocessing.get_context("fork")
    taken = context.RawValue("i", 0)
    done = context.RawArray("b", len(jobs))
    lock = context.Lock()

    def work(copy: bool) -> None:
        while True:
            with lock:
                i = taken.value
                taken.value += 1
            if i >= len(jobs):
                return
            try:
                jobs[i]()
            except Exception:
                if not copy:
                    raise
                continue  # not done: the process itself runs it again at the end
            done[i] = 1

    children = []
    for _ in range(count - 1):
        pid = os.fork()
        if pid == 0:  # a copy: its jobs, then out without the parent's exit handlers or buffers
            try:
                work(copy=True)
            finally:
                os._exit(0)
        children.append(pid)
    try:
        work(copy=False)
    except BaseException:  # an error or a signal here: the copies stop too
        for pid in children:
            os.kill(pid, signal.SIGKILL)
        raise
    finally:
        for pid in children:
            os.waitpid(pid, 0)
    for i, job in enumerate(jobs):
        if not done[i]:
            job()
