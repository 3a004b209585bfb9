"""Records declared once (the model/data pattern): a `Layout` names its fields with their shapes in
a few size symbols (an empty shape: a scalar; another `Layout`: a record of its own) and their
dtypes, and derives from that one declaration the record type (a named tuple the kernels read by
name), its coercing constructor, its size in floats, its allocation, its packing into one float
array and its views of one.

    WORK = Layout("Work", ("n", "m"), M=("n", "n"), x=("m",), k=((), "int64"))
    WORK.size(n=3, m=2)              # 12
    WORK.allocate(3, 2)              # a kernel: Work(M=zeros((3, 3)), x=zeros(2), k=0)
    WORK.views(buf, 3, 2)            # a kernel: Work(M=buf[0:9].reshape(3, 3), x=buf[9:11], k=int(buf[11]))
    WORK.row(columns, i)             # a kernel: row i of a record of columns (a batch's)

A shape's entries are expressions in the size symbols (`"2 * n"`, `"(N + 1) * m"`); a record of
another layout is at that layout's own sizes of the same names, or at `layout.at(expressions)`
(`qp=QP.at("n", "m", "2 * n")`).
`allocate` gives each field an array of its own (which the compiler knows do not overlap); `views`
reads them in order from one array, so that a call from Python passes one argument. The kernels
are written out from the declaration and compiled into the caches of the kernels that call them.
"""

from __future__ import annotations

import re
import sys
from collections import namedtuple
from dataclasses import dataclass
from typing import Any, Union

import numpy as np
from numba import njit

from mintorque.compiled import INTERNAL, OPTIONS

Shape = tuple[str | int, ...]
Spec = Union[Shape, tuple[Shape, str], "Layout", "At"]
#: what a scalar field of each dtype is read as from a float array, and made of in Python
SCALARS: dict[str, tuple[str, type]] = {
    "float64": ("{}", float),
    "int64": ("_np.int64({})", int),
    "bool_": ("{} != 0.0", bool),
}


@dataclass(frozen=True)
class At:
    """A record of `layout` inside another, at sizes written in the other's size symbols."""

    layout: Layout
    sizes: tuple[str, ...]

    def count(self) -> str:
        """The record's floats, in the outer size symbols."""
        mapped = dict(zip(self.layout.sizes, self.sizes, strict=True))
        inner = self.layout.count()
        return re.sub(r"\b\w+\b", lambda w: f"({mapped[w[0]]})" if w[0] in mapped else w[0], inner)


class Layout:
    """A named tuple of arrays, scalars and records whose shapes are products of size symbols."""

    def __init__(self, name: str, sizes: tuple[str, ...], **fields: Spec):
        self.name, self.sizes = name, sizes
        self.fields: dict[str, Shape | At] = {}
        self.dtypes: dict[str, str] = {}
        for field, spec in fields.items():
            if isinstance(spec, Layout):
                spec = spec.at(*spec.sizes)
            if isinstance(spec, At):
                self.fields[field], self.dtypes[field] = spec, "record"
            elif (
                isinstance(spec, tuple)
                and len(spec) == 2
                and isinstance(spec[0], tuple)
                and isinstance(spec[1], str)
            ):
                self.fields[field], self.dtypes[field] = spec[0], spec[1]
            else:
                self.fields[field], self.dtypes[field] = spec, "float64"
        # the record is the declaring module's `name` (`Gains = GAINS.record`): Numba's cache keys
        # hold argument types, whose records are found again by module and name
        module = sys._getframe(1).f_globals["__name__"]
        self.record: Any = namedtuple(name, list(self.fields), module=module)  # type: ignore[misc]
        scope: dict[str, Any] = {"_np": np, "record": self.record}
        for field, shape in self.fields.items():
            if isinstance(shape, At):
                scope[f"_allocate_{field}"] = shape.layout.allocate
                scope[f"_views_{field}"] = shape.layout.views
        self.source = self._source()
        exec(compile(self.source, f"<layout {name}>", "exec"), scope)
        # compiled into their callers' caches, and called only from kernels
        options = {**{k: v for k, v in OPTIONS.items() if k != "cache"}, **INTERNAL}
        self.allocate: Any = njit(**options)(scope["allocate"])
        self.views: Any = njit(**options)(scope["views"])
        self.row: Any = njit(**options)(scope["row"])

    def at(self, *sizes: str | int) -> At:
        """This layout's record inside another, at these sizes (expressions in the other's)."""
        if len(sizes) != len(self.sizes):
            raise TypeError(f"{self.name} takes {len(self.sizes)} sizes, not {len(sizes)}")
        return At(self, tuple(map(str, sizes)))

    @staticmethod
    def _count(shape: Shape | At) -> str:
        """The floats of one field, as an expression in the size symbols."""
        if isinstance(shape, At):
            return f"({shape.count()})"
        return " * ".join(f"({s})" for s in shape) if shape else "1"

    def count(self) -> str:
        """The floats of a record, as an expression in the size symbols."""
        return " + ".join(self._count(shape) for shape in self.fields.values())

    def _source(self) -> str:
        """The kernels `allocate(sizes)`, `views(buf, sizes)` and `row(columns, i)`, written out
        from the fields."""
        args = ", ".join(self.sizes)
        made, read, offset = [], [], "0"
        for field, shape in self.fields.items():
            dtype, end = self.dtypes[field], f"({offset} + {self._count(shape)})"
            if isinstance(shape, At):
                sub = ", ".join(shape.sizes)
                made.append(f"_allocate_{field}({sub})")
                read.append(f"_views_{field}(buf[{offset}:], {sub})")
            elif not shape:
                made.append(f"_np.{dtype}(0)")
                read.append(SCALARS[dtype][0].format(f"buf[{offset}]"))
            else:
                dims = "(" + ", ".join(map(str, shape)) + ",)"
                made.append(f"_np.zeros({dims}, dtype=_np.{dtype})")
                read.append(f"buf[{offset}:{end}]" + (f".reshape({dims})" if len(shape) > 1 else ""))
            offset = end
        rows = ", ".join(f"columns.{f}[i]" for f in self.fields)
        return (
            f"def allocate({args}):\n    return record({', '.join(made)})\n\n"
            f"def views(buf, {args}):\n    return record({', '.join(read)})\n\n"
            f"def row(columns, i):\n    return record({rows})\n"
        )

    def size(self, **sizes: int) -> int:
        """The floats of a record at these sizes (what `views` reads)."""
        return int(eval(self.count(), {}, sizes))

    def offset(self, field: str, **sizes: int) -> int:
        """Where a field starts in the array `views` reads, at these sizes."""
        names = list(self.fields)
        before = [self._count(self.fields[f]) for f in names[: names.index(field)]]
        return int(eval(" + ".join(before) or "0", {}, sizes))

    def make(self, **values: Any) -> Any:
        """The record of these values, each coerced to its field's kind: a Python scalar of its
        dtype, or a contiguous array (so that the kernels see one type, whatever was passed)."""
        coerced = {}
        for field, shape in self.fields.items():
            dtype, value = self.dtypes[field], values[field]
            if isinstance(shape, At):
                coerced[field] = value
            elif not shape:
                coerced[field] = SCALARS[dtype][1](value)
            else:
                coerced[field] = np.array(value, dtype=dtype, order="C")
        return self.record(**coerced)

    def columns(self, **values: Any) -> Any:
        """The record of one value per row in each field (a batch's): contiguous arrays of B rows."""
        return self.record(**{f: np.array(values[f], dtype=self.dtypes[f], order="C") for f in self.fields})

    def pack(self, record: Any) -> np.ndarray:
        """A record's fields flattened into one float array, in order (what `views` reads)."""
        parts = []
        for value, shape in zip(record, self.fields.values(), strict=True):
            parts.append(shape.layout.pack(value) if isinstance(shape, At) else value)
        return np.concatenate([np.ravel(np.asarray(v, dtype=float)) for v in parts])
