"""Results on disk and on the terminal: metrics.csv, time series, index.html, the table."""

from mintorque.report.html import write_index
from mintorque.report.outputs import run_filename, run_row, write_rows
from mintorque.report.table import metrics_table, print_table

__all__ = [
    "metrics_table",
    "print_table",
    "run_filename",
    "run_row",
    "write_index",
    "write_rows",
]
