"""What the compiled path compiles: one version of each kernel per arm kind, joint count and kind of
limits (kept or measured) and window (fixed or changing), whatever else varies; and a cache that
a change to any compiled module invalidates."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import mintorque

SOURCE = Path(mintorque.__file__).resolve().parent

#: runs experiments in one process, then prints the number of versions of each kernel it holds
COUNT = """
import json, sys
import numpy as np
from numba.core.registry import CPUDispatcher
from mintorque.experiment import build, parse_config
from mintorque.fast.simulate import simulate_fast

for config in json.loads(sys.argv[1]):
    e = build(parse_config(config))
    simulate_fast(e.robot, e.task, e.scheme, e.q0, e.hold, None, e.bounded)
counts = {}
for name, module in list(sys.modules.items()):
    if name.startswith("mintorque"):
        for value in vars(module).values():
            if isinstance(value, CPUDispatcher) and value.signatures:
                counts[value.py_func.__module__ + "." + value.py_func.__name__] = len(value.signatures)
print(json.dumps(counts))
"""


def _versions(configs: list[dict]) -> dict[str, int]:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    out = subprocess.run(
        [sys.executable, "-c", COUNT, json.dumps(configs)],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    return json.loads(out.stdout.splitlines()[-1])


def _seed(task: dict, **control: object) -> dict:
    robot = {"model": "planar", "torque_limits": "paper", "velocity_limits": [2.5, 2.5, 2.5]}
    return {"robot": robot, "task": task, "control": {"hold": 0.0, **control}}


TASKS = [
    {"path": "short"},
    {"path": "circle", "center": [1.1, -0.1], "angle": -0.3, "accel": 1.0},
    {"path": "waypoints", "points": [[1.45, -0.4]], "duration": 0.3},
]


@pytest.mark.slow  # three processes that load (or compile) the 3R's kernels
@pytest.mark.parametrize("bounded", [False, True], ids=["measured", "kept"])
def test_one_version_of_each_kernel_whatever_task_scheme_or_gains(bounded: bool) -> None:
    """Lines and sampled tasks, every weighting, damping, integer gains, previews of one and of
    several steps: one version of every kernel on one arm (Numba compiles a kernel again for each
    new combination of argument types, literal values included)."""
    controls = [
        {"method": "MTN"},
        {"method": "MBP", "kp": 10, "kd": 1, "damping": 10},
        {"method": "MBIWP", "preview": 50, "weights": [1, 2]},
        {"method": "MTSIWN"},
        {"method": "MBPB"},
        {"method": "MBP", "preview_steps": 3, "preview": 20},
    ]
    configs = [_seed(t, **c, bounded=bounded) for t in TASKS for c in controls]
    versions = _versions(configs)
    assert versions["mintorque.fast.rollout.rollout"] == 1
    assert {k: v for k, v in versions.items() if v > 1} == {}


@pytest.mark.slow  # compiles a small kernel twice in a copy of the package
def test_a_change_to_a_helper_in_another_module_recompiles_its_callers(tmp_path: Path) -> None:
    """The cached `start_kinematics` (fast/rollout.py) calls the planar arm's terms (fast/planar.py):
    after an edit of planar.py its result changes, with no cache to clear."""
    copy = tmp_path / "mintorque"
    shutil.copytree(SOURCE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    script = (
        "import numpy as np\n"
        "from mintorque import PlanarArm\n"
        "from mintorque.fast import rollout\n"
        "from mintorque.fast.simulate import arm_record, joint_token\n"
        "arm = PlanarArm.seed()\n"
        "q0 = np.radians([[-45.0, 135.0, -135.0]])\n"
        "x, J = np.empty((1, 2)), np.empty((1, 2, 3))\n"
        "rollout.start_kinematics(q0, arm_record(arm), x, J, joint_token(arm))\n"
        "print(repr(float(x[0, 0])), sum(rollout.start_kinematics.stats.cache_hits.values()))\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["PYTHONPATH"] = str(tmp_path)

    def run() -> tuple[float, int]:
        out = subprocess.run(
            [sys.executable, "-c", script], capture_output=True, text=True, env=env, check=True
        )
        value, hits = out.stdout.split()
        return float(value), int(hits)

    x, hits = run()
    assert hits == 0
    assert run() == (x, 1)  # the second process loads the kernel from the cache
    planar = copy / "fast" / "planar.py"
    text = planar.read_text()
    assert "x[0], x[1] = px, py" in text
    planar.write_text(text.replace("x[0], x[1] = px, py", "x[0], x[1] = 2.0 * px, py"))
    changed, hits = run()
    assert hits == 0 and changed == pytest.approx(2.0 * x, rel=1e-15)


def test_the_cache_stamp_covers_the_modules_whose_constants_kernels_read(tmp_path: Path) -> None:
    """A kernel freezes the constants it reads from other modules (PTR's iteration limit, the
    slack weight): those modules are in the cache's stamp, and an edit of one changes it."""
    from mintorque.compiled import PACKAGE, stamped_modules

    stamped = {str(p.relative_to(PACKAGE)) for p in stamped_modules()}
    assert {"schemes/ptr.py", "schemes/lq.py", "fast/kept.py", "simulation/loop.py"} <= stamped
    assert "cli.py" not in stamped and "report/pages.py" not in stamped
    copy = tmp_path / "mintorque"
    shutil.copytree(SOURCE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    script = "from mintorque.compiled import _package_stamp; print(_package_stamp().hex())"

    def stamp() -> str:
        done = subprocess.run(
            [sys.executable, "-c", script], capture_output=True, text=True, env=env, check=True
        )
        return done.stdout.strip()

    before = stamp()
    ptr = copy / "schemes" / "ptr.py"
    text = ptr.read_text()
    assert "PTR_ITERATIONS = 50" in text
    ptr.write_text(text.replace("PTR_ITERATIONS = 50", "PTR_ITERATIONS = 49"))
    assert stamp() != before
    ptr.write_text(text)
    assert stamp() == before
    (copy / "cli.py").write_text((copy / "cli.py").read_text() + "\n# an edit kernels do not read\n")
    assert stamp() == before
