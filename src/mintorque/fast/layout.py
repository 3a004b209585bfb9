"""Records declared once (the model/data pattern): a `Layout` names its fields with their shapes in
a few size symbols (an empty shape: a scalar) and their dtypes, and derives from that one
declaration the record type (a named tuple the kernels read by name), its coercing constructor,
its size in floats, its allocation, its packing into one float array and its views of one.

    WORK = Layout("Work", ("n", "m"), M=("n", "n"), x=("m",), k=((), "int64"))
    WORK.size(n=3, m=2)              # 12
    WORK.allocate(3, 2)              # a kernel: Work(M=zeros((3, 3)), x=zeros(2), k=0)
    WORK.views(buf, 3, 2)            # a kernel: Work(M=buf[0:9].reshape(3, 3), x=buf[9:11], k=int(buf[11]))
    WORK.row(columns, i)             # a kernel: row i of a record of columns (a batch's)

`allocate` gives each field an array of its own (which the compiler knows do not overlap); `views`
reads them in order from one array, so that a call from Python passes one argument. The kernels
are written out from the declaration and compiled into the caches of the kernels that call them.
"""

from __future__ import annotations

import sys
from collections import namedtuple
from typing import Any

import numpy as np
from numba import njit

from mintorque.compiled import OPTIONS

Shape = tuple[str | int, ...]
#: what a scalar field of each dtype is read as from a float array, and made of in Python
SCALARS: dict[str, tuple[str, type]] = {
    "float64": ("{}", float),
    "int64": ("_np.int64({})", int),
    "bool_": ("{} != 0.0", bool),
}


class Layout:
    """A named tuple of arrays and scalars whose shapes are products of size symbols."""

    def __init__(self, name: str, sizes: tuple[str, ...], **fields: Shape | tuple[Shape, str]):
        self.name, self.sizes = name, sizes
        self.fields: dict[str, Shape] = {}
        self.dtypes: dict[str, str] = {}
        for field, spec in fields.items():
            typed = len(spec) == 2 and isinstance(spec[1], str) and isinstance(spec[0], tuple)
            self.fields[field] = spec[0] if typed else spec  # type: ignore[assignment]
            self.dtypes[field] = spec[1] if typed else "float64"  # type: ignore[assignment]
        # the record is the declaring module's `name` (`Gains = GAINS.record`): Numba's cache keys
        # hold argument types, whose records are found again by module and name
        module = sys._getframe(1).f_globals["__name__"]
        self.record: Any = namedtuple(name, list(self.fields), module=module)  # type: ignore[misc]
        scope: dict[str, Any] = {"_np": np, "record": self.record}
        self.source = self._source()
        exec(compile(self.source, f"<layout {name}>", "exec"), scope)
        options = {k: v for k, v in OPTIONS.items() if k != "cache"}  # compiled into their callers' caches
        self.allocate = njit(**options)(scope["allocate"])
        self.views = njit(**options)(scope["views"])
        self.row = njit(**options)(scope["row"])

    def _source(self) -> str:
        """The kernels `allocate(sizes)` and `views(buf, sizes)`, written out from the fields."""
        args = ", ".join(self.sizes)
        made, read, offset = [], [], "0"
        for field, shape in self.fields.items():
            dtype = self.dtypes[field]
            if not shape:
                made.append(f"_np.{dtype}(0)")
                read.append(SCALARS[dtype][0].format(f"buf[{offset}]"))
                offset = f"({offset} + 1)"
                continue
            dims = "(" + ", ".join(map(str, shape)) + ",)"
            count = " * ".join(f"({s})" for s in shape)
            made.append(f"_np.zeros({dims}, dtype=_np.{dtype})")
            view = f"buf[{offset}:{offset} + {count}]"
            read.append(view + (f".reshape({dims})" if len(shape) > 1 else ""))
            offset = f"({offset} + {count})"
        rows = ", ".join(f"columns.{f}[i]" for f in self.fields)
        return (
            f"def allocate({args}):\n    return record({', '.join(made)})\n\n"
            f"def views(buf, {args}):\n    return record({', '.join(read)})\n\n"
            f"def row(columns, i):\n    return record({rows})\n"
        )

    def shapes(self, **sizes: int) -> dict[str, tuple[int, ...]]:
        """Each field's shape at these sizes."""
        return {f: tuple(int(eval(str(s), {}, sizes)) for s in shape) for f, shape in self.fields.items()}

    def size(self, **sizes: int) -> int:
        """The floats of all fields at these sizes (what `views` reads)."""
        return sum(int(np.prod(shape)) for shape in self.shapes(**sizes).values())

    def make(self, **values: Any) -> Any:
        """The record of these values, each coerced to its field's kind: a Python scalar of its
        dtype, or a contiguous array (so that the kernels see one type, whatever was passed)."""
        coerced = {}
        for field, shape in self.fields.items():
            dtype = self.dtypes[field]
            value = values[field]
            coerced[field] = (
                SCALARS[dtype][1](value) if not shape else np.array(value, dtype=dtype, order="C")
            )
        return self.record(**coerced)

    def columns(self, **values: Any) -> Any:
        """The record of one value per row in each field (a batch's): contiguous arrays of B rows."""
        return self.record(**{f: np.array(values[f], dtype=self.dtypes[f], order="C") for f in self.fields})

    def pack(self, record: Any) -> np.ndarray:
        """A record's fields flattened into one float array, in order (what `views` reads)."""
        return np.concatenate([np.ravel(np.asarray(v, dtype=float)) for v in record])
