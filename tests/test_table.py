"""The metrics table's cells (the terminal's and the page's)."""

from __future__ import annotations

from mintorque.report.table import COLUMNS, cells


def _cell(row: dict, key: str) -> str:
    return cells(row)[[k for k, _, _ in COLUMNS].index(key)]


def test_a_bounded_run_says_where_its_task_gave_way() -> None:
    row = {"path": "long", "method": "MBP", "damping": 0.0, "preview": 100, "bounded": True}
    assert _cell({**row, "relaxed_steps": 0}, "bounded") == "yes"
    assert _cell({**row, "relaxed_steps": 59}, "bounded") == "yes, task relaxed at 59 steps"
    assert _cell({**row, "bounded": False}, "bounded") == "no"
    assert _cell({**row, "peak_tracking_error": 0.00125}, "peak_tracking_error") == "1.250"
