"""The results folder of a sweep: a Parquet dataset, one file per chunk, and `_sweep.json`
(see `mintorque.sweeps.run`); each file written whole under a temporary name, then renamed."""

from __future__ import annotations

import json
import os
import re
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mintorque.exceptions import MintorqueError
from mintorque.sweeps.chunks import ChunkResult
from mintorque.sweeps.spec import Sweep

if TYPE_CHECKING:
    import pyarrow as pa


SPEC_FILE = "_sweep.json"
CHUNK_GLOB = "chunk-*.parquet"
#: a chunk's file name: at least six digits, as many as its index needs
CHUNK_NAME = re.compile(r"chunk-(\d{6,})\.parquet")


class SweepError(MintorqueError):
    """A sweep that cannot run as asked: its folder, its cluster, its workers."""


def chunk_name(index: int) -> str:
    return f"chunk-{index:06d}.parquet"


def _document(sweep: Sweep) -> dict[str, Any]:
    return {
        "mintorque_sweep": sweep.digest,
        "name": sweep.name,
        "rollouts": sweep.size,
        "chunks": sweep.chunks,
        "joints": sweep.joints,
        "sweep": sweep.document(),
    }


def read_document(out: Path) -> dict[str, Any]:
    """The `_sweep.json` of a results folder; SweepError if it is not one."""
    path = Path(out) / SPEC_FILE
    try:
        doc = json.loads(path.read_text())
        if not isinstance(doc, dict) or "mintorque_sweep" not in doc:
            raise KeyError("mintorque_sweep")
        kinds = {
            "mintorque_sweep": str,
            "name": str,
            "rollouts": int,
            "chunks": int,
            "joints": int,
            "sweep": dict,
        }
        for key, kind in kinds.items():
            if not isinstance(doc.get(key), kind):
                raise ValueError(f"{key!r} is missing or not a {kind.__name__}")
    except FileNotFoundError:
        raise SweepError(f"{out}: not a sweep's results folder (no {SPEC_FILE})") from None
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise SweepError(f"{out}/{SPEC_FILE}: cannot be read: {error}") from None
    return doc


def done_chunks(out: Path) -> set[int]:
    """Indices of the chunks whose files are on disk (each written whole, then renamed)."""
    done = set()
    for path in Path(out).glob(CHUNK_GLOB):
        match = CHUNK_NAME.fullmatch(path.name)
        if match and chunk_name(index := int(match.group(1))) == path.name:
            done.add(index)
    return done


def check_folder(out: Path, sweep: Sweep) -> set[int]:
    """The chunks already done in `out` (none if it does not exist); SweepError if it holds another sweep."""
    out = Path(out)
    if not out.exists():
        return set()
    if not out.is_dir():
        raise SweepError(f"{out}: exists and is not a folder")
    if not (out / SPEC_FILE).exists():
        if any(out.iterdir()):
            raise SweepError(f"{out}: exists and is not a sweep's results folder; choose another --out")
        return set()
    doc = read_document(out)
    if doc["mintorque_sweep"] != sweep.digest:
        raise SweepError(
            f"{out}: holds another sweep ({doc.get('name')}, {doc['mintorque_sweep'][:12]}), not this one "
            f"({sweep.digest[:12]}); choose another --out or remove it"
        )
    return done_chunks(out)


def _write_atomic(path: Path, write: Callable[[Path], None]) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def init_folder(out: Path, sweep: Sweep) -> None:
    """Create `out` with the sweep's document, and drop temporary files an interrupted run left."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.glob(".*.tmp-*"):
        if stale.is_file() and not stale.is_symlink():
            stale.unlink(missing_ok=True)
    if not (out / SPEC_FILE).exists():
        text = json.dumps(_document(sweep), indent=1)

        def write(path: Path) -> None:
            path.write_text(text)

        _write_atomic(out / SPEC_FILE, write)


def write_chunk(out: Path, result: ChunkResult) -> Path:
    """Write a chunk's rows as out/chunk-NNNNNN.parquet: a temporary name, then a rename."""
    import pyarrow.parquet as pq

    path = Path(out) / chunk_name(result.index)
    _write_atomic(path, lambda p: pq.write_table(result.table, p))
    return path


def read_results(out: Path, columns: list[str] | None = None) -> pa.Table:
    """The rows on disk in a results folder, sorted by run (the chunk files, read as one dataset)."""
    import pyarrow.parquet as pq

    if not any(Path(out).glob(CHUNK_GLOB)):
        raise SweepError(f"{out}: no results yet; run the sweep first")
    import pyarrow as pa

    try:
        table = pq.read_table(out, columns=columns)
    except (pa.ArrowException, OSError) as error:
        text = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise SweepError(f"{out}: its chunk files cannot be read as one dataset: {text}") from None
    return table.sort_by("run") if "run" in table.column_names else table
