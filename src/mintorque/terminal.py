"""What long work shows on stderr: a spinner or a progress bar on a terminal, nothing on a log or
a pipe (which get the command's one line at the end)."""

from __future__ import annotations

from typing import Any

from rich.console import Console
from rich.progress import Progress, ProgressColumn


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
