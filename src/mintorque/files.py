"""The files a user gives and the ones mintorque writes.

Inputs (experiment, sweep, URDF, policy, trajectory files) are read only when they are regular
files of at most their kind's byte limit (`MAX_TOML_BYTES` for a TOML file, `MAX_INPUT_BYTES`
for the others), checked on the file's size before it is read, so a FIFO, a device or a huge
file is refused instead of blocking or filling the memory. Text is UTF-8, with or without the
byte order mark that editors on Windows write.

Outputs never touch what a user owns. A *results folder* carries a manifest,
`mintorque.json`, that mintorque writes last; `--out` may replace a folder only if it carries
that mark, is empty, or does not exist. Everything else is refused before any work starts:
a file, a symbolic link, a non-empty folder without the mark, "", the current folder or one of
its parents, a folder that holds an input file, a path through a loop of symbolic links, a path
the system cannot name (a part longer than NAME_MAX, or, with `PATH_ROOM` bytes left for what is
written in it, longer than PATH_MAX). New results are written beside the target
and swapped in at the end, so on any failure (or Ctrl-C) the previous results stay and no
temporary folder is left. A single output file (a PNG, a policy) is refused likewise when it
exists and is not one that mintorque wrote.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import shutil
import signal
import stat
import tempfile
import threading
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path, PurePosixPath
from typing import Any

from mintorque.exceptions import ConfigError

#: the largest input file read (URDF, policy, trajectory)
MAX_INPUT_BYTES = 64 * 2**20
#: the largest TOML file read (experiment, sweep): a real one is a few kB
MAX_TOML_BYTES = 2**20
#: the bytes an output path leaves below PATH_MAX for the names written in it and beside it
PATH_ROOM = 128
#: how much of an over-long path a message shows (its start and its end)
SHOWN_PATH = 60
#: the mark of a results folder
MANIFEST = "mintorque.json"
MANIFEST_KEY = "mintorque_results"
#: the hidden names of what is written beside a target before it is swapped in
TMP_PREFIX = ".mintorque-tmp-"
OLD_PREFIX = ".mintorque-old-"
#: the largest manifest read
MANIFEST_BYTES = 16 * 2**20
#: the most files a manifest may list (a manifest that lists more was not written by mintorque)
MAX_LISTED = 100_000
#: the installed package, never written to (its shipped policy among its files)
PACKAGE = Path(os.path.realpath(Path(__file__).parent))
#: what a PNG written by mintorque says in its "Software" text chunk
PNG_SOFTWARE = "mintorque"


class OutputError(ConfigError):
    """An output path that mintorque may not write to."""


def read_input(path: str | Path, what: str = "file", limit: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of a regular file of at most `limit` bytes; ConfigError (one line) otherwise. The
    size is checked before reading."""
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a directory, not {what}") from None
    except OSError as error:
        raise ConfigError(f"{path}: cannot be read: {error.strerror}") from None
    info = os.fstat(fd)
    if not stat.S_ISREG(info.st_mode):
        os.close(fd)
        if stat.S_ISDIR(info.st_mode):
            raise ConfigError(f"{path}: is a directory, not {what}")
        raise ConfigError(f"{path}: is not a regular file (a pipe, socket or device); give {what}")
    with os.fdopen(fd, "rb") as handle:
        if info.st_size > limit:
            raise ConfigError(f"{path}: {info.st_size:,} bytes, more than the {limit:,} read for {what}")
        try:
            data = handle.read(limit + 1)
        except OSError as error:
            raise ConfigError(f"{path}: cannot be read: {error.strerror}") from None
    if len(data) > limit:
        raise ConfigError(f"{path}: more than the {limit:,} bytes read for {what}")
    return data


def read_text(path: str | Path, what: str = "file", limit: int = MAX_INPUT_BYTES) -> str:
    """`read_input` decoded as UTF-8 (`decode_text`)."""
    return decode_text(read_input(path, what, limit), path)


def decode_text(data: bytes, path: str | Path) -> str:
    """The bytes of file `path` decoded as UTF-8, a leading byte order mark dropped."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise ConfigError(f"{path}: not UTF-8 text ({error.reason} at byte {error.start})") from None


# ---------------------------------------------------------------------------- where outputs go


def _absolute(path: Path) -> Path:
    """The absolute path, `..` folded, symbolic links of the last part kept."""
    return Path(os.path.abspath(path))


def _within(inner: Path, outer: Path) -> bool:
    return inner == outer or outer in inner.parents


def _check_place(target: Path, option: str, inputs: Sequence[Path]) -> Path:
    """Refuse targets that are or hold something the user owns; return the absolute target."""
    if str(target).strip() == "":
        raise OutputError(f"{option}: an empty path; name a folder for the results")
    absolute = _absolute(target)
    _check_length(target, absolute, option)
    _check_loops(target, absolute, option)
    real = Path(os.path.realpath(target))
    cwd = Path.cwd()
    for candidate in {absolute, real}:
        if candidate == Path(candidate.anchor):
            raise OutputError(f"{option} {target}: the root folder; name a folder for the results")
        if _within(candidate, PACKAGE) or _within(PACKAGE, candidate):
            raise OutputError(
                f"{option} {target}: inside the installed mintorque package; name another place"
            )
        if _within(cwd, candidate):
            raise OutputError(
                f"{option} {target}: is the current folder or one of its parents; name a new folder"
            )
        for given in inputs:
            for path in {_absolute(given), Path(os.path.realpath(given))}:
                if _within(path, candidate):
                    raise OutputError(f"{option} {target}: holds the input {given}; name another folder")
    if target.is_symlink():
        raise OutputError(f"{option} {target}: is a symbolic link; name a folder, not a link")
    return absolute


def _shown(path: Path) -> str:
    """A path for a message: whole, or its start and end if it is long."""
    text = str(path)
    return text if len(text) <= 2 * SHOWN_PATH else f"{text[:SHOWN_PATH]}…{text[-SHOWN_PATH:]}"


def _check_length(target: Path, absolute: Path, option: str) -> None:
    """Refuse a path the system cannot name: a part longer than NAME_MAX, or a whole (with
    `PATH_ROOM` bytes for the names written in it and beside it) longer than PATH_MAX."""
    longest = _name_max(absolute.parent)
    for part in absolute.parts:
        size = len(os.fsencode(part))
        if size > longest:
            raise OutputError(
                f"{option} {_shown(target)}: path too long: a name of {size:,} bytes, longer than the "
                f"{longest} the file system allows (NAME_MAX)"
            )
    size = max(len(os.fsencode(target)), len(os.fsencode(absolute)))
    most = _path_max(absolute.parent) - 1
    if size + PATH_ROOM > most:
        raise OutputError(
            f"{option} {_shown(target)}: path too long: {size:,} bytes, longer than the {most - PATH_ROOM:,} "
            f"that leave {PATH_ROOM} for the names written in it (PATH_MAX is {most + 1:,})"
        )


def _check_loops(target: Path, absolute: Path, option: str) -> None:
    """Refuse a path that runs through a loop of symbolic links (or that cannot be looked up)."""
    try:
        os.stat(absolute)
    except (FileNotFoundError, NotADirectoryError):
        return  # a missing folder is made; a file on the way is `_probe_parent`'s message
    except OSError as error:
        if error.errno != errno.ELOOP:
            raise OutputError(f"{option} {_shown(target)}: cannot be looked up: {error.strerror}") from None
        culprit = absolute
        for depth in range(1, len(absolute.parts) + 1):
            prefix = Path(*absolute.parts[:depth])
            try:
                os.stat(prefix)
            except OSError as inner:
                if inner.errno == errno.ELOOP:
                    culprit = prefix
                    break
        raise OutputError(
            f"{option} {_shown(target)}: {_shown(culprit)} is a loop of symbolic links "
            "(too many levels of links); name another place"
        ) from None


def _path_max(folder: Path) -> int:
    """The longest path (bytes, with its terminating zero) of the system, where `folder` is."""
    while folder != folder.parent and not os.path.lexists(folder):
        folder = folder.parent
    try:
        return int(os.pathconf(folder, "PC_PATH_MAX"))
    except (OSError, ValueError):
        return 4096


def _name_max(folder: Path) -> int:
    """The longest file name (bytes) of the file system that holds `folder` (or its nearest parent)."""
    while folder != folder.parent and not os.path.lexists(folder):  # lexists never raises
        folder = folder.parent
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError):
        return 255


def _probe_parent(target: Path, option: str) -> None:
    """Refuse a target whose folder cannot be made or written, before any work is done."""
    ancestor = target.parent
    while not ancestor.exists() and not ancestor.is_symlink():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OutputError(f"{option} {target}: {ancestor} is a file, not a folder")
    try:
        probe = tempfile.mkdtemp(prefix=".mintorque-probe-", dir=ancestor)
    except OSError as error:
        raise OutputError(f"{option} {target}: cannot write in {ancestor}: {error.strerror}") from None
    os.rmdir(probe)


def listed_files(path: Path) -> list[Path] | None:
    """The files a results folder's manifest lists, as paths relative to it; None unless `path`
    carries a manifest mintorque wrote (its mark, and `files`: a list of relative paths that stay
    inside the folder)."""
    try:
        doc = json.loads(read_input(path / MANIFEST, "a manifest", MANIFEST_BYTES))
    except (ConfigError, ValueError, RecursionError):
        return None
    if not isinstance(doc, dict) or doc.get(MANIFEST_KEY) != 1:
        return None
    files = doc.get("files")
    if not isinstance(files, list) or len(files) > MAX_LISTED:
        return None
    listed = []
    for name in files:
        if not isinstance(name, str) or "\\" in name or "\0" in name:
            return None
        parts = PurePosixPath(name).parts
        if not parts or name.startswith("/") or any(part in ("", ".", "..") for part in parts):
            return None
        listed.append(Path(*parts))
    return listed


def is_results_folder(path: Path) -> bool:
    """Whether `path` is a folder mintorque wrote: it carries a manifest that lists its files."""
    return listed_files(path) is not None


def check_results_folder(target: Path, inputs: Sequence[Path] = (), option: str = "--out") -> Path:
    """Raise OutputError (one line) unless `target` may be replaced by a results folder."""
    absolute = _check_place(target, option, inputs)
    if absolute.exists():
        if not absolute.is_dir():
            raise OutputError(f"{option} {target}: is a file; name a folder for the results")
        if any(absolute.iterdir()) and not is_results_folder(absolute):
            raise OutputError(
                f"{option} {target}: a folder that mintorque did not write (no {MANIFEST}); "
                "name a new or empty folder"
            )
    _probe_parent(absolute, option)
    return absolute


def check_new_folder(target: Path, inputs: Sequence[Path] = (), option: str = "--out") -> Path:
    """Raise OutputError unless `target` is a place for a folder that is added to, never replaced
    (a sweep's dataset): missing, or a folder; whether it is the right one is its owner's check."""
    absolute = _check_place(target, option, inputs)
    if absolute.exists() and not absolute.is_dir():
        raise OutputError(f"{option} {target}: is a file; name a folder")
    _probe_parent(absolute, option)
    return absolute


@contextlib.contextmanager
def _no_interrupt() -> Iterator[None]:
    """Hold Ctrl-C and SIGTERM back for the few renames that swap folders, so that none is left half done."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _made_parents(folder: Path) -> list[Path]:
    """Create the missing parents of `folder`; return them, deepest first."""
    missing = []
    parent = folder.parent
    while not parent.exists():
        missing.append(parent)
        parent = parent.parent
    folder.parent.mkdir(parents=True, exist_ok=True)
    return missing


def _remove_empty(folders: Sequence[Path]) -> None:
    for folder in folders:
        with contextlib.suppress(OSError):
            folder.rmdir()


def _stale(folder: Path) -> None:
    """Remove what an earlier process that was killed (SIGKILL, a crash) left beside its target:
    the hidden folders and files named after a process that no longer runs."""
    try:
        names = [entry.name for entry in os.scandir(folder)]
    except OSError:
        return
    for name in names:
        match = _HIDDEN.fullmatch(name)
        if match is None or int(match.group(2)) == os.getpid() or _running(int(match.group(2))):
            continue
        path = folder / name
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):
                path.unlink()


#: the hidden names beside a target: TMP_PREFIX or OLD_PREFIX, the writing process's id, a random tail
_HIDDEN = re.compile(r"\.mintorque-(tmp|old)-(\d{1,10})-[A-Za-z0-9_]+")


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True
    return True


def _hidden(prefix: str) -> str:
    return f"{prefix}{os.getpid()}-"


def _unsafe(root: Path, relative: Path) -> bool:
    """Whether a folder on the way from `root` to `root/relative` is a symbolic link or not a folder
    (a write there would land outside the results folder, or fail)."""
    folder = root
    for part in relative.parts[:-1]:
        folder = folder / part
        if os.path.lexists(folder) and (folder.is_symlink() or not folder.is_dir()):
            return True
    return False


def _own_files(absolute: Path) -> set[Path]:
    """The files of a results folder that its manifest lists and that are still regular files
    inside it (one the user replaced by a link or a folder is no longer its)."""
    own = set()
    for relative in listed_files(absolute) or []:
        path = absolute / relative
        if not _unsafe(absolute, relative) and path.is_file() and not path.is_symlink():
            own.add(relative)
    return own


def _files(folder: Path) -> list[Path]:
    """The regular files under `folder`, relative to it."""
    return sorted(p.relative_to(folder) for p in folder.rglob("*") if p.is_file() and not p.is_symlink())


def _write_manifest(folder: Path, doc: dict[str, Any]) -> None:
    fd, name = tempfile.mkstemp(prefix=_hidden(TMP_PREFIX), dir=folder)
    with os.fdopen(fd, "w") as handle:
        handle.write(json.dumps(doc, indent=1) + "\n")
    os.chmod(name, 0o666 & ~_umask())
    os.replace(name, folder / MANIFEST)


def _merge(tmp: Path, absolute: Path, target: Path, doc: dict[str, Any]) -> None:
    """Replace the files of results folder `absolute` that its manifest lists by the new ones in
    `tmp`; everything else in it (a user's file, another command's results, a dataset) stays. The
    manifest first lists both, so that an interrupted merge leaves every file of ours listed."""
    own, new = _own_files(absolute), [Path(name) for name in doc["files"]]
    for relative in new:
        if _unsafe(absolute, relative) or (os.path.lexists(absolute / relative) and relative not in own):
            raise OutputError(
                f"--out {target}: holds {absolute / relative}, which mintorque did not write; "
                "move it or name another folder"
            )
    old = Path(tempfile.mkdtemp(prefix=_hidden(OLD_PREFIX), dir=absolute.parent))
    with _no_interrupt():
        both = sorted({str(p) for p in own} | set(doc["files"]))
        _write_manifest(absolute, {**doc, "files": both})
        for relative in sorted(own):
            (old / relative).parent.mkdir(parents=True, exist_ok=True)
            (absolute / relative).rename(old / relative)
        for relative in new:
            (absolute / relative).parent.mkdir(parents=True, exist_ok=True)
            (tmp / relative).rename(absolute / relative)
        os.replace(tmp / MANIFEST, absolute / MANIFEST)
        # the folders that held only files of ours, now empty, go (deepest first)
        for folder in sorted({p.parent for p in own} - {Path(".")}, key=lambda p: -len(p.parts)):
            for parent in (folder, *folder.parents[:-1]):
                with contextlib.suppress(OSError):
                    (absolute / parent).rmdir()
    shutil.rmtree(old, ignore_errors=True)
    shutil.rmtree(tmp, ignore_errors=True)


def _swap(tmp: Path, absolute: Path, target: Path, doc: dict[str, Any]) -> None:
    """Put the new results folder `tmp` in the place of `absolute`: with two renames where the old
    folder holds only files of ours (or nothing), file by file otherwise (`_merge`)."""
    if os.path.lexists(absolute):
        own = _own_files(absolute)
        listed = {absolute / p for p in own} | {absolute / MANIFEST}
        parents = {absolute / q for p in own for q in p.parents if q != Path(".")}
        everything = set(absolute.rglob("*"))
        if not everything <= listed | parents:
            _merge(tmp, absolute, target, doc)
            return
    with _no_interrupt():
        old = None
        if os.path.lexists(absolute):
            old = Path(tempfile.mkdtemp(prefix=_hidden(OLD_PREFIX), dir=absolute.parent))
            absolute.rename(old / absolute.name)
        tmp.rename(absolute)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def results_folder(
    target: Path, manifest: dict[str, Any] | None = None, inputs: Sequence[Path] = ()
) -> Iterator[Path]:
    """Yield a new folder beside `target`; on success it gets the manifest and takes the place of
    the files the old one listed (`_swap`): a file or folder in `target` that mintorque did not
    write stays.

    On any error (or Ctrl-C) the new folder is removed, so are the parents made for it, and
    `target` is left as it was. `target` is checked first (`check_results_folder`).
    """
    absolute = check_results_folder(Path(target), inputs)
    made = _made_parents(absolute)
    _stale(absolute.parent)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=_hidden(TMP_PREFIX), dir=absolute.parent))
    except OSError as error:
        _remove_empty(made)
        raise OutputError(f"--out {target}: cannot write in {absolute.parent}: {error.strerror}") from None
    try:
        tmp.chmod(0o777 & ~_umask())
        yield tmp
        doc = {MANIFEST_KEY: 1, **(manifest or {}), "files": [p.as_posix() for p in _files(tmp)]}
        _write_manifest(tmp, doc)
        # the target is checked again: it may have changed while the results were computed
        check_results_folder(Path(target), inputs)
        _swap(tmp, absolute, target, doc)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        _remove_empty(made)
        raise


def is_own_png(path: Path) -> bool:
    """Whether the file is a PNG that mintorque wrote (its Software text chunk says so)."""
    try:
        from PIL import Image

        with Image.open(path) as image:
            return image.format == "PNG" and image.info.get("Software") == PNG_SOFTWARE
    except Exception:  # anything that is not a readable PNG is not ours
        return False


def check_output_file(
    target: Path, ours: Callable[[Path], bool], inputs: Sequence[Path] = (), option: str = "--out"
) -> Path:
    """Raise OutputError unless `target` is missing or a file that `ours` recognises."""
    absolute = _check_place(target, option, inputs)
    if absolute.exists():
        if absolute.is_dir():
            raise OutputError(f"{option} {target}: is a folder; name a file")
        if not ours(absolute):
            raise OutputError(f"{option} {target}: a file that mintorque did not write; name a new file")
    _probe_parent(absolute, option)
    return absolute


def write_file(
    target: Path, write: Callable[[Path], None], ours: Callable[[Path], bool], inputs: Sequence[Path] = ()
) -> None:
    """Write a file through `write(tmp)` beside `target`, then rename it in one step."""
    absolute = check_output_file(Path(target), ours, inputs)
    made = _made_parents(absolute)
    _stale(absolute.parent)
    fd, name = tempfile.mkstemp(prefix=_hidden(TMP_PREFIX), dir=absolute.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        write(tmp)
        tmp.chmod(0o666 & ~_umask())
        check_output_file(Path(target), ours, inputs)
        with _no_interrupt():
            os.replace(tmp, absolute)
    except BaseException:
        tmp.unlink(missing_ok=True)
        _remove_empty(made)
        raise
