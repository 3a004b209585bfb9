"""Recorded trajectories: a CSV file of samples t, x, y (, z), optionally with their velocities
xd, yd (, zd) and accelerations xdd, ydd (, zdd).

The samples are used as they are at their own times; between them the reference is interpolated
(SciPy), with the given derivatives where there are any:

    x_d(t)   the cubic Hermite spline of (x, ẋ) if the velocities are given, else the cubic
             spline of x (not-a-knot)
    ẋ_d(t)   the Hermite spline of (ẋ, ẍ) if both are given, the cubic spline of ẋ if only the
             velocities are, else the derivative of the position spline
    ẍ_d(t)   linear between the given accelerations, else the derivative of ẋ_d's spline

so that a file that samples a path at the control times with exact derivatives reproduces it.
Times start at 0 and increase strictly; past the last one x_d holds the last point and
ẋ_d = ẍ_d = 0 (also inside a preview). The first point must be the arm's start f(q0), within
`START_TOL`. The reach check tests every row besides its even grid (`Task.given_times`).

A file is UTF-8 (a byte order mark allowed) of at most `MAX_TRAJECTORY_BYTES`; before it is
parsed its lines are counted and measured, so that one with more than a header and
`MAX_SAMPLES` rows, or with a line longer than `MAX_LINE_BYTES`, is refused at once.
"""

from __future__ import annotations

import contextlib
import csv
import io
import itertools
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mintorque.exceptions import ConfigError
from mintorque.files import MAX_INPUT_BYTES, decode_text, read_input
from mintorque.input_limits import MAX_MAGNITUDE, MAX_SAMPLES
from mintorque.robots.base import Array
from mintorque.tasks.base import Task

#: how far the file's first point may be from the arm's start f(q0), m
START_TOL = 1e-3
AXES = ("x", "y", "z")
#: the longest line of a trajectory file, bytes: room for its 10 columns (t, x, y, z and their
#: first two derivatives) of 17 significant digits, an exponent and padding each
MAX_LINE_BYTES = 1024
#: the largest trajectory file read, bytes
MAX_TRAJECTORY_BYTES = MAX_INPUT_BYTES
#: the most lines of a trajectory file: a header and MAX_SAMPLES rows
MAX_LINES = MAX_SAMPLES + 1
#: the characters of a trajectory file parsed at a time (then the lines that end there)
LINES_PIECE = 2**20


@dataclass(frozen=True, eq=False)
class TrajectoryTask(Task):
    """The samples (t_j, x_j, and ẋ_j, ẍ_j where given) and their interpolation (the module's rules)."""

    t: Array
    x: Array
    xd: Array | None = None
    xdd: Array | None = None
    name: str = "file"
    source: str = ""
    _splines: tuple[Any, Any, Any] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        from scipy.interpolate import CubicHermiteSpline, CubicSpline

        t, x = self.t, self.x
        position = (
            CubicHermiteSpline(t, x, self.xd, axis=0) if self.xd is not None else CubicSpline(t, x, axis=0)
        )
        if self.xd is None:
            velocity = position.derivative()
        elif self.xdd is not None:
            velocity = CubicHermiteSpline(t, self.xd, self.xdd, axis=0)
        else:
            velocity = CubicSpline(t, self.xd, axis=0)
        acceleration = None if self.xdd is not None else velocity.derivative()
        object.__setattr__(self, "_splines", (position, velocity, acceleration))

    @property
    def x0(self) -> tuple[float, ...]:  # type: ignore[override]
        return tuple(float(v) for v in self.x[0])

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    @property
    def accel(self) -> float:
        xdd = self.xdd if self.xdd is not None else self._splines[2](self.t)
        return float(np.linalg.norm(xdd, axis=1).max())

    @property
    def given_times(self) -> Array:
        """The file's times, one a row."""
        return self.t

    def when(self, t: float) -> str:
        j = int(np.searchsorted(self.t, t))
        row = f"row {j + 2}" if j < len(self.t) and self.t[j] == t else f"between rows {j + 1} and {j + 2}"
        return f"{super().when(t)} ({row} of {self.source or 'the file'})"

    def describe(self) -> str:
        return f"a recorded trajectory of {len(self.t)} samples over {self.duration:.3f} s ({self.source})"

    def desired_many(self, t: Array) -> tuple[Array, Array, Array]:
        t = np.ravel(np.asarray(t, dtype=float))
        inside = np.clip(t, self.t[0], self.t[-1])
        position, velocity, acceleration = self._splines
        x, xd = position(inside), velocity(inside)
        if self.xdd is not None:
            xdd = np.stack(
                [np.interp(inside, self.t, self.xdd[:, i]) for i in range(self.x.shape[1])], axis=1
            )
        else:
            xdd = acceleration(inside)
        # at the samples themselves, the file's own values
        j = np.searchsorted(self.t, t)
        exact = (j < len(self.t)) & (self.t[np.minimum(j, len(self.t) - 1)] == t)
        x[exact] = self.x[j[exact]]
        if self.xd is not None:
            xd[exact] = self.xd[j[exact]]
        past = t > self.t[-1]
        x[past], xd[past], xdd[past] = self.x[-1], 0.0, 0.0
        return x, xd, xdd


def count_lines(data: bytes, where: str) -> int:
    """The lines of a trajectory file's bytes (each ends at a line feed, the last may not); refused,
    before anything is parsed, above MAX_LINES or with a line of more than MAX_LINE_BYTES."""
    lines = data.count(b"\n") + (1 if data and not data.endswith(b"\n") else 0)
    if lines > MAX_LINES:
        raise ConfigError(
            f"{where}: {lines:,} lines; a trajectory file has at most {MAX_LINES:,} "
            f"(a header and {MAX_SAMPLES:,} samples)"
        )
    feeds = np.flatnonzero(np.frombuffer(data, dtype=np.uint8) == ord("\n"))
    widths = np.diff(np.concatenate(([-1], feeds, [len(data)]))) - 1
    widest = int(np.argmax(widths)) if len(widths) else 0
    if len(widths) and widths[widest] > MAX_LINE_BYTES:
        begin = 0 if widest == 0 else int(feeds[widest - 1]) + 1
        line = data[begin : begin + int(widths[widest])]
        cause = (
            " (its lines end with a carriage return alone; save it with line feeds)"
            if b"\r" in line.rstrip(b"\r")
            else ""
        )
        raise ConfigError(
            f"{where}: line {widest + 1} has {int(widths[widest]):,} bytes; a line of a trajectory file "
            f"has at most {MAX_LINE_BYTES:,}{cause}"
        )
    return lines


def _lines(text: str) -> Iterator[str]:
    """The lines of the text, each with its line feed, as a text file gives them, a MiB at a time
    (the memory of one whole `io.StringIO` is several times the text's)."""

    def pieces() -> Iterator[io.StringIO]:
        start = 0
        while start < len(text):
            end = text.find("\n", start + LINES_PIECE)
            end = len(text) if end < 0 else end + 1
            yield io.StringIO(text[start:end])
            start = end

    return itertools.chain.from_iterable(pieces())


def _blank(row: list[str]) -> bool:
    return not any(cell.strip() for cell in row)


def _table(records: Any, lines: int, m: int, where: str) -> tuple[list[str], Array]:
    """The header (t, the m axes, their optional derivatives) and the rows of numbers of a CSV
    file of `lines` lines, read into one array sized from that count; blank rows are skipped."""
    first = next((row for row in records if not _blank(row)), None)
    if first is None:
        raise ConfigError(f"{where}: empty")
    header = [cell.strip() for cell in first]
    names = AXES[:m]
    need = ["t", *names]
    missing = [c for c in need if c not in header]
    if missing:
        raise ConfigError(f"{where}: needs the columns {', '.join(need)} (missing: {', '.join(missing)})")
    known = {*need, *(f"{a}d" for a in names), *(f"{a}dd" for a in names)}
    unknown = [c for c in header if c not in known]
    if unknown:
        raise ConfigError(f"{where}: unknown column {unknown[0]!r} (known: {', '.join(sorted(known))})")
    if len(set(header)) != len(header):
        raise ConfigError(f"{where}: a column is named twice")
    # each record after the header takes a line at least: lines − 1 rows at most
    width = len(header)
    data = np.empty((min(lines - 1, MAX_SAMPLES), width))
    count = 0
    for row in records:
        values = None
        if len(row) == width:
            with contextlib.suppress(ValueError):
                values = list(map(float, row))
        if values is None:  # a blank row (skipped) or a bad one
            if _blank(row):
                continue
            if len(row) != width:
                raise ConfigError(f"{where}: row {count + 2} has {len(row)} values, the header {width}")
            raise ConfigError(f"{where}: row {count + 2} has a value that is not a number")
        if count == len(data):
            raise ConfigError(f"{where}: more than {len(data):,} samples; the limit is {MAX_SAMPLES:,}")
        data[count] = values
        count += 1
    return header, data[:count]


def read_trajectory(path: str | Path, m: int, start: Array | None = None) -> TrajectoryTask:
    """The trajectory of a CSV file for an m-dimensional task; ConfigError naming the file otherwise."""
    path = Path(path)
    where = f"task.file: {path}"
    try:
        raw = read_input(path, "a trajectory file", MAX_TRAJECTORY_BYTES)
        lines = count_lines(raw, where)
        text = decode_text(raw, path)
    except ConfigError as error:
        message = str(error)
        raise ConfigError(message if message.startswith(where) else f"task.file: {message}") from None
    del raw
    try:
        header, data = _table(csv.reader(_lines(text)), lines, m, where)
    except csv.Error as error:
        raise ConfigError(f"{where}: not a CSV file: {error}") from None
    del text
    count = len(data)
    if count < 2:
        raise ConfigError(f"{where}: needs at least 2 samples, got {count}")
    if not np.all(np.isfinite(data)) or np.any(np.abs(data) > MAX_MAGNITUDE):
        j = int(np.argmax(~np.all(np.isfinite(data) & (np.abs(data) <= MAX_MAGNITUDE), axis=1)))
        raise ConfigError(
            f"{where}: row {j + 2} has a value that is not finite (or beyond ±{MAX_MAGNITUDE:g})"
        )
    column = {name: data[:, header.index(name)] for name in header}
    names = AXES[:m]
    t = column["t"]
    if t[0] != 0.0:
        raise ConfigError(f"{where}: the times must start at 0, got {t[0]:g} s")
    steps = np.diff(t)
    if not np.all(steps > 0):
        j = int(np.argmax(~(steps > 0)))
        raise ConfigError(
            f"{where}: the times must increase, row {j + 3} has t = {t[j + 1]:g} after {t[j]:g}"
        )

    def block(suffix: str) -> Array | None:
        given = [f"{a}{suffix}" in column for a in names]
        if not any(given):
            return None
        if not all(given):
            raise ConfigError(f"{where}: give all of {', '.join(a + suffix for a in names)} or none")
        return np.stack([column[f"{a}{suffix}"] for a in names], axis=1)

    x, xd, xdd = block(""), block("d"), block("dd")
    assert x is not None
    if xdd is not None and xd is None:
        raise ConfigError(f"{where}: accelerations need the velocities too")
    if start is not None:
        gap = float(np.linalg.norm(x[0] - np.asarray(start)))
        if not gap <= START_TOL:
            shown = ", ".join(f"{v:.4f}" for v in start)
            raise ConfigError(
                f"{where}: the first point is {gap * 1e3:.3f} mm from the arm's start f(q0) = ({shown}) m; "
                f"it must be within {START_TOL * 1e3:g} mm"
            )
    if not math.isfinite(float(t[-1])):
        raise ConfigError(f"{where}: the last time is not finite")
    return TrajectoryTask(t, x, xd, xdd, source=str(path))
