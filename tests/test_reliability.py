"""What a careless or hostile user can do: bad files, absurd sizes, --out over their own files,
Ctrl-C at any moment. Every answer is exit 0, 2 (one line, nothing written), 1 (one line) or
130, never a traceback, and nothing the user owns is touched."""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from mintorque.cli import run
from mintorque.exceptions import ConfigError
from mintorque.experiment import build, load, parse_config
from mintorque.files import MANIFEST, read_input
from mintorque.input_limits import MAX_SAMPLES
from mintorque.robots.urdf import load_urdf
from mintorque.runner import compiled_simulator, reference_simulator
from mintorque.sweeps.spec import parse_sweep
from mintorque.sweeps.store import chunk_name, done_chunks

SHORT = '[task]\npath = "short"\n'


def cli(args: list[str]) -> tuple[int, str]:
    """Run the command line in this process; its status and what it wrote on stderr and stdout."""
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        status = run(args)
    return status, err.getvalue() + out.getvalue()


def write(folder: Path, text: str, name: str = "exp.toml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under `folder`, byte for byte (folders as empty entries)."""
    return {
        str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else b"")
        for p in sorted(folder.rglob("*"))
    }


# ---------------------------------------------------------------------------- random experiment files


def toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    return "[" + ", ".join(toml_value(v) for v in value) + "]"


KEYS = {
    "robot": [
        "model",
        "links",
        "mass",
        "length",
        "com",
        "inertia",
        "gravity",
        "q0_deg",
        "torque_limits",
        "urdf",
        "frame",
        "lock",
        "space",
        "float",
        "int",
    ],
    "task": ["path", "direction", "length", "accel", "list"],
    "control": [
        "method",
        "preview",
        "damping",
        "weights",
        "kp",
        "kd",
        "ts",
        "hold",
        "plant",
        "substeps",
        "gravity_compensation",
        "bounded",
        "str",
    ],
}
ODD_NUMBERS = [
    math.nan,
    math.inf,
    -math.inf,
    1e308,
    -1e308,
    1e-320,
    0.0,
    -1.0,
    1e150,
    10**20,
    2**63,
    -(2**70),
]
SCALARS = st.one_of(
    st.sampled_from(ODD_NUMBERS),
    st.floats(-1e3, 1e3),
    st.integers(-(2**70), 2**70),
    st.sampled_from(
        ["MBP", "MTN", "adaptive", "learned", "line", "long", "planar", "urdf", "mujoco", "", "x"]
    ),
    st.booleans(),
)
VALUES = st.one_of(SCALARS, st.lists(SCALARS, max_size=8))


@st.composite
def experiment_files(draw: st.DrawFn) -> str:
    lines = []
    for section, keys in KEYS.items():
        chosen = draw(st.lists(st.sampled_from(keys), unique=True, max_size=4))
        if not chosen:
            continue
        lines.append(f"[{section}]")
        lines.extend(f"{key} = {toml_value(draw(VALUES))}" for key in chosen)
    if draw(st.booleans()):
        lines.insert(0, f"{draw(st.sampled_from(['int', 'float', 'robot', 'x']))} = 1")
    return "\n".join(lines) + "\n"


@pytest.mark.slow  # a second or more
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=experiment_files())
@example(text=SHORT)  # files that run, so that the successful path is always taken too
@example(text=SHORT + "[control]\nkp = 1e150\nweights = [1e-320, 1.0]\n")
@example(text=SHORT + "[robot]\nmass = 1e-300\n")
def test_random_experiment_files_never_crash(text: str, tmp_path_factory: pytest.TempPathFactory) -> None:
    folder = tmp_path_factory.mktemp("random")
    file, out = write(folder, text), folder / "out"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a successful run prints no warnings
        status, said = cli(["simulate", str(file), "--out", str(out)])
    assert status in (0, 2), said
    assert "Traceback" not in said and "Warning" not in said, said
    if status == 2:
        assert len(said.strip().splitlines()) == 1, said
        assert [p.name for p in folder.iterdir()] == ["exp.toml"]  # nothing written
    else:
        assert (out / "metrics.csv").exists() and (out / MANIFEST).exists()


# ---------------------------------------------------------------------------- sizes and magnitudes


LIMITS = {
    "ts 1e-9": ("[control]\nts = 1e-9\n", "the limit is 2,000,000"),
    "ts 1e-320": ("[control]\nts = 1e-320\n", "the limit is 2,000,000"),
    "hold 1e9": ("[control]\nhold = 1e9\n", "control.hold: the run would have"),
    "hold 1e308": ("[control]\nhold = 1e308\n", "control.hold: must be ≤ 1e+150, got 1e+308"),
    "accel 1e-300": (SHORT.replace('"short"', '"line"') + "accel = 1e-300\n", "the limit is 2,000,000"),
    "links": ("[robot]\nlinks = 1000000\n", "robot.links: must be ≤ 100, got 1000000"),
    "preview": ("[control]\npreview = 99999999999999999999\n", "control.preview: must be ≤ 1,000,000"),
    "substeps": ('[control]\nplant = "mujoco"\nsubsteps = 1000000000\n', "control.substeps: must be ≤ 1,000"),
    "plant steps": (
        '[control]\nplant = "mujoco"\nsubsteps = 1000\nhold = 1000.0\n',
        "engine steps; the limit",
    ),
    "mass": ("[robot]\nmass = 1e308\n", "robot.mass: must be ≤ 1e+150"),
    "damping": ("[control]\ndamping = 1e308\n", "control.damping: must be ≤ 1e+150"),
    "kp": ("[control]\nkp = 1e308\n", "control.kp: must be ≤ 1e+150"),
    "direction": ('[task]\npath = "line"\ndirection = [1e308, 1e308]\n', "task.direction: must be ≤ 1e+150"),
    "zero direction": ('[task]\npath = "line"\ndirection = [0.0, -0.0]\n', "must be a non-zero vector"),
    "long list": (
        "[robot]\nq0_deg = [" + ", ".join(["1.0"] * 101) + "]\n",
        "robot.q0_deg: at most 100 values",
    ),
    "type key top": ("int = 1\n", "int: unknown key 'int' at the top level (known: robot, task, control)"),
    "type key robot": ("[robot]\nfloat = 1.0\n", "robot.float: unknown key 'float' (known: model"),
    "huge weight": ("[control]\nweights = [1e200, 1.0]\n", "control.weights: must be ≤ 1e+150"),
    "series": (
        "[robot]\nlinks = 100\nq0_deg = [" + ", ".join(["10.0"] * 100) + "]\n[control]\nhold = 1000.0\n",
        "GiB; the limit is 1 GiB",
    ),
}


@pytest.mark.parametrize("case", list(LIMITS))
def test_every_limit_is_one_line_before_anything_runs(case: str, tmp_path: Path) -> None:
    text, expected = LIMITS[case]
    out = tmp_path / "out"
    status, said = cli(["simulate", str(write(tmp_path, text)), "--out", str(out)])
    assert status == 2, said
    assert len(said.strip().splitlines()) == 1 and expected in said, said
    assert [p.name for p in tmp_path.iterdir()] == ["exp.toml"]


def test_the_optimum_has_its_own_size_limit(tmp_path: Path) -> None:
    file = write(tmp_path, SHORT + "[control]\nhold = 30.0\n")
    status, said = cli(["optimal", str(file), "--out", str(tmp_path / "out")])
    assert status == 2 and "the limit is 20,000 samples" in said, said
    assert [p.name for p in tmp_path.iterdir()] == ["exp.toml"]


def test_the_sample_limit_admits_a_million_samples() -> None:
    config = parse_config({"task": {"path": "short"}, "control": {"hold": 1000.0 - 0.9}})
    e = build(config)
    assert e.hold == pytest.approx(999.1)  # 10⁶ samples: built, not refused
    with pytest.raises(Exception, match="the limit is"):
        build(parse_config({"task": {"path": "short"}, "control": {"hold": MAX_SAMPLES * 1e-3}}))


@pytest.mark.parametrize("scale", [1e150, 1e-200, 1e-320])
def test_a_direction_is_its_own_scale(scale: float) -> None:
    """(s, s) is the direction (1, 1)/√2 whatever s is: neither overflow nor underflow."""
    e = build(parse_config({"task": {"path": "line", "direction": [scale, scale], "length": 0.2}}))
    assert np.allclose(e.task.direction, [2**-0.5, 2**-0.5], rtol=0, atol=1e-15)


@pytest.mark.slow  # a second or more
def test_a_huge_gain_diverges_without_a_warning(tmp_path: Path) -> None:
    file, out = write(tmp_path, SHORT + "[control]\nkp = 1e150\n"), tmp_path / "out"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        status, said = cli(["simulate", str(file), "--out", str(out)])
    assert status == 0 and "Warning" not in said, said


# ---------------------------------------------------------------------------- runs that diverge at once


@pytest.mark.parametrize(
    "simulator", [compiled_simulator, reference_simulator], ids=["compiled", "reference"]
)
def test_a_run_that_diverges_at_its_first_sample_is_a_row(simulator: Any, tmp_path: Path) -> None:
    """An arm of 1e-300 kg has no first step (M W M underflows): refused when an experiment file
    is loaded; one built all the same (`build`, as a sweep's rollouts are) is a diverged row."""
    file = write(tmp_path, SHORT + "[robot]\nmass = 1e-300\n")
    with pytest.raises(ConfigError, match="overflows double precision"):
        load(file)
    e = build(parse_config({"robot": {"mass": 1e-300}, "task": {"path": "short"}}))
    r = simulator(e)
    assert r.samples == 0 and r.diverged
    assert r.metrics()["diverged"] is True and math.isnan(float(r.metrics()["peak_torque_norm"]))


@pytest.mark.slow  # a second or more
@pytest.mark.parametrize("engine", ["compiled", "reference"])
def test_a_report_of_a_run_that_diverges_at_once(
    engine: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr("mintorque.experiment.check_first_step", lambda *args: None)  # see above
    file, out = write(tmp_path, SHORT + "[robot]\nmass = 1e-300\n"), tmp_path / "out"
    status, said = cli(["simulate", str(file), "--out", str(out), "--engine", engine])
    assert status == 0, said
    assert "Traceback" not in said
    metrics = (out / "metrics.csv").read_text().splitlines()
    header, row = metrics[0].split(","), metrics[1].split(",")
    assert row[header.index("diverged")] == "True"
    for figure in ("norms.png", "joints.png", "motion.png"):
        assert (out / figure).read_bytes()[:4] == b"\x89PNG"


# ------------------------------------------------------------- --out never replaces a user's files


@pytest.fixture
def project(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A user's project folder as the working folder: an experiment, notes, a data folder."""
    root = tmp_path / "project"
    (root / "data").mkdir(parents=True)
    (root / "data" / "keep.csv").write_text("1,2,3\n")
    (root / "notes.txt").write_text("my notes\n")
    write(root, SHORT)
    monkeypatch.chdir(root)
    return root


OUT_TARGETS = {
    "the experiment file": "exp.toml",
    "a regular file": "notes.txt",
    "a folder without the mark": "data",
    "the current folder": ".",
    "the current folder by its path": "{root}",
    "a parent of the current folder": "{root}/..",
    "an empty path": "",
    "the root": "/",
    "below a file": "notes.txt/results",
}


@pytest.mark.parametrize("case", list(OUT_TARGETS))
@pytest.mark.parametrize("command", ["simulate", "optimal", "reproduce"])
def test_out_never_touches_what_mintorque_did_not_write(case: str, command: str, project: Path) -> None:
    before = snapshot(project.parent)
    target = OUT_TARGETS[case].format(root=project)
    args = ["reproduce", "--no-optimum"] if command == "reproduce" else [command, "exp.toml"]
    status, said = cli([*args, "--out", target])
    assert status == 2, said
    assert len(said.strip().splitlines()) == 1 and "--out" in said, said
    assert snapshot(project.parent) == before  # byte for byte, and no temporary folder


@pytest.mark.slow  # a second or more
def test_out_on_a_sweeps_folder_keeps_its_results(project: Path) -> None:
    sweep = write(project, SHORT + '[grid]\ncontrol.method = ["MTN", "MBP"]\n', "sweep.toml")
    assert cli(["sweep", str(sweep), "--out", "swept", "--workers", "1"])[0] == 0
    before = snapshot(project)
    status, said = cli(["simulate", "exp.toml", "--out", "swept"])
    assert status == 2 and "did not write" in said, said
    assert snapshot(project) == before


def test_a_symbolic_link_is_refused(project: Path) -> None:
    (project / "link").symlink_to(project / "data")
    status, said = cli(["simulate", "exp.toml", "--out", "link"])
    assert status == 2 and "symbolic link" in said, said
    assert (project / "data" / "keep.csv").read_text() == "1,2,3\n"


def test_a_folder_holding_the_input_is_refused(tmp_path: Path) -> None:
    inner = tmp_path / "runs"
    inner.mkdir()
    file = write(inner, SHORT)
    status, said = cli(["simulate", str(file), "--out", str(inner)])
    assert status == 2 and "holds the input" in said, said


@pytest.mark.slow  # a second or more
def test_results_replace_only_results(project: Path) -> None:
    """A results folder (empty, missing, or carrying the mark) is replaced whole; its mode
    follows the umask."""
    (project / "empty").mkdir()
    for target in ("new/nested", "empty"):
        assert cli(["simulate", "exp.toml", "--out", target])[0] == 0
        manifest = json.loads((project / target / MANIFEST).read_text())
        assert "metrics.csv" in manifest["files"]
        assert (project / target).stat().st_mode & 0o777 == 0o777 & ~_umask()
    first = (project / "empty" / "metrics.csv").read_bytes()
    assert cli(["simulate", "exp.toml", "--out", "empty"])[0] == 0  # its own results: replaced
    assert (project / "empty" / "metrics.csv").read_bytes() == first
    assert not [p for p in project.iterdir() if p.name.startswith(".")]  # no temporary folder left


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@pytest.mark.slow  # a second or more
def test_file_outputs_never_replace_a_users_file(project: Path) -> None:
    (project / "plot.png").write_bytes(b"\x89PNG\r\n\x1a\nnot mine to replace")
    before = snapshot(project)
    status, said = cli(["train-preview", "--steps", "1", "--tasks", "1", "--out", "notes.txt"])
    assert status == 2 and "did not write" in said, said
    assert cli(["train-preview", "--steps", "1", "--tasks", "1", "--out", "data"])[0] == 2
    sweep = write(project, SHORT + '[grid]\ncontrol.method = ["MTN", "MBP"]\n', "sweep.toml")
    assert cli(["sweep", str(sweep), "--out", "swept", "--workers", "1"])[0] == 0
    before = snapshot(project)
    keys = ["--x", "control.method", "--metric", "work"]
    status, said = cli(["plot-sweep", "swept", *keys, "--out", "plot.png"])
    assert status == 2 and "did not write" in said, said
    assert snapshot(project) == before
    assert cli(["plot-sweep", "swept", *keys, "--out", "mine.png"])[0] == 0
    assert cli(["plot-sweep", "swept", *keys, "--out", "mine.png"])[0] == 0  # its own figure: replaced


def test_an_unwritable_out_is_refused_before_the_run(tmp_path: Path) -> None:
    file = write(tmp_path, SHORT)
    started = time.perf_counter()
    status, said = cli(["simulate", str(file), "--out", "/proc/mintorque-results"])
    assert status == 2 and "cannot write" in said, said
    assert time.perf_counter() - started < 5  # refused up front, not after the run


# ---------------------------------------------------------------------------- input files


def test_a_fifo_or_a_folder_is_not_an_experiment(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    status, said = cli(["simulate", str(fifo)])
    assert status == 2 and "not a regular file" in said, said
    status, said = cli(["simulate", str(tmp_path)])
    assert status == 2 and "is a directory" in said, said


def test_a_huge_input_is_refused_without_reading_it(tmp_path: Path) -> None:
    big = tmp_path / "big.toml"
    with big.open("wb") as handle:
        handle.truncate(100 * 2**20)  # sparse: 100 MiB that take no disk
    with pytest.raises(Exception, match="more than the"):
        read_input(big)


def continuous_urdf(kind: str = "continuous", count: int = 3) -> str:
    """A planar chain of `count` links of 1 m, its second joint of `kind`."""
    links = "".join(
        f'<link name="l{i}"><inertial><origin xyz="0.5 0 0"/><mass value="1"/>'
        '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.08" iyz="0" izz="0.08"/></inertial></link>'
        for i in range(1, count + 1)
    )
    joints = "".join(
        f'<joint name="j{i}" type="{kind if i == 2 else "revolute"}">'
        f'<parent link="{"base" if i == 1 else f"l{i - 1}"}"/>'
        f'<child link="l{i}"/><origin xyz="{0 if i == 1 else 1} 0 0"/><axis xyz="0 0 1"/>'
        '<limit effort="50" velocity="2" lower="-3" upper="3"/></joint>'
        for i in range(1, count + 1)
    )
    return f'<robot name="r"><link name="base"/>{links}{joints}</robot>'


def test_a_continuous_joint_is_a_revolute_joint_without_a_range(tmp_path: Path) -> None:
    (tmp_path / "cont.urdf").write_text(continuous_urdf())
    (tmp_path / "rev.urdf").write_text(continuous_urdf("revolute"))
    cont = load_urdf(tmp_path / "cont.urdf", "l3", "planar")
    rev = load_urdf(tmp_path / "rev.urdf", "l3", "planar")
    assert cont.n == 3 and cont.continuous_joints == ("j2",) and rev.continuous_joints == ()
    q, qd = np.array([0.3, 4.0, -0.7]), np.array([0.2, -0.1, 0.4])  # q2 beyond the revolute's range
    for name in ("M", "g", "J", "f"):
        assert np.allclose(getattr(cont, name)(q), getattr(rev, name)(q), atol=1e-12)
    assert np.allclose(cont.S(q, qd), rev.S(q, qd), atol=1e-12)


@pytest.mark.slow  # a second or more
def test_an_experiment_on_a_continuous_joint_runs_and_its_urdf_is_found_from_the_file(tmp_path: Path) -> None:
    (tmp_path / "robots").mkdir()
    # seven links, as many joints as the Panda's: its compiled rollout is one the suite compiles anyway
    (tmp_path / "robots" / "cont.urdf").write_text(continuous_urdf(count=7))
    text = (
        '[robot]\nmodel = "urdf"\nurdf = "robots/cont.urdf"\nframe = "l7"\nspace = "planar"\n'
        "q0_deg = [-45.0, 135.0, -135.0, 30.0, -30.0, 30.0, -30.0]\ngravity = [0.0, 0.0, 0.0]\n"
        '[task]\npath = "line"\ndirection = [1.0, 1.0]\nlength = 0.2\n'
    )
    file = write(tmp_path, text)  # the URDF path is from the file's folder, not the working one
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    cwd = Path.cwd()
    try:
        os.chdir(elsewhere)
        e = load(file)
        status, said = cli(["simulate", str(file), "--out", str(tmp_path / "out")])
    finally:
        os.chdir(cwd)
    assert e.robot.n == 7 and e.robot.continuous_joints == ("j2",)
    assert status == 0, said


# ---------------------------------------------------------------------------- sweeps


def test_sweep_chunks_beyond_a_million_are_named_and_read_back(tmp_path: Path) -> None:
    indices = [0, 999_999, 1_000_000, 1_234_567, 98_765_432]
    for i in indices:
        (tmp_path / chunk_name(i)).touch()
    (tmp_path / "chunk-0000001.parquet").touch()  # not a name mintorque writes
    assert done_chunks(tmp_path) == set(indices)
    sweep = parse_sweep(
        {"sweep": {"chunk": 1}, "random": {"samples": 2_000_000, "control.kp": {"low": 1.0, "high": 2.0}}}
    )
    assert sweep.chunks == 2_000_000 and sweep.chunk_runs(1_500_000) == range(1_500_000, 1_500_001)


SWEEP_LIMITS = {
    "grid num": ("[grid]\ncontrol.kp = { start = 0.0, stop = 1.0, num = 1000000000000 }\n", "num must be"),
    "samples": (
        "[random]\nsamples = 10000000000\ncontrol.kp = { low = 0.0, high = 1.0 }\n",
        "samples: must be",
    ),
    "size": (
        "[random]\nsamples = 1000000000\ncontrol.kp = { low = 0.0, high = 1.0 }\n"
        '[grid]\ncontrol.method = ["MTN", "MBP"]\n',
        "the limit is 1,000,000,000",
    ),
    "chunk": ("[sweep]\nchunk = 100000000000\n[grid]\ncontrol.kp = [1.0]\n", "chunk: must be"),
    "seed": ("[random]\nsamples = 1\nseed = 100000000000000000000000\ncontrol.kp = [1.0]\n", "seed: must be"),
}


@pytest.mark.parametrize("case", list(SWEEP_LIMITS))
def test_sweep_sizes_are_checked_before_anything_is_allocated(case: str, tmp_path: Path) -> None:
    text, expected = SWEEP_LIMITS[case]
    status, said = cli(["sweep", str(write(tmp_path, text)), "--out", str(tmp_path / "out")])
    assert status == 2 and expected in said and len(said.strip().splitlines()) == 1, said
    assert [p.name for p in tmp_path.iterdir()] == ["exp.toml"]


# ---------------------------------------------------------------------------- exit statuses


def test_internal_errors_are_one_line_and_debug_shows_the_traceback(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import mintorque.runner as runner

    def broken(*args: Any, **kwargs: Any) -> None:
        raise RuntimeError("a bug\nsecond line")

    monkeypatch.setattr(runner, "run_experiments", broken)
    file = write(tmp_path, SHORT)
    status, said = cli(["simulate", str(file), "--out", str(tmp_path / "out")])
    assert status == 1 and said.strip() == (
        "mintorque: internal error: RuntimeError: a bug; rerun with --debug for the traceback"
    )
    status, said = cli(["--debug", "simulate", str(file), "--out", str(tmp_path / "out")])
    assert status == 1 and "Traceback" in said and "RuntimeError: a bug" in said
    assert not (tmp_path / "out").exists()


def test_a_commands_own_exit_status_is_returned(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import mintorque.sweeps.run as sweeps

    def interrupted(*args: Any, **kwargs: Any) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(sweeps, "run_sweep", interrupted)
    file = write(tmp_path, SHORT + '[grid]\ncontrol.method = ["MTN"]\n')
    status, said = cli(["sweep", str(file), "--out", str(tmp_path / "out")])
    assert status == 130 and "run the same command to resume" in said, said


# ---------------------------------------------------------------------------- Ctrl-C


LONG_RUN = SHORT + "[control]\nhold = 4.0\n"


def _long_run(file: Path, out: Path, engine: str = "reference") -> list[str]:
    """The command a user runs (its console script) to simulate `file` into `out` (the reference
    engine by default: seconds long, so that a signal lands mid-run)."""
    script = Path(sys.executable).parent / "mintorque"
    return [str(script), "simulate", str(file), "--out", str(out), "--engine", engine]


@pytest.fixture(scope="module")
def previous_results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder holding exp.toml and the results of its run, `out`: made once (compiled: the same
    files, in a few seconds), copied by each test."""
    folder = tmp_path_factory.mktemp("previous")
    command = _long_run(write(folder, LONG_RUN), folder / "out", "compiled")
    subprocess.run(command, check=True, capture_output=True)
    return folder


@pytest.mark.slow
@pytest.mark.parametrize("delay", [0.15, 0.4, 1.5, 3.0, 4.5, 6.0])
def test_ctrl_c_at_any_moment_keeps_the_previous_results(
    delay: float, previous_results: Path, tmp_path: Path
) -> None:
    """SIGINT at start-up (while the libraries load), mid-run or while writing: exit 130 and one
    line, the previous results whole, no temporary folder; or, if the signal came after the end,
    the new results whole. (The interpreter's own first milliseconds are before any of mintorque.)"""
    shutil.copytree(previous_results, tmp_path, dirs_exist_ok=True)
    file, out = tmp_path / "exp.toml", tmp_path / "out"
    command = _long_run(file, out)
    before = snapshot(out)
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert "Traceback" not in err, err
    assert process.returncode in (0, 130), err
    if process.returncode == 130:
        assert err.strip().splitlines() == ["mintorque: interrupted; earlier results are left as they were"]
        assert snapshot(out) == before
    else:
        assert (out / MANIFEST).exists() and (out / "metrics.csv").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["exp.toml", "out"]


# ---------------------------------------------------------------------------- found by trying


def spatial_urdf(mass: str | None = "1.0") -> str:
    """A 7-joint arm in space (z and y axes), each link's inertial given or left out; seven joints
    as the Panda's, so that its compiled rollout is one the suite compiles anyway."""

    def inertial() -> str:
        if mass is None:
            return ""
        return (
            f'<inertial><origin xyz="0 0 0.25"/><mass value="{mass}"/>'
            '<inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/></inertial>'
        )

    links = "".join(f'<link name="l{i}">{inertial()}</link>' for i in range(1, 8))
    axes = ["0 0 1", "0 1 0", "0 1 0", "0 0 1", "0 1 0", "0 1 0", "0 0 1"]
    joints = "".join(
        f'<joint name="j{i}" type="revolute"><parent link="{"base" if i == 1 else f"l{i - 1}"}"/>'
        f'<child link="l{i}"/><origin xyz="0 0 {0 if i == 1 else 0.5}"/><axis xyz="{axes[i - 1]}"/>'
        '<limit effort="50" velocity="2" lower="-3" upper="3"/></joint>'
        for i in range(1, 8)
    )
    tip = '<link name="tip"/><joint name="t" type="fixed"><parent link="l7"/><child link="tip"/>'
    tip += '<origin xyz="0 0 0.5"/></joint>'
    return f'<robot name="r"><link name="base"/>{links}{joints}{tip}</robot>'


SPATIAL = (
    '[robot]\nmodel = "urdf"\nurdf = "arm.urdf"\nframe = "tip"\n'
    "q0_deg = [10.0, 30.0, 40.0, 0.0, 30.0, 20.0, 0.0]\n"
    '[task]\npath = "line"\ndirection = [0.0, 1.0, 0.0]\nlength = 0.05\n'
)


@pytest.mark.slow  # a second or more
def test_an_arm_in_space_that_diverges_at_once_is_a_row_and_figures(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "arm.urdf").write_text(spatial_urdf(None))  # no inertia: M is singular
    file, out = write(tmp_path, SPATIAL), tmp_path / "out"
    status, said = cli(["simulate", str(file), "--out", str(out)])
    assert status == 2 and "M(q0) is singular (λ_min/λ_max = 0e+00): joint 'j1'" in said, said
    # made all the same (the checks bypassed, as the API allows): a diverged row and its figures
    monkeypatch.setattr("mintorque.simulation.loop.check_inertia", lambda *args: None)
    monkeypatch.setattr("mintorque.experiment.check_first_step", lambda *args: None)
    status, said = cli(["simulate", str(file), "--out", str(out)])
    assert status == 0, said
    header, row = ((out / "metrics.csv").read_text().splitlines()[i].split(",") for i in (0, 1))
    assert row[header.index("diverged")] == "True" and (out / "motion.png").exists()


@pytest.mark.parametrize("mass", ["nan", "inf", "abc", "-1", "1e308"])
def test_a_urdf_number_that_is_not_one_is_refused(mass: str, tmp_path: Path) -> None:
    (tmp_path / "arm.urdf").write_text(spatial_urdf(mass))
    file = write(tmp_path, SPATIAL)
    status, said = cli(["simulate", str(file), "--out", str(tmp_path / "out")])
    assert status == 2 and len(said.strip().splitlines()) == 1 and "<mass value=" in said, said


@pytest.mark.slow  # a second or more
def test_mujoco_says_nothing_of_an_unstable_run_and_its_load_errors_are_one_line(tmp_path: Path) -> None:
    file = write(tmp_path, SHORT + '[control]\nplant = "mujoco"\nkp = 1e150\nkd = 1e150\n')
    status, said = cli(["simulate", str(file), "--out", str(tmp_path / "out")])
    assert (
        status == 0 and "WARNING" not in said and "diverged" in (tmp_path / "out" / "metrics.csv").read_text()
    )
    assert not list(tmp_path.glob("MUJOCO_LOG*")) and not list(Path.cwd().glob("MUJOCO_LOG*"))
    file = write(tmp_path, SHORT + '[robot]\nmass = 1e-16\n[control]\nplant = "mujoco"\n', "light.toml")
    status, said = cli(["simulate", str(file), "--out", str(tmp_path / "light")])
    assert status == 2 and len(said.strip().splitlines()) == 1 and "MuJoCo cannot load" in said, said


@pytest.mark.slow  # a second or more
def test_stderr_of_a_run_is_its_one_line(tmp_path: Path) -> None:
    file, out = write(tmp_path, SHORT), tmp_path / "out"
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        assert run(["simulate", str(file), "--out", str(out)]) == 0
    assert err.getvalue() == f"wrote {out}/index.html\n"


@pytest.mark.slow  # a second or more
def test_odd_out_names_are_refused_up_front_in_one_line(tmp_path: Path) -> None:
    file = write(tmp_path, SHORT)
    assert cli(["simulate", str(file), "--out", str(tmp_path / ("L" * 250))])[0] == 0  # fits 255 bytes
    started = time.perf_counter()
    for long in (tmp_path / ("L" * 300), tmp_path / ("L" * 300) / "x"):
        status, said = cli(["simulate", str(file), "--out", str(long)])
        assert status == 2 and "longer than" in said and time.perf_counter() - started < 5, said
    (tmp_path / "bad\nname").mkdir()
    (tmp_path / "bad\nname" / "x").write_text("mine")
    status, said = cli(["simulate", str(file), "--out", str(tmp_path / "bad\nname")])
    assert status == 2 and len(said.strip().splitlines()) == 1 and "bad\\nname" in said, said


@pytest.mark.slow  # a second or more
def test_a_damaged_dataset_is_one_line_and_status_2(tmp_path: Path) -> None:
    sweep = write(tmp_path, SHORT + '[grid]\ncontrol.method = ["MTN", "MBP"]\n', "sweep.toml")
    out = tmp_path / "swept"
    assert cli(["sweep", str(sweep), "--out", str(out), "--workers", "1"])[0] == 0
    (out / ".stale.tmp-1").mkdir()  # a folder where a temporary file would be: left alone
    assert cli(["sweep", str(sweep), "--out", str(out), "--workers", "1"])[0] == 0
    keys = ["--x", "control.method", "--metric", "work", "--out", str(tmp_path / "p.png")]
    (out / "chunk-000000.parquet").write_bytes(b"not parquet")
    status, said = cli(["plot-sweep", str(out), *keys])
    assert status == 2 and "cannot be read" in said, said
    (out / "_sweep.json").write_text('{"mintorque_sweep": 1}')
    status, said = cli(["plot-sweep", str(out), *keys])
    assert status == 2 and "_sweep.json" in said, said


@pytest.mark.slow
def test_sigterm_cleans_up_like_ctrl_c(tmp_path: Path) -> None:
    file, out = write(tmp_path, LONG_RUN), tmp_path / "out"
    script = Path(sys.executable).parent / "mintorque"
    process = subprocess.Popen(
        [str(script), "simulate", str(file), "--out", str(out), "--engine", "reference"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(2.0)
    process.terminate()
    _, err = process.communicate(timeout=60)
    assert process.returncode in (0, 143), err
    if process.returncode == 143:
        assert err.strip().splitlines() == ["mintorque: terminated; earlier results are left as they were"]
        assert sorted(p.name for p in tmp_path.iterdir()) == ["exp.toml"]
