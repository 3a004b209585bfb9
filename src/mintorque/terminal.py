"""What long work shows on stderr: a spinner or a progress bar on a terminal, nothing on a log or
a pipe (which get the command's one line at the end)."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    ProgressColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)


class _Silent:
    """A status line that shows nothing."""

    def __enter__(self) -> _Silent:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def update(self, *args: object, **kwargs: object) -> None:
        return None


def status(message: str = "", console: Console | None = None) -> Any:
    """A spinner with `message` (its `update` changes it), on a terminal only."""
    console = console or Console(stderr=True)
    return console.status(message) if console.is_terminal else _Silent()


def progress(*columns: str | ProgressColumn, console: Console | None = None) -> Progress:
    """A transient progress bar, drawn on a terminal only."""
    console = console or Console(stderr=True)
    return Progress(*columns, console=console, transient=True, disable=not console.is_terminal)


def counted(console: Console | None = None, *counts: ProgressColumn, remaining: bool = False) -> Progress:
    """A transient bar over a count of jobs (what is being done, the bar, done / total, the
    columns `counts`, time so far and, with `remaining`, the time left), drawn on a terminal only."""
    left = (TextColumn("left"), TimeRemainingColumn()) if remaining else ()
    return progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        *counts,
        TimeElapsedColumn(),
        *left,
        console=console,
    )


@contextmanager
def held(console: Console) -> Iterator[Console]:
    """`console` with what is printed on it held back until the block ends, then written: a
    status line on stderr (which takes over stdout while it is drawn) is gone by then."""
    console.begin_capture()
    try:
        yield console
    finally:
        text = console.end_capture()
        console.file.write(text)
        console.file.flush()
