"""The metrics table's cells (the terminal's and the page's), and the tables as printed."""

from __future__ import annotations

import io

import pytest
from rich.console import Console

from mintorque.report.table import COLUMNS, cells, print_bench, print_fitted, print_table, text_table


def _cell(row: dict, key: str) -> str:
    return cells(row)[[k for k, _, _ in COLUMNS].index(key)]


def test_a_bounded_run_says_where_its_task_gave_way() -> None:
    row = {"path": "long", "method": "MBP", "damping": 0.0, "preview": 100, "bounded": True}
    assert _cell({**row, "relaxed_steps": 0}, "bounded") == "yes"
    assert _cell({**row, "relaxed_steps": 59}, "bounded") == "yes, task relaxed at 59 steps"
    assert _cell({**row, "bounded": False}, "bounded") == "no"
    assert _cell({**row, "peak_tracking_error": 0.00125}, "peak_tracking_error") == "1.250"


def _rows() -> list[dict]:
    """Rows with numbers as wide as a diverged or a long run gives."""
    base = {"path": "long", "damping": 10.0, "preview": 100, "bounded": True, "relaxed_steps": 59}
    values = {
        "peak_torque_norm": 123456.789,
        "torque_norm_sq_integral": 98765.4321,
        "impulse": 1234.5678,
        "work": 987.654,
        "peak_joint_speed": 12.3456,
        "final_joint_speed": 0.012345,
        "peak_tracking_error": 0.00123456,
        "peak_orientation_error": float("nan"),
        "peak_speed_ratio": 1.2345,
        "peak_torque_ratio": 0.98765,
        "min_position_margin": -0.123,
        "cost_ratio": 1.2345,
        "diverged": False,
    }
    return [{**base, **values, "method": m} for m in ("MTN", "MBP", "MTSIWN")] + [
        {**base, **values, "method": "MBP", "peak_torque_norm": 1.5e147, "diverged": True}
    ]


def _bench() -> dict:
    schemes = {m: {"us_per_step": 2.123456, "rollouts_per_s": 1234567.0} for m in ("MTN", "MBP", "MBSIWP")}
    batch = {"cores": 2, "rollouts": 1000, "steps_per_s_1core": 1.234e7, "steps_per_s_all": 2.345e7}
    arm = {
        "schemes": schemes,
        "windows": {"rl": {"us_per_step": 2.5, "policy_us_per_step": 0.04, "policy_us_per_evaluation": 1.0}},
        "pinocchio_mbp_us_per_step": 120.0,
        "numpy_mbp_us_per_step": 300.0,
        "compiled_step_from_python_us": 12.5,
        "steps_per_rollout": 1096,
        "batch": {**batch, "scaling": 1.9},
        "bounded": {"MTN": {"us_per_step": 12.345, "ratio": 5.67, "qp_fraction": 0.023}},
    }
    return {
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
        "machine": {"cpu": "a processor with a long name " * 4, "cores": 2, "python": "3.11"},
    }


#: the numbers of `_rows` and `_bench` as the tables write them
NUMBERS = ("123456.79", "98765.4", "1234.57", "1.5e+147", "1.235", "-0.123", "0.0123")
BENCH_NUMBERS = ("1,234,567", "12,340,000", "23,450,000", "2.123", "12.345", "5.67×", "400.0", "57")


def _printed(console_options: dict) -> str:
    console = Console(file=io.StringIO(), color_system=None, **console_options)
    print_table(_rows(), "mintorque: a title", console)
    print_bench(_bench(), console)
    return console.file.getvalue()  # type: ignore[attr-defined]


def test_off_a_terminal_a_table_keeps_every_digit_on_one_line() -> None:
    """A pipe or a file (`mintorque bench | cat`): each table at its own width, each row one line."""
    text = _printed({})  # a file: not a terminal, rich's 80 columns by default
    assert "…" not in text
    for number in (*NUMBERS, *BENCH_NUMBERS):
        assert number in text
    rows = [line for line in text.splitlines() if line.startswith("│") and "long" in line]
    assert len(rows) == 4 and all("yes, task relaxed at 59 steps" in row for row in rows)
    assert "MBP bounded, NumPy + ProxSuite (QP on 2 % of steps)" in text  # a label, whole
    assert "a processor with a long name " * 4 in text  # a line of text, not wrapped
    # the units are text, not rich markup that would vanish
    for unit in ("[mm]", "[rad/s]", "[rad]", "[N·m]", "[mrad]"):
        assert unit in text


@pytest.mark.parametrize("width", [40, 100, 300])
def test_on_a_terminal_numbers_are_never_cut(width: int) -> None:
    """On a terminal the tables take its width; labels may wrap, numbers never: a table that cannot
    fit its numbers is printed as wide as they need."""
    text = _printed({"force_terminal": True, "width": width})
    assert "…" not in text
    for number in (*NUMBERS, *BENCH_NUMBERS):
        assert number in text
    widths = [len(line) for line in text.splitlines() if line.startswith(("┏", "└"))]
    if width == 300:
        assert max(widths) <= width
    else:
        assert "MBP" in text and max(widths) > width  # the metrics table needs more than 100


def test_a_table_of_text_folds_its_labels_and_keeps_its_numbers() -> None:
    table = text_table("t", ["label", "a number"], [["MBP, Pinocchio + NumPy reference", "-123456.789"]])
    console = Console(file=io.StringIO(), force_terminal=True, width=24, color_system=None)
    print_fitted(table, console)
    text = console.file.getvalue()  # type: ignore[attr-defined]
    assert "-123456.789" in text and "…" not in text
    assert "MBP, Pinocchio" not in text and all(word in text for word in ("Pinocchio", "reference"))
