"""The command line: its outputs, and one clear line with exit status 2 for every bad input."""

from __future__ import annotations

import csv
import io
import os
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from mintorque.cli import run

GOOD = """
[robot]
links = 3
[task]
path = "short"
[control]
method = "MTIWN"
damping = 10.0
"""


def write(tmp_path: Path, text: str, name: str = "exp.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_methods(capsys: pytest.CaptureFixture[str]) -> None:
    assert run(["methods"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [line.split()[0] for line in lines] == [
        "MTN",
        "MTIWN",
        "MTSIWN",
        "MBP",
        "MBIWP",
        "MBSIWP",
        "MTNB",
        "MBPB",
        "PTR",
        "RH",
    ]
    assert "W = W_B = diag(1 / (τmax − τmin)²)" in lines[-3] and "receding horizon" in lines[-1]
    assert "over τ_k within the torque limits" in lines[-2]


@pytest.mark.slow  # a second or more
def test_simulate_writes_every_output(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert run(["simulate", str(write(tmp_path, GOOD)), "--out", str(out)]) == 0
    for name in ("metrics.csv", "series.csv", "index.html", "norms.png", "joints.png", "motion.png"):
        assert (out / name).stat().st_size > 0, name
    (row,) = list(csv.DictReader((out / "metrics.csv").open()))
    assert (row["path"], row["method"], float(row["damping"]), int(row["preview"])) == (
        "short",
        "MTIWN",
        10.0,
        0,
    )
    for column in (
        "peak_torque_norm",
        "torque_norm_sq_integral",
        "impulse",
        "work",
        "peak_joint_speed",
        "final_joint_speed",
        "peak_tracking_error",
        "peak_torque_j1",
        "peak_torque_j2",
        "peak_torque_j3",
        "diverged",
    ):
        assert column in row
    assert float(row["peak_tracking_error"]) < 1e-3
    series = (out / "series.csv").read_text().splitlines()
    assert series[0].startswith("t,q1,q2,q3,qd1") and len(series) == 1 + 895
    assert "MTIWN" in capsys.readouterr().out


@pytest.mark.slow  # a second or more
def test_simulate_a_line_with_a_five_link_arm(tmp_path: Path) -> None:
    text = """
[robot]
links = 5
mass = [5, 4, 3, 2, 1]
length = 0.6
q0_deg = [10, 30, 30, 30, 30]
[task]
path = "line"
direction = [-1.0, 0.2]
length = 0.4
accel = 1.0
[control]
method = "MBIWP"
preview = 50
"""
    out = tmp_path / "five"
    assert run(["simulate", str(write(tmp_path, text)), "--out", str(out)]) == 0
    (row,) = list(csv.DictReader((out / "metrics.csv").open()))
    assert row["path"] == "line" and row["preview"] == "50" and "peak_torque_j5" in row


BAD = {
    "unknown scheme": ("[control]\nmethod = 'MXX'\n", "unknown scheme 'MXX' (known: MTN, MTIWN"),
    "unknown key": ("[control]\nmethd = 'MBP'\n", "unknown key 'methd' (known: method"),
    "unknown section": (
        "[contrl]\nmethod = 'MBP'\n",
        "unknown key 'contrl' at the top level (known: robot, task, control)",
    ),
    "wrong type": ("[control]\ndamping = 'lots'\n", "control.damping"),
    "ts zero": ("[control]\nts = 0.0\n", "control.ts: must be positive"),
    "ts negative": ("[control]\nts = -0.001\n", "control.ts: must be positive"),
    "p below one": ("[control]\npreview = 0\n", "control.preview: must be ≥ 1, got 0"),
    "p not integer": ("[control]\npreview = 2.5\n", "control.preview"),
    "negative gain": ("[control]\nkp = -1.0\n", "control.kp: must be non-negative"),
    "negative damping": ("[control]\ndamping = -10.0\n", "control.damping: must be non-negative"),
    "negative mass": ("[robot]\nmass = -1.0\n", "robot.mass: must be positive, got -1.0"),
    "zero length": ("[robot]\nlength = [1.0, 0.0, 1.0]\n", "robot.length: must be positive, got 0.0"),
    "non-finite": ("[robot]\nmass = nan\n", "robot.mass"),
    "infinite gain": ("[control]\nkd = inf\n", "control.kd"),
    "out of reach": ("[task]\npath = 'line'\nlength = 3.0\n", "leaves the reachable workspace"),
    "singular start": ("[robot]\nq0_deg = [0.0, 0.0, 0.0]\n", "Jacobian loses rank"),
    "wrong q0 size": ("[robot]\nq0_deg = [0.0, 90.0]\n", "needs 3 angles"),
    "seed path with length": ("[task]\npath = 'long'\nlength = 1.0\n", "only for path = 'line'"),
    "bad path": ("[task]\npath = 'zigzag'\n", "task.path"),
    "not toml": ("[control\nmethod = 'MBP'\n", "not valid TOML"),
    "bad weights": ("[control]\nweights = [1.0, 0.0]\n", "control.weights"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_experiment(case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text, expected = BAD[case]
    out = tmp_path / "out"
    assert run(["simulate", str(write(tmp_path, text)), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert expected in err, err
    assert "Traceback" not in err
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["exp.toml"]  # nothing half-written


def test_missing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run(["simulate", str(tmp_path / "nope.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nope.toml: no such file" in err


def test_usage_errors_are_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert run(["simulate"]) == 2
    assert run(["frobnicate"]) == 2
    assert run(["reproduce", "--bogus"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 3 and all(line.startswith("mintorque: error:") for line in lines)


@pytest.mark.slow  # a second or more
def test_bad_input_keeps_previous_results(tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert run(["simulate", str(write(tmp_path, GOOD)), "--out", str(out)]) == 0
    before = sorted(p.name for p in out.iterdir())
    bad = write(tmp_path, "[control]\nmethod = 'nope'\n", "bad.toml")
    assert run(["simulate", str(bad), "--out", str(out)]) == 2
    assert sorted(p.name for p in out.iterdir()) == before


@pytest.mark.slow  # a second or more
def test_installed_entry_point(tmp_path: Path) -> None:
    """The real executable: exit status 2 and a single line, no traceback."""
    exe = Path(sys.executable).parent / "mintorque"
    result = subprocess.run(
        [str(exe), "simulate", str(write(tmp_path, "[control]\nts = 0\n"))],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "control.ts" in result.stderr


@pytest.mark.slow
def test_reproduce(tmp_path: Path) -> None:
    out = tmp_path / "results"
    assert run(["reproduce", "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert len(rows) == 58  # 8 schemes × 2 paths × 2 dampings, 16 bounded, PTR on both paths, 8 optima
    # PTR: within the paper's limits and on the line at every sample of both paths, no cost ratio
    ptr = [r for r in rows if r["method"] == "PTR"]
    assert {r["path"] for r in ptr} == {"long", "short"}
    for r in ptr:
        assert float(r["peak_torque_ratio"]) <= 1 + 1e-9 and r["diverged"] == "False"
        assert int(r["relaxed_steps"]) == 0 and float(r["peak_tracking_error"]) < 1e-5
        assert r["cost_ratio"] == ""
    rows = [r for r in rows if r["method"] != "PTR"]
    optima = [r for r in rows if r["method"] == "OPT"]
    assert {(r["path"], r["weighting"]) for r in optima} == {
        (p, w) for p in ("long", "short") for w in ("I", "Minv", "Minv2", "B")
    }
    assert all(
        r["ipopt_status"] == "Solve_Succeeded" and float(r["constraint_violation"]) < 1e-8 for r in optima
    )
    # every local run is feasible for the optimum of its own weighting: none does better
    assert min(float(r["cost_ratio"]) for r in rows) >= 1 - 1e-9
    assert (
        float(
            next(r for r in rows if (r["path"], r["method"], r["damping"]) == ("long", "MTN", "0.0"))[
                "cost_ratio"
            ]
        )
        > 3
    )
    rows = [r for r in rows if r["method"] != "OPT"]
    bounded = [r for r in rows if r["bounded"] == "True"]
    assert len(bounded) == 16 and all(float(r["peak_torque_j2"]) <= 24 + 1e-6 for r in bounded)
    # the long path's bounded runs keep every limit; the seed's six keep the line (no step relaxed),
    # the torque-range weighted pair has driven the arm where the limits cannot hold it
    for r in bounded:
        assert float(r["peak_speed_ratio"]) <= 1 + 1e-9 and float(r["peak_torque_ratio"]) <= 1 + 1e-9
        assert float(r["min_position_margin"]) >= -1e-9
        ranged = r["method"] in ("MTNB", "MBPB")
        assert (int(r["relaxed_steps"]) > 0) == ranged
        assert (float(r["peak_tracking_error"]) < 1e-3) != ranged
    free = [r for r in rows if r["bounded"] == "False" and r["path"] == "long"]
    assert all(
        r["peak_speed_ratio"] == r["min_position_margin"] == "" for r in free
    )  # the seed's arm has none
    rows = [r for r in rows if r["bounded"] == "False"]
    assert {(r["path"], r["damping"]) for r in rows} == {
        ("long", "0.0"),
        ("long", "10.0"),
        ("short", "0.0"),
        ("short", "10.0"),
    }
    for path in ("long", "short"):
        for name in ("norms", "joints", "motion", "work_impulse"):
            for suffix in ("", "_damped"):
                assert (out / path / f"{name}{suffix}.png").stat().st_size > 10_000
        assert (out / path / "damping.png").exists() and (out / path / "range.png").exists()
    for name in ("bounded", "bounded_damped", "speeds", "speeds_damped"):
        assert (out / "long" / f"{name}.png").exists()
    assert len(list((out / "series").glob("*.csv"))) == 58
    assert all((out / path / "limits.png").stat().st_size > 10_000 for path in ("long", "short"))
    page = (out / "index.html").read_text()
    assert (out / "long" / "motion.gif").exists() and not (out / "short" / "motion.gif").exists()
    assert (
        page.count("<img") == 27
        and "MBSIWP" in page
        and "PTR" in page
        and "MTNB" in page
        and "OPT M⁻¹" in page
    )
    assert "<h1>mintorque: the seed reproduced</h1>" in page
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary folder left


@pytest.mark.slow  # a second or more
def test_optimal(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    exp = write(tmp_path, '[task]\npath = "short"\n[control]\nmethod = "MTIWN"\nts = 0.005\n')
    out = tmp_path / "opt"
    assert run(["optimal", str(exp), "--out", str(out)]) == 0
    (row,) = list(csv.DictReader((out / "metrics.csv").open()))
    assert row["method"] == "OPT" and row["weighting"] == "Minv" and row["ipopt_status"] == "Solve_Succeeded"
    assert float(row["constraint_violation"]) < 1e-8
    assert (out / "series.csv").exists() and (out / "norms.png").exists()
    assert "Solve_Succeeded" in capsys.readouterr().err


@pytest.mark.slow  # a second or more
def test_optimal_that_fails_writes_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    exp = write(tmp_path, '[task]\npath = "short"\n[control]\nts = 0.005\n')
    out = tmp_path / "opt"
    assert run(["optimal", str(exp), "--rest", "--max-iter", "1", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "none of" in err and "converged" in err
    assert not out.exists()
    assert run(["optimal", str(exp), "--weight", "Mfoo"]) == 2


def _entry_with(monkeypatch: pytest.MonkeyPatch, work: Callable[[], int], err: io.StringIO) -> int:
    """The console script's exit status with `work` in place of the commands, its stderr in `err`
    (the process's signal handlers restored after)."""
    import mintorque.cli
    from mintorque import entry

    monkeypatch.setattr(mintorque.cli, "run", work)
    monkeypatch.setattr("sys.stderr", err)
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        return entry.status()
    finally:
        for s, handler in handlers.items():
            signal.signal(s, handler)


def _signal_self(signum: int) -> None:
    """Send this process `signum`; its Python handler runs between two bytecodes, within the loop."""
    os.kill(os.getpid(), signum)
    for _ in range(1000):
        pass


def test_a_ctrl_c_that_lands_again_while_the_work_unwinds_is_absorbed(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Only the first SIGINT of a process raises: one sent to the whole process group can land
    again while a sweep reports the first and stops its workers, and must not raise anew there
    (nor leave the interpreter to die of it)."""
    seen = []

    def interrupted_twice() -> int:
        try:
            _signal_self(signal.SIGINT)
        except KeyboardInterrupt:
            seen.append("first")
        _signal_self(signal.SIGINT)  # the late one, while the command cleans up
        seen.append("cleaned up")
        return 130

    err = io.StringIO()
    assert _entry_with(monkeypatch, interrupted_twice, err) == 130
    assert seen == ["first", "cleaned up"] and err.getvalue() == ""


def test_a_sigterm_after_a_ctrl_c_still_ends_a_clean_up_that_hangs(monkeypatch: pytest.MonkeyPatch) -> None:
    from mintorque import entry

    def hangs_after_ctrl_c() -> int:
        try:
            _signal_self(signal.SIGINT)
        except KeyboardInterrupt:
            _signal_self(signal.SIGTERM)  # the user's kill, as the clean-up hangs
        return 130

    err = io.StringIO()
    assert _entry_with(monkeypatch, hangs_after_ctrl_c, err) == 143
    assert err.getvalue() == entry.TERMINATED


def test_a_second_ctrl_c_while_the_first_is_reported_still_exits_130(monkeypatch: pytest.MonkeyPatch) -> None:
    """A Ctrl-C sent to the whole process group can land again while the first one is reported:
    the exit status stays 130 (the interpreter is not left to die of the signal), with no traceback."""
    from mintorque import entry

    def interrupted() -> int:
        raise KeyboardInterrupt

    class Stderr(io.StringIO):
        def write(self, text: str) -> int:
            if not self.getvalue():
                super().write(text)
                raise KeyboardInterrupt  # the second Ctrl-C, as the first is reported
            return super().write(text)

    err = Stderr()
    assert _entry_with(monkeypatch, interrupted, err) == 130
    assert err.getvalue() == entry.INTERRUPTED


_LEAVE = """
import atexit, sys, threading, time
from pathlib import Path
from mintorque.entry import leave
atexit.register(lambda: print("exit handler ran"))
if sys.argv[1] == "thread":
    threading.Thread(target=lambda: (time.sleep(0.3), Path(sys.argv[2]).write_text("done"))).start()
print("still in the buffer", end=" ")
leave(3)
"""


@pytest.mark.parametrize("watch", ["none", "thread", "profiled"])
def test_the_process_ends_with_its_handlers_run_its_output_flushed_and_its_threads_done(
    watch: str, tmp_path: Path
) -> None:
    """`leave` skips only the interpreter's teardown: what an exit handler writes, what is still
    buffered and what a running thread finishes all reach their place, with the command's status;
    with a profiler attached the exit is the ordinary one."""
    mark, script = tmp_path / "mark", tmp_path / "leave.py"
    script.write_text(_LEAVE)
    profiler = ["-m", "cProfile", "-o", str(mark)] if watch == "profiled" else []  # writes after the script
    done = subprocess.run(
        [sys.executable, *profiler, str(script), watch, str(mark)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == (0 if watch == "profiled" else 3), done.stderr  # cProfile ends with 0
    assert done.stdout == "still in the buffer exit handler ran\n"
    assert mark.exists() == (watch != "none") and done.stderr == ""


def test_a_reader_that_goes_away_ends_the_command_quietly_with_status_1() -> None:
    """`mintorque methods | head -1`: the pipe broken by the reader is no error of the program."""
    script = os.path.join(os.path.dirname(sys.executable), "mintorque")
    read, write = os.pipe()
    os.close(read)  # the reader gone before the first line
    try:
        done = subprocess.run(
            [script, "methods"], stdout=write, stderr=subprocess.PIPE, text=True, timeout=60
        )
    finally:
        os.close(write)
    assert (done.returncode, done.stderr) == (1, "")


def test_a_command_started_with_its_output_closed_ends_without_a_traceback() -> None:
    """`mintorque methods >&-`: Python starts with no standard output; there is nothing to flush."""
    script = os.path.join(os.path.dirname(sys.executable), "mintorque")
    done = subprocess.run(["sh", "-c", f"'{script}' methods >&-"], capture_output=True, text=True, timeout=60)
    assert (done.returncode, done.stderr) == (0, "")


def test_a_broken_pipe_that_is_not_the_output_is_an_internal_error(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A broken pipe of a socket or a child, with standard output well: an error like any other."""
    import mintorque.cli

    def broken(*args: object) -> None:
        raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(mintorque.cli.main, "invoke", broken)
    assert run(["methods"]) == 1
    assert "internal error: BrokenPipeError" in capsys.readouterr().err
