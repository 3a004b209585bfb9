"""`mintorque bench --json`: the object's shape (a benchmark, so no test fails on a time)."""

from __future__ import annotations

import json

import pytest

from mintorque.cli import run


@pytest.mark.slow
def test_bench_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert run(["bench", "--json", "--repeat", "3", "--batch-size", "20"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert set(result["schemes"]) == {"MTN", "MTIWN", "MTSIWN", "MBP", "MBIWP", "MBSIWP"}
    for row in result["schemes"].values():
        assert row["us_per_step"] > 0 and row["rollouts_per_s"] > 0
    assert result["pinocchio_mbp_us_per_step"] > 0
    batch = result["batch"]
    assert batch["cores"] >= 1 and batch["steps_per_s_1core"] > 0 and batch["steps_per_s_all"] > 0
    assert result["steps_per_rollout"] == 1823
    assert {"rollout_first_call_s", "batch_first_call_s", "from_cache"} <= set(result["compile"])
    panda = result["arms"]["panda"]
    assert set(panda["schemes"]) == set(result["schemes"]) and panda["steps_per_rollout"] == 1096
    assert panda["pinocchio_mbp_us_per_step"] > 0 and panda["compiled_step_from_python_us"] > 0
    assert panda["batch"]["steps_per_s_1core"] > 0
