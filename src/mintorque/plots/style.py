"""One colour and line style per scheme, used by every figure."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

COLORS = {
    "MTN": "#d62728",
    "MBP": "#1f77b4",
    "MTIWN": "#ff7f0e",
    "MBIWP": "#2ca02c",
    "MTSIWN": "#9467bd",
    "MBSIWP": "#8c564b",
    "MTNB": "#e377c2",
    "MBPB": "#17becf",
    "RH": "#bcbd22",
    "PTR": "#7f3fbf",
    "OPT": "#000000",
}
#: the changing windows of `mintorque evaluate-preview` (the best fixed window is black, dashed)
WINDOW_COLORS = {
    "adaptive": "#ff7f0e",
    "learned": "#2ca02c",
    "rl": "#d62728",
    "RH": "#bcbd22",
    "RH-long": "#8c564b",
}
#: instantaneous schemes dashed, preview schemes solid
LINESTYLES = {
    **{m: "--" for m in ("MTN", "MTIWN", "MTSIWN", "MTNB")},
    **{m: "-" for m in ("MBP", "MBIWP", "MBSIWP", "MBPB")},
    "PTR": "-.",
    "OPT": ":",
}


def color(method: str) -> str:
    return COLORS.get(method, "#7f7f7f")


def linestyle(method: str) -> str:
    return LINESTYLES.get(method, "-")
