"""`mintorque bench --json`: the object's shape (a benchmark, so no test fails on a time)."""

from __future__ import annotations

import json

import pytest

from mintorque.cli import run


@pytest.mark.slow
def test_bench_json(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    import mintorque.bench

    # short receding horizons: building the Panda's 40-knot linearisation alone takes half a minute
    monkeypatch.setattr(mintorque.bench, "HORIZONS", (("RH", 4), ("RH-long", 6)))
    assert run(["bench", "--json", "--full", "--repeat", "3", "--batch-size", "20"]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""  # no progress off a terminal
    result = json.loads(captured.out)
    eight = {"MTN", "MTIWN", "MTSIWN", "MBP", "MBIWP", "MBSIWP", "MTNB", "MBPB"}
    assert set(result["schemes"]) == eight | {"MBP-N2", "MBP-N4", "MBP-N8", "RH", "RH-long"}
    assert set(result["bounded"]) == eight | {"PTR"}
    ptr = result["bounded"]["PTR"]
    assert ptr["us_per_step"] > 0 and ptr["ratio_to_mbp"] > 1 and ptr["relaxed_fraction"] == 0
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
    for row in (result, panda):
        assert set(row["windows"]) == {"adaptive", "learned", "rl", "lookahead"}
        assert all(w["us_per_step"] > 0 for w in row["windows"].values())
    assert result["repeat"] == 3 and result["batch_size"] == 20


@pytest.mark.slow
def test_bench_measures_what_is_selected(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["bench", "--json", "--arm", "panda", "--scheme", "MTN", "--section", "rollouts"]
    assert run([*argv, "--section", "bounded", "--repeat", "3"]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    result = json.loads(captured.out)
    assert "schemes" not in result and "batch" not in result  # the 3R not measured
    panda = result["arms"]["panda"]
    assert set(panda["schemes"]) == set(panda["bounded"]) == {"MTN"}
    assert "windows" not in panda and "batch" not in panda and "pinocchio_mbp_us_per_step" not in panda
    assert panda["bounded"]["MTN"]["ratio"] > 0 and panda["steps_per_rollout"] == 1096
    assert result["selected"] == {"arms": ["panda"], "schemes": ["MTN"], "sections": ["rollouts", "bounded"]}
    assert run(argv[:1] + argv[2:]) == 0  # the same as tables
    text = capsys.readouterr().out
    assert "rollouts, Franka Panda" in text and "MTN" in text and "MBP" not in text


def test_bench_choices_are_the_benchmarks(capsys: pytest.CaptureFixture[str]) -> None:
    import click

    from mintorque import bench
    from mintorque.cli import bench as command

    choices = {p.name: tuple(p.type.choices) for p in command.params if isinstance(p.type, click.Choice)}
    assert choices == {"arms": bench.ARMS, "schemes": bench.SCHEMES, "sections": bench.SECTIONS}
    assert set(bench.DEFAULT_SCHEMES) < set(bench.SCHEMES)
    for flag, bad in (("--arm", "ur5"), ("--scheme", "XYZ"), ("--section", "everything")):
        assert run(["bench", flag, bad]) == 2
        err = capsys.readouterr().err
        assert err.startswith("mintorque: error: ") and bad in err and err.count("\n") == 1
    with pytest.raises(ValueError, match="unknown arm ur5"):
        bench.run_bench(arms=["ur5"])


def test_bench_partial_tables() -> None:
    import io

    from rich.console import Console

    from mintorque.bench import complete, print_partial

    arm = {
        "schemes": {"MTN": {"us_per_step": 2.0, "rollouts_per_s": 274.0}},
        "bounded": {"MTN": {"us_per_step": 3.0, "qp_fraction": 0.5, "ratio": 1.5}},
        "pinocchio_mbp_us_per_step": 120.0,
        "speedup_vs_pinocchio": {"MTN": 60.0},
        "steps_per_rollout": 1096,
    }
    result = {
        "arms": {"panda": arm},
        "compile": {"panda_rollout_first_call_s": 0.25, "from_cache": True, "cache_dir": "x"},
        "repeat": 5,
        "selected": {"arms": ["panda"], "schemes": ["MTN"], "sections": ["rollouts", "bounded", "step"]},
        "machine": {"cpu": "cpu", "cores": 2, "python": "3.11"},
    }
    assert not complete(result)
    out = io.StringIO()
    print_partial(result, Console(file=out, width=200))
    text = out.getvalue()
    assert (
        "seed's 3R" not in text and "rollouts, Franka Panda (7 joints), its default line (1096 steps)" in text
    )
    rows = [[c.strip() for c in line.split("│")[1:-1]] for line in text.splitlines() if "│ MTN" in line]
    assert rows == [["MTN", "2.000", "274.0", "3.000", "0.500", "1.500", "60.0"]]
    assert "pinocchio mbp µs per step" in text and "Panda rollout 0.25 s" in text


def test_bench_table_shows_both_arms() -> None:
    import io

    from rich.console import Console

    from mintorque.report.table import print_bench

    schemes = {
        "MTN": {"us_per_step": 2.0, "rollouts_per_s": 10.0},
        "MBP": {"us_per_step": 4.0, "rollouts_per_s": 5.0},
    }
    batch = {"cores": 2, "rollouts": 10, "steps_per_s_1core": 1e5, "steps_per_s_all": 2e5, "scaling": 2.0}
    windows = {
        "lookahead": {"us_per_step": 35.25, "policy_us_per_step": 31.25},
        "rl": {"us_per_step": 2.5, "policy_us_per_step": 0.04, "policy_us_per_evaluation": 1.0},
    }
    arm = {
        "schemes": schemes,
        "windows": windows,
        "pinocchio_mbp_us_per_step": 120.0,
        "numpy_mbp_us_per_step": 300.0,
        "compiled_step_from_python_us": 12.5,
        "steps_per_rollout": 1096,
        "batch": batch,
    }
    result = {
        **arm,
        "steps_per_rollout": 1823,
        "bounded_mbp_us_per_step": 400.0,
        "bounded_mbp_qp_fraction": 0.02,
        "arms": {"panda": arm},
        "compile": {
            "rollout_first_call_s": 0.1,
            "batch_first_call_s": 0.2,
            "from_cache": True,
            "cache_dir": "x",
        },
        "repeat": 3,
        "machine": {"cpu": "cpu", "cores": 2, "python": "3.11"},
    }
    out = io.StringIO()
    print_bench(result, Console(file=out, width=200))
    text = out.getvalue()
    assert "seed's 3R, long path (1823 steps)" in text and "Franka Panda (7 joints)" in text
    assert "12.50" in text and "400.0" in text and text.count("MBP, Pinocchio + NumPy") == 2
    assert " 60 " in text and " 30 " in text  # 120 µs / 2 µs and / 4 µs
    assert text.count("window policies") == 2
    rows = [[c.strip() for c in line.split("│")[1:-1]] for line in text.splitlines() if line.count("│") == 5]
    assert [r for r in rows if r[0] == "rl"] == [["rl", "2.50", "0.04", "1.00"]] * 2
    assert [r for r in rows if r[0] == "lookahead"] == [["lookahead", "35.25", "31.25", "—"]] * 2
