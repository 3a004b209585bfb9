"""The one way mintorque compiles code (Numba): the `kernel` decorator, and the rule that keeps
its on-disk cache right.

Numba caches a compiled function next to its module and reuses it while that module's source is
unchanged. A kernel links in the compiled helpers it calls, which may live in other modules
(`tasks.line.bang_bang`, `schemes.limits.acceleration_bounds`, the arms' model terms, the QP
solver); a change to one of those would leave the callers' cached code stale, silently. So every
module that compiles code here does it through `kernel`, and each cached function's stamp is the
content hash of all of them and of the package's modules they import (a kernel freezes the
constants it reads from those, such as PTR's iteration limit or the slack weight): a change to
any of them recompiles every kernel, and a cache is never used with a helper or a constant it was
not built from.
"""

from __future__ import annotations

import functools
import hashlib
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

from numba import njit
from numba.core import caching, types

#: the options of every kernel: cached on disk, NumPy's floating-point semantics (no exceptions
#: for a division by zero, whose inf or nan the loops test), and the few fast-math flags that keep
#: IEEE results but for reciprocals, fused multiply-adds and the sign of zero
OPTIONS: dict[str, Any] = {"cache": True, "error_model": "numpy", "fastmath": {"arcp", "contract", "nsz"}}

#: what a kernel called only from other kernels is compiled without: the entry points from Python
#: (a CPython wrapper that unboxes every argument and boxes the result, and a C callback). For an
#: argument or result of a record of tens of arrays (the workspace) the wrapper alone costs about
#: as much compile time as the kernel; it is built for every compiled signature, called or not.
INTERNAL: dict[str, Any] = {"no_cpython_wrapper": True, "no_cfunc_wrapper": True}

PACKAGE = Path(__file__).resolve().parent
#: how a module declares that it compiles code: it imports this module's decorator
MARKER = b"from mintorque.compiled import"


def compiled_modules() -> list[Path]:
    """The package's modules that compile code (those that import `kernel`), this one included."""
    found = [p for p in sorted(PACKAGE.rglob("*.py")) if MARKER in p.read_bytes()]
    return [Path(__file__).resolve(), *found]


#: `from mintorque.x import a, b` (one line or in parentheses) and `import mintorque.x`
_IMPORT = re.compile(
    rb"^[ \t]*(?:from[ \t]+(mintorque[\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n]*)"
    rb"|import[ \t]+(mintorque[\w.]*))",
    re.M,
)


def _package_imports(path: Path) -> set[Path]:
    """The package's modules that the module at `path` imports, as files: `from mintorque.x import
    a, b` gives x (its file, or its package's `__init__.py`) and x.a, x.b where those are modules."""
    found = set()
    for match in _IMPORT.finditer(path.read_bytes()):
        module, names, plain = match.groups()
        dotted = (module or plain).decode()
        candidates = [dotted]
        if names:
            candidates += [
                f"{dotted}.{name.strip()}" for name in re.split(r"[,\s()]+", names.decode()) if name
            ]
        for name in candidates:
            parts = name.split(".")
            if parts[0] != PACKAGE.name:
                continue
            base = PACKAGE.joinpath(*parts[1:])
            for candidate in (base.with_suffix(".py"), base / "__init__.py"):
                if candidate.is_file():
                    found.add(candidate.resolve())
    return found


def stamped_modules() -> list[Path]:
    """What a kernel's cache depends on: the compiled modules and every package module they import,
    directly or through one another."""
    seen: set[Path] = set()
    todo = list(compiled_modules())
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        todo.extend(_package_imports(path) - seen)
    return sorted(seen)


@functools.lru_cache(maxsize=1)
def _package_stamp() -> bytes:
    digest = hashlib.sha256()
    for path in stamped_modules():
        digest.update(str(path.relative_to(PACKAGE)).encode())
        digest.update(hashlib.sha256(path.read_bytes()).digest())
    return digest.digest()


class _PackageStamp:
    """A cache locator whose source stamp is `_package_stamp` for the package's own modules."""

    _py_file: str

    def get_source_stamp(self) -> bytes:
        return _package_stamp()

    @classmethod
    def from_function(cls, py_func: Callable[..., Any], py_file: str) -> Any:
        if not Path(py_file).resolve().is_relative_to(PACKAGE):
            return None
        return super().from_function(py_func, py_file)  # type: ignore[misc]


class PackageCacheLocator(_PackageStamp, caching.InTreeCacheLocator):
    """Next to the sources (`__pycache__`), stamped with the package's compiled modules."""


class UserPackageCacheLocator(_PackageStamp, caching.UserProvidedCacheLocator):
    """In `NUMBA_CACHE_DIR` when it is set, stamped with the package's compiled modules."""


_locators = caching.CacheImpl._locator_classes
for _locator in (PackageCacheLocator, UserPackageCacheLocator):  # the user's directory tried first
    if _locator not in _locators:
        _locators.insert(0, _locator)


def _unliteral(dispatcher: Any) -> Any:
    """The dispatcher, compiled for the plain types of its arguments when another kernel calls it
    with literals (`0`, a constant n): Numba would compile one version per literal value."""
    resolve = dispatcher.get_call_template

    def get_call_template(args: tuple[Any, ...], kws: dict[str, Any]) -> Any:
        plain = tuple(types.unliteral(a) for a in args)
        return resolve(plain, {k: types.unliteral(v) for k, v in kws.items()})

    dispatcher.get_call_template = get_call_template
    return dispatcher


def kernel(function: Callable[..., Any] | None = None, /, *, internal: bool = False, **options: Any) -> Any:
    """`numba.njit` with `OPTIONS` (and any overrides), `@kernel` or `@kernel(inline="always")`,
    compiled once for each set of argument types whatever literals a caller passes. A compile-time
    constant that pays for itself (the joint count n, whose loops are unrolled) is passed as a type:
    a tuple of n values (`ntok`). `internal`: called only from kernels, never from Python (no
    entry points, `INTERNAL`)."""
    if function is None:
        return lambda f: kernel(f, internal=internal, **options)
    merged = {**OPTIONS, **(INTERNAL if internal else {}), **options}
    dispatcher = njit(**merged)(function)
    return dispatcher if merged.get("inline", "never") == "always" else _unliteral(dispatcher)
