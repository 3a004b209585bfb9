"""Inputs whose cost grows faster than their size: a receding horizon's linearisation (memory
∝ knots² × joints × the arm's model) and a look-ahead window's rollouts (time ∝ samples²). Each
is estimated before anything is built or run, and refused above its limit with one line naming
the key, the estimate and the limit (`mintorque.input_limits`)."""

from __future__ import annotations

import contextlib
import itertools
import re
import resource
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from tests.test_reliability import cli, write

from mintorque.exceptions import ConfigError
from mintorque.experiment import build, parse_config
from mintorque.input_limits import (
    MAX_HORIZON_BYTES,
    MAX_LOOKAHEAD,
    MAX_LOOKAHEAD_REFERENCE,
    check_horizon,
    check_lookahead,
    horizon_bytes,
    lookahead_samples,
)
from mintorque.optimum.chain_model import symbolic_model
from mintorque.optimum.receding import model_operations
from mintorque.schemes.window import LOOKAHEAD, Lookahead

RH_PANDA = '[robot]\nmodel = "panda"\n[control]\nmethod = "RH"\nknots = {knots}\n'
LOOKAHEAD_HOLD = '[control]\nmethod = "MBP"\npreview = "lookahead"\nhold = {hold}\n'


def _address_space() -> int:
    """This process's virtual memory now (bytes), from /proc/self/status."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmSize:"):
            return int(line.split()[1]) * 1024
    raise OSError("no VmSize in /proc/self/status")


@contextlib.contextmanager
def memory_cap(extra: int) -> Iterator[None]:
    """At most `extra` bytes more address space for this process while inside: what runs away
    fails on an allocation instead of taking the machine's memory."""
    try:
        now = _address_space()
    except OSError:
        pytest.skip("needs /proc/self/status")
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    cap = now + extra if hard == resource.RLIM_INFINITY else min(now + extra, hard)
    resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def _one_line(output: str) -> str:
    lines = output.strip().splitlines()
    assert len(lines) == 1, output
    assert "Traceback" not in output
    return lines[0]


def _experiment(config: dict):  # type: ignore[no-untyped-def]
    return build(parse_config(config))


# ------------------------------------------------------------------------ receding horizon (memory)


def test_rh_on_the_panda_at_the_most_knots_is_one_line_at_once(tmp_path: Path) -> None:
    """200 knots on the Panda would build a linearisation of about 76 GiB: refused before it is
    built, in a second or two and within a small fraction of that memory."""
    path = write(tmp_path, RH_PANDA.format(knots=200))
    started = time.perf_counter()
    with memory_cap(2 * 2**30):
        status, output = cli(["simulate", str(path), "--out", str(tmp_path / "out")])
    elapsed = time.perf_counter() - started
    line = _one_line(output)
    assert status == 2, output
    assert "control.knots" in line and "200 knots" in line and "GiB" in line, line
    assert "the limit is 4 GiB" in line and "at most 45 knots fit" in line, line
    assert elapsed < 15, elapsed
    assert not (tmp_path / "out").exists()


def _estimate(config: dict) -> float:
    e = _experiment(config)
    assert e.receding is not None
    jacobians = 2 if e.receding.torque_bounds else 1
    return horizon_bytes(e.receding.knots, e.robot.n, model_operations(symbolic_model(e.robot)), jacobians)


@pytest.mark.parametrize(
    ("robot", "knots", "bounded"),
    [
        ({"model": "panda"}, 20, False),  # the Panda's horizons in the frontier, bench and evaluate
        ({"model": "panda"}, 40, False),
        ({"model": "panda", "torque_limits": "urdf"}, 20, True),  # RH's default knots, bounded
        ({}, 200, False),  # the 3R at the most knots
        ({"torque_limits": "paper"}, 200, True),
    ],
)
def test_the_horizons_in_use_fit_the_limit(robot: dict, knots: int, bounded: bool) -> None:
    config = {"robot": robot, "control": {"method": "RH", "knots": knots, "bounded": bounded}}
    assert _estimate(config) <= MAX_HORIZON_BYTES


def test_the_estimate_is_above_what_the_horizon_takes() -> None:
    """The estimate against what was measured (peak resident memory of building the function,
    minus the ~0.2 GB of the interpreter and its libraries): 5–45 knots on the Panda, 20–200 on
    the 3R, bounded or not; never below it, at most twice it."""
    measured = {  # (robot, knots, bounded): bytes
        ("panda", 20, False): (863 - 215) * 2**20,
        ("panda", 40, False): (2836 - 215) * 2**20,
        ("panda", 45, False): (3573 - 215) * 2**20,
        ("panda", 32, True): (3328 - 215) * 2**20,
        ("planar", 100, False): (536 - 200) * 2**20,
        ("planar", 200, False): (1674 - 200) * 2**20,
        ("planar", 200, True): (2649 - 200) * 2**20,
    }
    for (model, knots, bounded), size in measured.items():
        limits = "urdf" if model == "panda" else "paper"
        robot = {"model": model, "torque_limits": limits} if bounded or model == "panda" else {}
        config = {"robot": robot, "control": {"method": "RH", "knots": knots, "bounded": bounded}}
        estimate = _estimate(config)
        assert size <= estimate <= 2 * size, (model, knots, bounded, estimate / size)


def test_check_horizon_at_its_boundary() -> None:
    """The knots the error names fit, one more does not; the size itself at the limit is kept."""
    joints, operations = 7, 5841  # the Panda's model
    with pytest.raises(ConfigError) as refused:
        check_horizon(200, joints, operations)
    (message,) = str(refused.value).splitlines()
    fit = int(message.split("at most ")[1].split()[0])
    check_horizon(fit, joints, operations)
    assert horizon_bytes(fit + 1, joints, operations) > MAX_HORIZON_BYTES
    with pytest.raises(ConfigError, match=f"control.knots: {fit + 1} knots"):
        check_horizon(fit + 1, joints, operations)
    # with the torques' Jacobian the most that fits is about 1/√2 of it
    with pytest.raises(ConfigError, match="at most 32 knots fit"):
        check_horizon(33, joints, operations, jacobians=2)
    check_horizon(32, joints, operations, jacobians=2)
    # an arm so large that no horizon fits says so
    with pytest.raises(ConfigError, match="not even 2 knots fit"):
        check_horizon(2, 100, 10**8)


@given(st.integers(2, 200), st.integers(1, 100), st.integers(1, 10**7), st.sampled_from([1, 2]))
def test_check_horizon_refuses_exactly_what_is_above_the_limit(
    knots: int, joints: int, operations: int, jacobians: int
) -> None:
    above = horizon_bytes(knots, joints, operations, jacobians) > MAX_HORIZON_BYTES
    try:
        check_horizon(knots, joints, operations, jacobians)
    except ConfigError as error:
        assert above
        assert len(str(error).splitlines()) == 1
        fit = str(error).split("at most ")[-1].split()[0]
        if fit.isdigit():
            assert horizon_bytes(int(fit), joints, operations, jacobians) <= MAX_HORIZON_BYTES
            assert horizon_bytes(int(fit) + 1, joints, operations, jacobians) > MAX_HORIZON_BYTES
    else:
        assert not above


# -------------------------------------------------------------------------- look-ahead window (time)


def _looped(samples: int, candidates: int, every: int, horizon: int) -> int:
    """The samples of the look-ahead's loops (`lookahead_window`, `lookahead_choice`) when no
    candidate stops early."""
    total = 0
    for k in range(0, samples, every):
        end = samples if horizon == 0 else min(samples, k + horizon)
        total += candidates * (end - k)
    return total


def test_lookahead_samples_counts_the_loops() -> None:
    for samples, every, horizon in itertools.product(
        [0, 1, 2, 49, 50, 51, 100, 101, 1823], [1, 2, 7, 50, 200], [0, 1, 3, 50, 150, 2000]
    ):
        assert lookahead_samples(samples, 5, every, horizon) == _looped(samples, 5, every, horizon)


@given(st.integers(0, 5000), st.integers(1, 6), st.integers(1, 300), st.integers(0, 3000))
def test_lookahead_samples_counts_any_loop(samples: int, candidates: int, every: int, horizon: int) -> None:
    assert lookahead_samples(samples, candidates, every, horizon) == _looped(
        samples, candidates, every, horizon
    )


def test_check_lookahead_at_its_boundary() -> None:
    """One candidate every sample, one sample ahead: the run's samples are its joint-samples."""
    check_lookahead(MAX_LOOKAHEAD, 1, 1, 1, 1)
    with pytest.raises(ConfigError) as refused:
        check_lookahead(MAX_LOOKAHEAD + 1, 1, 1, 1, 1)
    (message,) = str(refused.value).splitlines()
    assert message.startswith("control.hold: ") and f"the limit is {MAX_LOOKAHEAD:.3g}" in message
    check_lookahead(MAX_LOOKAHEAD // 7, 7, 1, 1, 1)
    with pytest.raises(ConfigError):
        check_lookahead(MAX_LOOKAHEAD // 7 + 1, 7, 1, 1, 1)
    # the NumPy loop's, a thousand times slower, is lower
    check_lookahead(MAX_LOOKAHEAD_REFERENCE, 1, 1, 1, 1, reference=True)
    with pytest.raises(
        ConfigError, match=re.escape(f"the limit of the reference engine is {MAX_LOOKAHEAD_REFERENCE:.3g}")
    ):
        check_lookahead(MAX_LOOKAHEAD_REFERENCE + 1, 1, 1, 1, 1, reference=True)


@pytest.mark.parametrize(
    ("robot", "hold"),
    [({}, 0.0), ({}, 20.0), ({}, 60.0), ({"model": "panda"}, 0.0), ({"model": "panda"}, 20.0)],
)
def test_the_lookahead_runs_in_use_fit_the_limit(robot: dict, hold: float) -> None:
    """The 3R's path with holds to 60 s (that one took 6 min) and the Panda's line with 20 s."""
    e = _experiment({"robot": robot, "control": {"method": "MBP", "preview": "lookahead"}})
    LOOKAHEAD.check_run(e.task.duration, e.scheme.ts, hold, e.robot.n)
    if hold == 0:  # the path alone runs in the NumPy loop too (5 min on the 3R)
        LOOKAHEAD.check_run(e.task.duration, e.scheme.ts, hold, e.robot.n, reference=True)


def test_a_lookahead_too_long_names_the_hold_or_the_preview() -> None:
    e = _experiment({"control": {"method": "MBP", "preview": "lookahead"}})
    duration, ts, n = e.task.duration, e.scheme.ts, e.robot.n
    with pytest.raises(ConfigError) as refused:
        LOOKAHEAD.check_run(duration, ts, 120.0, n)
    (message,) = str(refused.value).splitlines()
    assert message.startswith("control.hold: ") and "2.23e+09 joint-samples" in message, message
    assert "121,823 samples" in message and "shorten control.hold or the task" in message, message
    with pytest.raises(ConfigError, match=r"^control.preview: .* joint-samples"):
        LOOKAHEAD.check_run(100.0, ts, 0.0, n)  # a path of 100 s with no hold
    # a bounded horizon costs samples × horizon, not samples²
    Lookahead(horizon=200).check_run(duration, ts, 120.0, n)


def test_lookahead_at_a_long_hold_is_one_line_at_once(tmp_path: Path) -> None:
    """A 120 s hold would take the look-ahead some 30 min (samples²): refused as the experiment is
    read. Run as a command with a time-out, since the compiled run cannot be interrupted."""
    path = write(tmp_path, LOOKAHEAD_HOLD.format(hold=120.0))
    started = time.perf_counter()
    try:
        done = subprocess.run(
            [sys.executable, "-m", "mintorque", "simulate", str(path), "--out", str(tmp_path / "out")],
            capture_output=True,
            text=True,
            timeout=60,
        )
    except subprocess.TimeoutExpired:
        pytest.fail("the look-ahead ran instead of being refused")
    elapsed = time.perf_counter() - started
    line = _one_line(done.stderr + done.stdout)
    assert done.returncode == 2, line
    assert "control.hold" in line and "joint-samples" in line and "the limit is 6e+08" in line, line
    assert elapsed < 30, elapsed
    assert not (tmp_path / "out").exists()
