"""Random sweep files and window-policy files: each is either read (and then every rollout it
names can be expanded and checked) or refused with one ConfigError line; never another exception,
never an allocation that grows with a number in the file."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from tests.test_reliability import ODD_NUMBERS, SCALARS, toml_value

from mintorque.exceptions import MintorqueError
from mintorque.experiment import parse_config
from mintorque.schemes.window import FEATURES, WindowPolicy
from mintorque.sweeps.spec import load_sweep

# ---------------------------------------------------------------------------------------- sweeps

SWEPT = [
    "control.method",
    "control.damping",
    "control.preview",
    "control.kp",
    "control.ts",
    "robot.q0_deg",
    "robot.q0_deg.2",
    "robot.q0_deg.9",
    "robot.mass",
    "robot.model",
    "robot.urdf",
    "task.path",
    "task.length",
    "task.file",
    "task.center.1",
    "control",
    "nope.key",
    "control.nope",
]
RANGE_KEYS = ["start", "stop", "num", "low", "high", "step"]


@st.composite
def swept_values(draw: st.DrawFn) -> str:
    """A grid's list, a linspace or a uniform range (of any keys, any values), or a scalar."""
    kind = draw(st.sampled_from(["list", "range", "scalar", "nested"]))
    if kind == "list":
        return toml_value(draw(st.lists(SCALARS, max_size=5)))
    if kind == "nested":
        return toml_value(draw(st.lists(st.lists(SCALARS, max_size=4), max_size=3)))
    if kind == "scalar":
        return toml_value(draw(SCALARS))
    keys = draw(st.lists(st.sampled_from(RANGE_KEYS), unique=True, min_size=1, max_size=4))
    return "{ " + ", ".join(f"{k} = {toml_value(draw(SCALARS))}" for k in keys) + " }"


@st.composite
def sweep_files(draw: st.DrawFn) -> str:
    lines = ['[task]\npath = "short"']
    if draw(st.booleans()):
        lines.append("[sweep]")
        if draw(st.booleans()):
            lines.append(f"chunk = {toml_value(draw(SCALARS))}")
        if draw(st.booleans()):
            lines.append(
                f"base = {toml_value(draw(st.sampled_from(['missing.toml', '', '..', '.', 'base.toml'])))}"
            )
    for table in ("grid", "random"):
        keys = draw(st.lists(st.sampled_from(SWEPT), unique=True, max_size=3))
        if not keys and table == "grid" and draw(st.booleans()):
            continue
        lines.append(f"[{table}]")
        if table == "random" and draw(st.booleans()):
            lines.append(f"samples = {toml_value(draw(SCALARS))}")
            if draw(st.booleans()):
                lines.append(f"seed = {toml_value(draw(SCALARS))}")
        lines.extend(f'"{key}" = {draw(swept_values())}' for key in keys)
    return "\n".join(lines) + "\n"


@pytest.mark.slow  # a second or more
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=sweep_files())
@example(text='[task]\npath = "short"\n[grid]\ncontrol.method = ["MTN", "MBP"]\n')
@example(
    text='[task]\npath = "short"\n[random]\nsamples = 3\nrobot.q0_deg.2 = { low = -90.0, high = 90.0 }\n'
)
@example(
    text='[task]\npath = "short"\n[grid]\ncontrol.damping = { start = 0.0, stop = 1e308, num = 100000 }\n'
)
@example(
    text='[task]\npath = "short"\n[random]\nsamples = 1000000000\ncontrol.kp = { low = 0.0, high = 10.0 }\n'
)
def test_random_sweep_files_are_read_or_refused_in_one_line(
    text: str, tmp_path_factory: pytest.TempPathFactory
) -> None:
    folder = tmp_path_factory.mktemp("sweep")
    (folder / "base.toml").write_text('[control]\nmethod = "MBP"\n')
    path = folder / "s.toml"
    path.write_text(text)
    try:
        sweep = load_sweep(path)
    except MintorqueError as error:
        assert "\n" not in str(error) and str(error).startswith(str(path)), str(error)
        return
    assert 1 <= sweep.size <= 10**9 and sweep.chunks >= 1
    # the first, a middle and the last rollout: each configuration is checked or refused in one line
    for run in sorted({0, sweep.size // 2, sweep.size - 1}):
        (values,) = sweep.rows(run, run + 1)
        try:
            parse_config(sweep.config(values))
        except MintorqueError as error:
            assert "\n" not in str(error)


# -------------------------------------------------------------------------------- window policies

JSON_SCALARS = st.one_of(
    st.sampled_from([x for x in ODD_NUMBERS if not (isinstance(x, float) and math.isnan(x))]),
    st.floats(-1e3, 1e3),
    st.integers(-(2**70), 2**70),
    st.sampled_from(["tanh", "relu", "", "x", *FEATURES]),
    st.booleans(),
    st.none(),
)
JSON_VALUES = st.recursive(
    JSON_SCALARS,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=12,
)
POLICY_KEYS = [
    "name",
    "features",
    "activation",
    "layers",
    "theta",
    "choices",
    "p_min",
    "p_max",
    "every",
    "other",
]


@st.composite
def policy_files(draw: st.DrawFn) -> str:
    body: dict[str, Any] = {}
    for key in draw(st.lists(st.sampled_from(POLICY_KEYS), unique=True, max_size=8)):
        if key == "layers" and draw(st.booleans()):
            rows, cols = draw(st.integers(0, 4)), draw(st.integers(0, 8))
            body[key] = [
                {
                    "weight": [[draw(JSON_SCALARS) for _ in range(cols)] for _ in range(rows)],
                    "bias": [0.5] * rows,
                }
                for _ in range(draw(st.integers(0, 3)))
            ]
        elif key == "theta" and draw(st.booleans()):
            body[key] = draw(st.lists(st.floats(-100, 100), max_size=8))
        else:
            body[key] = draw(JSON_VALUES)
    if draw(st.booleans()):
        body.setdefault("name", "fuzz")
    return json.dumps(body, allow_nan=True)


@settings(max_examples=400, deadline=None)
@given(text=policy_files())
@example(text=json.dumps({"name": "lin", "theta": [50.0, 10.0], "p_min": 3, "p_max": 90}))
@example(text=json.dumps({"name": "big", "theta": [1.0], "p_min": 1, "p_max": 10**30}))
@example(
    text=json.dumps({"name": "x", "choices": [5, 10], "layers": [{"weight": [[1.0]], "bias": [0.0, 1.0]}]})
)
@example(text="[" * 100_000)
@example(text="{}")
def test_random_policy_files_are_read_or_refused_in_one_line(text: str) -> None:
    try:
        policy = WindowPolicy.from_json(text, "p.json")
    except MintorqueError as error:
        assert "\n" not in str(error) and str(error).startswith("p.json: "), str(error)
        return
    rng = np.random.default_rng(0)
    for phi in (
        np.eye(len(FEATURES))[0],
        rng.normal(size=len(FEATURES)) * 1e3,
        np.full(len(FEATURES), 1e300),
    ):
        p = policy.window(phi)
        assert isinstance(p, int) and policy.p_min <= p <= policy.p_max
    assert WindowPolicy.from_json(policy.to_json(), "again") == policy


def test_a_policy_file_path_names_its_own_file(tmp_path: Path) -> None:
    """A fuzzed file on disk, through `load_policy`: the message starts with its path."""
    from mintorque.schemes.window import load_policy

    path = tmp_path / "p.json"
    path.write_text('{"name": "x", "theta": [1.0], "p_min": 5, "p_max": 2}')
    with pytest.raises(MintorqueError, match=f"^{path}: "):
        load_policy(path)
