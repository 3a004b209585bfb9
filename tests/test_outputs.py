"""What a results folder may replace: only the files its manifest lists. Everything else in it (a
user's file, another command's results, a sweep's dataset) stays, and nothing outside it is
touched: not the installed package, not `runs` itself, not what a killed run left behind."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from tests.test_reliability import SHORT, cli, snapshot, write

from mintorque.files import MANIFEST, OutputError, is_results_folder, results_folder, write_file
from mintorque.schemes.window import is_policy_file


def _results(target: Path, files: dict[str, str], command: str = "test") -> None:
    """Write a results folder of `files` (relative name: text) at `target`."""
    with results_folder(target, {"command": command}) as tmp:
        for name, text in files.items():
            (tmp / name).parent.mkdir(parents=True, exist_ok=True)
            (tmp / name).write_text(text)


def _manifest(folder: Path) -> dict:
    return json.loads((folder / MANIFEST).read_text())


def test_a_rerun_replaces_its_own_files_and_keeps_everything_else(tmp_path: Path) -> None:
    out = tmp_path / "results"
    _results(out, {"metrics.csv": "old", "long/joints.png": "old", "gone/only.txt": "old"})
    (out / "notes.txt").write_text("mine")  # a user's file
    _results(out / "preview", {"table.csv": "preview"}, "evaluate-preview")  # another command's results
    (out / "long" / "mine.txt").write_text("mine too")  # a user's file in a folder of ours
    (out / "dataset").mkdir()
    (out / "dataset" / "chunk-0.parquet").write_text("rows")
    _results(out, {"metrics.csv": "new", "long/joints.png": "new"})
    assert (out / "metrics.csv").read_text() == "new" and (out / "long" / "joints.png").read_text() == "new"
    assert not (out / "gone").exists()  # a file of the old run the new one did not write, and its folder
    assert (out / "notes.txt").read_text() == "mine" and (out / "long" / "mine.txt").read_text() == "mine too"
    assert (out / "preview" / "table.csv").read_text() == "preview" and is_results_folder(out / "preview")
    assert (out / "dataset" / "chunk-0.parquet").read_text() == "rows"
    assert sorted(_manifest(out)["files"]) == ["long/joints.png", "metrics.csv"]
    assert [p.name for p in tmp_path.iterdir()] == ["results"]  # nothing hidden left beside it


def test_a_folder_of_only_our_files_is_swapped_whole(tmp_path: Path) -> None:
    out = tmp_path / "results"
    _results(out, {"a.csv": "old", "sub/b.png": "old"})
    _results(out, {"a.csv": "new"})
    assert snapshot(out).keys() == {"a.csv", MANIFEST}
    assert [p.name for p in tmp_path.iterdir()] == ["results"]


def test_a_users_file_where_a_result_goes_is_refused_and_nothing_changes(tmp_path: Path) -> None:
    out = tmp_path / "results"
    _results(out, {"metrics.csv": "old"})
    (out / "table.csv").write_text("mine")  # not listed: the user's
    before = snapshot(tmp_path)
    with pytest.raises(OutputError, match="did not write"):
        _results(out, {"metrics.csv": "new", "table.csv": "new"})
    assert snapshot(tmp_path) == before


def test_a_link_inside_a_results_folder_is_never_written_through(tmp_path: Path) -> None:
    out, elsewhere = tmp_path / "results", tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "joints.png").write_text("mine")
    _results(out, {"metrics.csv": "old", "long/joints.png": "old"})
    (out / "long" / "joints.png").unlink()
    (out / "long").rmdir()
    (out / "long").symlink_to(elsewhere)
    before = snapshot(tmp_path)
    with pytest.raises(OutputError, match="did not write"):
        _results(out, {"metrics.csv": "new", "long/joints.png": "new"})
    assert snapshot(tmp_path) == before and (elsewhere / "joints.png").read_text() == "mine"


@pytest.mark.parametrize(
    "manifest",
    [
        {"mintorque_results": 1},  # no list of files
        {"mintorque_results": 1, "files": ["../notes.txt"]},
        {"mintorque_results": 1, "files": ["/etc/passwd"]},
        {"mintorque_results": 1, "files": [3]},
        {"mintorque_results": 1, "files": "metrics.csv"},
        {"mintorque_results": 2, "files": []},
        [1, 2],
    ],
)
def test_a_manifest_mintorque_did_not_write_marks_no_results_folder(manifest: object, tmp_path: Path) -> None:
    out = tmp_path / "results"
    out.mkdir()
    (out / MANIFEST).write_text(json.dumps(manifest))
    (out / "notes.txt").write_text("mine")
    (tmp_path / "notes.txt").write_text("mine, outside")
    before = snapshot(tmp_path)
    assert not is_results_folder(out)
    with pytest.raises(OutputError, match="did not write"):
        _results(out, {"metrics.csv": "new"})
    assert snapshot(tmp_path) == before


def test_a_huge_manifest_is_not_read(tmp_path: Path) -> None:
    out = tmp_path / "results"
    out.mkdir()
    with (out / MANIFEST).open("wb") as handle:
        handle.truncate(2**40)  # a sparse terabyte
    assert not is_results_folder(out)


def test_what_a_killed_run_left_beside_its_target_is_cleared(tmp_path: Path) -> None:
    ended = [sys.executable, "-c", "import os; print(os.getpid())"]
    pid = int(subprocess.run(ended, capture_output=True, text=True).stdout)  # a process that has ended
    left = tmp_path / f".mintorque-tmp-{pid}-abc123"
    left.mkdir()
    (left / "metrics.csv").write_text("half")
    (tmp_path / f".mintorque-old-{pid}-xyz_9").mkdir()
    alive = tmp_path / f".mintorque-tmp-{os.getppid()}-live"  # a running process's: kept
    alive.mkdir()
    other = tmp_path / ".mintorque-tmp-notes"  # not a name mintorque gives: kept
    other.write_text("mine")
    _results(tmp_path / "results", {"a.csv": "new"})
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["results", alive.name, other.name])


def test_nothing_is_written_inside_the_installed_package(tmp_path: Path) -> None:
    import mintorque

    package = Path(mintorque.__file__).parent
    shipped = package / "schemes" / "learned.json"
    before = shipped.read_bytes()
    with pytest.raises(OutputError, match="installed mintorque package"):
        write_file(shipped, lambda tmp: tmp.write_text("{}"), is_policy_file)
    with pytest.raises(OutputError, match="installed mintorque package"):
        _results(package / "results", {"a.csv": "x"})
    assert shipped.read_bytes() == before and not (package / "results").exists()
    status, said = cli(["train-preview", "--steps", "1", "--tasks", "1", "--out", str(shipped)])
    assert status == 2 and "installed mintorque package" in said and len(said.strip().splitlines()) == 1, said
    assert shipped.read_bytes() == before


@pytest.mark.parametrize("name", ["..toml", "...toml"])
def test_an_experiment_whose_name_is_no_folder_needs_out(name: str, tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    write(tmp_path, SHORT, name)
    _results(tmp_path / "runs" / "other", {"metrics.csv": "another experiment's"})
    before = snapshot(tmp_path)
    status, said = cli(["simulate", name, "--no-animation"])
    assert status == 2 and "give --out" in said and len(said.strip().splitlines()) == 1, said
    assert snapshot(tmp_path) == before


@pytest.mark.slow  # a few seconds: three runs
def test_simulate_keeps_a_nested_run_and_a_users_file(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    write(tmp_path, SHORT)
    args = ["simulate", "exp.toml", "--no-animation", "--out"]
    assert cli([*args, "R"])[0] == 0
    assert cli([*args, "R/nested_run"])[0] == 0
    (tmp_path / "R" / "notes.txt").write_text("mine")
    nested = snapshot(tmp_path / "R" / "nested_run")
    assert cli([*args, "R"])[0] == 0
    assert snapshot(tmp_path / "R" / "nested_run") == nested
    assert (tmp_path / "R" / "notes.txt").read_text() == "mine"
    assert "nested_run/metrics.csv" not in _manifest(tmp_path / "R")["files"]


#: `mintorque optimal` in a process whose every IPOPT solve gets the signal 0.3 s after it starts
_SIGNAL_IN_A_SOLVE = """
import os, signal, sys, threading
import casadi
real = casadi.nlpsol
SIGNAL = getattr(signal, sys.argv[1])

class Solver:
    def __init__(self, *args, **kwargs):
        self.solver = real(*args, **kwargs)
    def __call__(self, **kwargs):
        threading.Timer(0.3, os.kill, (os.getpid(), SIGNAL)).start()
        return self.solver(**kwargs)
    def stats(self):
        return self.solver.stats()

casadi.nlpsol = Solver
sys.argv = ["mintorque", *sys.argv[2:]]
from mintorque.entry import entry
entry()
"""


@pytest.mark.slow  # a few seconds: an optimum's start
@pytest.mark.parametrize(("name", "status"), [("SIGINT", 130), ("SIGTERM", 143)])
def test_a_signal_during_an_ipopt_solve_ends_the_command(name: str, status: int, tmp_path: Path) -> None:
    """CasADi swallows the KeyboardInterrupt raised inside IPOPT and returns a stopped solve: the
    command must still end with the signal's status, its previous results as they were."""
    file, out = write(tmp_path, '[task]\npath = "long"\n'), tmp_path / "out"
    _results(out, {"metrics.csv": "previous"}, "optimal")
    before = snapshot(tmp_path)
    done = subprocess.run(
        [sys.executable, "-c", _SIGNAL_IN_A_SOLVE, name, "optimal", str(file), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == status, done.stderr
    assert done.stderr.strip().splitlines()[-1].startswith("mintorque: "), done.stderr
    assert "Traceback" not in done.stderr, done.stderr
    assert snapshot(tmp_path) == before
