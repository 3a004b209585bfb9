"""PTR compiled (`mintorque.fast.ptr`) against its NumPy reference (`mintorque.schemes.ptr`), in
whole rollouts and batches, and PTR as an experiment and on the command line."""

from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pytest

from mintorque.exceptions import ConfigError
from mintorque.experiment import build, parse_config
from mintorque.fast import BatchControl, CompiledStep, run_batch, simulate_fast
from mintorque.robots.planar import PAPER_TORQUE_LIMITS
from mintorque.schemes import Scheme
from mintorque.schemes.ptr import PTR_NOISE, PeakTorqueReduction
from mintorque.simulation import simulate
from mintorque.tasks.reference import TaskReference


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "mintorque", *args], capture_output=True, text=True, timeout=600
    )


def _experiment(path: str = "long", **control: object):
    config = {
        "robot": {"torque_limits": "paper"},
        "task": {"path": path},
        "control": {"method": "PTR", **control},
    }
    return build(parse_config(config))


@pytest.fixture(scope="module")
def short_pair() -> tuple:
    e = _experiment("short")
    return simulate_fast(e.robot, e.task, e.scheme, e.q0), simulate(e.robot, e.task, e.scheme, e.q0)


#: how far the two engines' torques may be apart: a step ends once Newton's step is within
#: PTR_STEP_TOLERANCE, or at the rounding floor of φ's change within PTR_NOISE (1 + ‖τ‖∞)
AGREE = 2 * PTR_NOISE


def test_the_compiled_rollout_is_the_reference_loop(short_pair: tuple) -> None:
    fast, ref = short_pair
    assert fast.samples == ref.samples and not fast.diverged and not ref.diverged
    scale = 1 + np.abs(ref.tau).max()
    np.testing.assert_allclose(fast.tau, ref.tau, rtol=0, atol=AGREE * scale)
    np.testing.assert_allclose(fast.q, ref.q, rtol=0, atol=1e-9)
    assert fast.metrics()["peak_torque_norm"] == pytest.approx(ref.metrics()["peak_torque_norm"], rel=1e-8)


@pytest.mark.slow  # the reference loop over the long path's 1823 samples: about 20 s
def test_the_long_path_compiled_is_the_reference_and_within_the_limits() -> None:
    e = _experiment("long")
    fast, ref = simulate_fast(e.robot, e.task, e.scheme, e.q0), simulate(e.robot, e.task, e.scheme, e.q0)
    assert fast.samples == ref.samples == 1823
    np.testing.assert_allclose(fast.tau, ref.tau, rtol=0, atol=AGREE * (1 + np.abs(ref.tau).max()))
    assert np.all(np.abs(fast.tau) <= np.asarray(PAPER_TORQUE_LIMITS) * (1 + 1e-12))


@pytest.mark.parametrize("path", ["long", "short"])
def test_every_torque_of_both_seed_paths_is_within_the_limits(path: str) -> None:
    e = _experiment(path)
    run = simulate_fast(e.robot, e.task, e.scheme, e.q0)
    limits = np.asarray(PAPER_TORQUE_LIMITS)
    assert not run.diverged and run.samples == round(e.task.duration / e.scheme.ts) + 1
    assert np.all(np.abs(run.tau) <= limits * (1 + 1e-12))
    # it uses them: the limit of some joint is reached
    assert np.max(np.abs(run.tau) / limits) == pytest.approx(1.0, abs=1e-9)
    assert run.metrics()["peak_tracking_error"] < 1e-4


def test_a_batch_of_ptr_is_its_single_runs() -> None:
    e = _experiment("short")
    q0 = np.array([e.q0, e.q0 + np.array([0.05, -0.05, 0.05])])
    direction, length, accel = [[1.0, 1.0], [1.0, 0.5]], [0.2, 0.15], [1.2, 1.0]
    columns = run_batch(e.robot, q0, direction, length, accel, BatchControl(method="PTR"))
    for b in range(2):
        u = np.asarray(direction[b]) / np.linalg.norm(direction[b])
        config = {
            "robot": {"torque_limits": "paper", "q0_deg": np.degrees(q0[b]).tolist()},
            "task": {"path": "line", "direction": u.tolist(), "length": length[b], "accel": accel[b]},
            "control": {"method": "PTR"},
        }
        single = build(parse_config(config))
        run = simulate_fast(single.robot, single.task, single.scheme, single.q0)
        metrics = run.metrics()
        for name in ("peak_torque_norm", "torque_norm_sq_integral", "final_joint_speed"):
            assert columns[name][b] == pytest.approx(metrics[name], rel=1e-12)
        assert columns["relaxed_steps"][b] == 0


def test_a_batch_runs_ptr_everywhere_or_nowhere() -> None:
    e = _experiment("short")
    q0 = np.array([e.q0, e.q0])
    with pytest.raises(ConfigError, match="PTR in all its rollouts or in none"):
        run_batch(e.robot, q0, [1.0, 1.0], 0.2, 1.0, BatchControl(method=["PTR", "MTNB"]))
    with pytest.raises(ConfigError, match="bounded: not for PTR"):
        run_batch(e.robot, q0, [1.0, 1.0], 0.2, 1.0, BatchControl(method="PTR", bounded=True))


def test_limits_so_small_that_the_task_gives_way_are_relaxed_steps() -> None:
    config = {
        "robot": {"torque_limits": [0.5, 0.2, 0.05]},
        "task": {"path": "short"},
        "control": {"method": "PTR"},
    }
    e = build(parse_config(config))
    fast, ref = simulate_fast(e.robot, e.task, e.scheme, e.q0), simulate(e.robot, e.task, e.scheme, e.q0)
    assert fast.extra.get("relaxed_steps") and fast.extra["relaxed_steps"] == ref.extra["relaxed_steps"]
    assert np.all(np.abs(fast.tau) <= np.array([0.5, 0.2, 0.05]) * (1 + 1e-12))
    # a relaxed step's QP weighs the task 10⁴ × max|Q| / max|A|² (about 1e10) against PTR's cost:
    # two solvers' answers agree to that conditioning, about 1e-6 of the torque
    np.testing.assert_allclose(fast.tau, ref.tau, rtol=0, atol=1e-5 * (1 + np.abs(ref.tau).max()))


def test_ptr_needs_torque_limits_and_takes_only_its_own_keys() -> None:
    with pytest.raises(
        ConfigError, match=re.escape("PTR keeps the torque limits and needs robot.torque_limits")
    ):
        build(parse_config({"robot": {"torque_limits": "none"}, "control": {"method": "PTR"}}))
    with pytest.raises(ConfigError, match=re.escape("control.kv: only for method = 'PTR'")):
        build(parse_config({"control": {"method": "MTNB", "kv": 5.0}, "robot": {"torque_limits": "paper"}}))
    for key, value in (("preview", 50), ("damping", 10.0), ("weights", [1.0, 2.0])):
        with pytest.raises(ConfigError, match=re.escape(f"control.{key}: not for method = 'PTR'")):
            _experiment(**{key: value})
    with pytest.raises(ConfigError, match=re.escape("control.bounded: not for method = 'PTR'")):
        _experiment(bounded=True)


def test_a_ptr_step_is_not_a_closed_form_one() -> None:
    e = _experiment("short")
    ref = TaskReference(np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2))
    with pytest.raises(ConfigError, match=re.escape("PTR's step needs the task at the next sample")):
        e.scheme.step(e.robot, e.q0, np.zeros(3), ref)
    with pytest.raises(TypeError, match="PTR's step needs ahead="):
        CompiledStep(e.robot, e.scheme)(e.q0, np.zeros(3), ref)
    assert Scheme("PTR", kv=5.0).label() == "PTR K_V=5"


def test_the_compiled_step_is_the_reference_step_on_the_states_of_a_run(short_pair: tuple) -> None:
    e = _experiment("short")
    fast, _ = short_pair
    compiled = CompiledStep(e.robot, e.scheme)
    reference = PeakTorqueReduction.of_scheme(e.scheme, e.robot)
    for k in range(0, fast.samples - 1, 37):
        q, qd, t = fast.q[k], fast.qd[k], fast.t[k]
        ref = e.task.reference(t)
        x1, xd1, xdd1 = e.task.desired(t + e.scheme.ts)
        mine = compiled(q, qd, ref, ahead=TaskReference(x1, xd1, xdd1, xdd1))
        theirs = reference.step(e.robot, q, qd, ref, (x1, xd1, xdd1))
        scale = 1 + np.abs(theirs.tau).max()
        np.testing.assert_allclose(mine.tau, theirs.tau, rtol=0, atol=AGREE * scale)
        np.testing.assert_allclose(mine.tau, fast.tau[k], rtol=0, atol=AGREE * scale)
        assert mine.stage == theirs.stage


def test_ptr_on_the_physics_engine_follows_its_ideal_run() -> None:
    from mintorque.runner import compiled_simulator, reference_simulator

    e = _experiment("short", plant="mujoco")
    compiled, reference = compiled_simulator(e), reference_simulator(e)
    assert compiled.samples == reference.samples and not compiled.diverged
    np.testing.assert_allclose(
        compiled.tau, reference.tau, rtol=0, atol=1e-6 * (1 + np.abs(reference.tau).max())
    )
    assert compiled.extra["peak_deviation_from_ideal"] < 1e-3
    assert np.all(np.abs(compiled.tau) <= np.asarray(PAPER_TORQUE_LIMITS) * (1 + 1e-12))


def test_kv_changes_the_run() -> None:
    runs = [
        simulate_fast(e.robot, e.task, e.scheme, e.q0)
        for e in (_experiment("short"), _experiment("short", kv=0.0))
    ]
    assert not np.allclose(runs[0].tau, runs[1].tau)
    assert all(not run.diverged for run in runs)


def test_the_command_line_runs_ptr_and_refuses_it_without_limits(tmp_path) -> None:
    good = tmp_path / "ptr.toml"
    good.write_text('[robot]\ntorque_limits = "paper"\n[task]\npath = "short"\n[control]\nmethod = "PTR"\n')
    done = run_cli("simulate", str(good), "--no-animation", "--out", str(tmp_path / "out"))
    assert done.returncode == 0, done.stderr
    assert "PTR" in (tmp_path / "out" / "metrics.csv").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text('[robot]\ntorque_limits = "none"\n[control]\nmethod = "PTR"\n')
    done = run_cli("simulate", str(bad), "--no-animation", "--out", str(tmp_path / "bad"))
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0 and "needs robot.torque_limits" in done.stderr
    assert not (tmp_path / "bad").exists()
