"""What an experiment's arm is, before any run: its joints in q0's order with their limits, the
locked joints and where they are held, the task frame and f(q0), the degree of redundancy n − m,
the gravity torque g(q0) against the torque limits; and the warnings a run deserves (a task with
no redundancy, gravity alone beyond a torque limit, a bounded run whose task gave way)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mintorque.robots.base import Robot

#: how many frames `inspect` lists (the most end-effector-like first)
SHOWN_FRAMES = 12


def joint_rows(robot: Robot, q0: np.ndarray) -> list[dict[str, Any]]:
    """One row per joint, in q0's order: name, kind, q0 (deg, or m for a slide), its range, speed and
    torque limits, g_i(q0) and |g_i(q0)| / τmax_i."""
    names = list(getattr(robot, "joint_names", ())) or [f"joint{i + 1}" for i in range(robot.n)]
    g = np.asarray(robot.g(q0), dtype=float)
    ranges = robot.position_limits or ((-math.inf, math.inf),) * robot.n
    speeds = robot.velocity_limits or (math.inf,) * robot.n
    torques = robot.torque_limits or (math.inf,) * robot.n
    rows = []
    for i, name in enumerate(names):
        slides = robot.prismatic[i]
        scale = 1.0 if slides else 180.0 / math.pi
        rows.append(
            {
                "joint": name,
                "kind": "prismatic" if slides else "revolute",
                "unit": "m" if slides else "deg",
                "q0": float(q0[i]) * scale,
                "lower": float(ranges[i][0]) * scale,
                "upper": float(ranges[i][1]) * scale,
                "speed_limit": float(speeds[i]) * scale,
                "torque_limit": float(torques[i]),
                "gravity": _clean(float(g[i])),
                "gravity_ratio": abs(_clean(float(g[i]))) / float(torques[i]),
            }
        )
    return rows


def _clean(value: float, tiny: float = 1e-9) -> float:
    """`value` with round-off below `tiny` (and −0) shown as 0."""
    return 0.0 if abs(value) < tiny else value


def json_ready(value: Any) -> Any:
    """`value` with every non-finite float as None (JSON has no inf)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
    return value


def start_warnings(robot: Robot, q0: np.ndarray) -> list[str]:
    """What a user must know before running: no redundancy (n = m: every scheme gives the same
    run), and a joint whose gravity torque alone exceeds its limit at the start."""
    said = []
    if robot.n == robot.m:
        said.append(
            f"the task has {robot.m} rows for {robot.n} joints: no redundancy (every scheme gives one run)"
        )
    for row in joint_rows(robot, q0):
        if row["gravity_ratio"] > 1:
            said.append(
                f"gravity alone needs |τ| = {abs(row['gravity']):.4g} N·m of joint {row['joint']} at q0, "
                f"beyond its limit {row['torque_limit']:.4g} N·m"
            )
    return said


def run_warnings(relaxed: int, samples: int, name: str = "the run") -> list[str]:
    """A bounded run whose task gave way (relaxed at `relaxed` of its `samples` steps)."""
    if relaxed <= 0:
        return []
    return [
        f"{name}: the task gave way at {relaxed:,} of {samples:,} steps (the limits came first; "
        "its tracking error is that of the relaxed task)"
    ]


def frame_of(robot: Robot) -> str:
    """The task frame's name (the planar arms': the end effector)."""
    model, frame = getattr(robot, "model", None), getattr(robot, "frame", None)
    return str(model.frames[frame].name) if model is not None and frame is not None else "end effector"


def summary(robot: Robot, q0: np.ndarray) -> dict[str, Any]:
    """Everything `mintorque inspect` shows, as plain values (JSON-ready)."""
    from mintorque.robots.urdf import ranked_frames

    model = getattr(robot, "model", None)
    frames = ranked_frames(model) if model is not None else []
    x0 = np.asarray(robot.f(q0), dtype=float)
    rows = robot.position_rows
    return {
        "arm": robot.describe(),
        "source": getattr(robot, "source", None),
        "joints": joint_rows(robot, q0),
        "locked": [{"joint": name, "held_at": 0.0} for name in getattr(robot, "locked_joints", ())],
        "frame": frame_of(robot),
        "task_rows": robot.m,
        "redundancy": robot.n - robot.m,
        "x0": [_clean(float(v), 1e-12) for v in x0[:rows]],
        "orientation0": [_clean(float(v), 1e-12) for v in x0[rows:]] if robot.pose else None,
        "frames": frames[:SHOWN_FRAMES],
        "frame_count": len(frames),
        "warnings": start_warnings(robot, q0),
    }


def _number(value: float, digits: int = 4) -> str:
    return "—" if not math.isfinite(value) else f"{value:.{digits}g}"


def format_summary(info: dict[str, Any]) -> str:
    """`summary` as the lines `mintorque inspect` prints."""
    lines = [f"arm: {info['arm']}" + (f" ({info['source']})" if info["source"] else "")]
    n = len(info["joints"])
    lines.append(
        f"task: frame {info['frame']}, {info['task_rows']} rows; redundancy n − m = {n} − "
        f"{info['task_rows']} = {info['redundancy']}"
    )
    lines.append("f(q0) = (" + ", ".join(f"{v:.9g}" for v in info["x0"]) + ") m")
    if info["orientation0"] is not None:
        lines.append(
            "orientation at q0 (rotation vector) = ("
            + ", ".join(f"{v:.6g}" for v in info["orientation0"])
            + ") rad"
        )
    header = (
        "#",
        "joint",
        "kind",
        "q0",
        "lower",
        "upper",
        "speed limit",
        "torque limit",
        "g(q0)",
        "|g|/τmax",
    )
    table = [header]
    for i, row in enumerate(info["joints"]):
        unit = row["unit"]
        table.append(
            (
                str(i + 1),
                row["joint"],
                row["kind"],
                f"{row['q0']:.6g} {unit}",
                f"{_number(row['lower'])} {unit}" if math.isfinite(row["lower"]) else "—",
                f"{_number(row['upper'])} {unit}" if math.isfinite(row["upper"]) else "—",
                f"{_number(row['speed_limit'])} {unit}/s" if math.isfinite(row["speed_limit"]) else "—",
                f"{_number(row['torque_limit'])} N·m" if math.isfinite(row["torque_limit"]) else "—",
                f"{row['gravity']:.4g} N·m",
                _number(row["gravity_ratio"], 3) if math.isfinite(row["torque_limit"]) else "—",
            )
        )
    widths = [max(len(r[c]) for r in table) for c in range(len(header))]
    lines.append(
        "joints, in q0's order (q0_deg gives the revolute ones in degrees; robot.q0 all in rad and m):"
    )
    lines += [
        "  " + "  ".join(cell.ljust(w) for cell, w in zip(r, widths, strict=True)).rstrip() for r in table
    ]
    if info["locked"]:
        names = ", ".join(j["joint"] for j in info["locked"])
        lines.append(f"locked (robot.lock), each held at q = 0 (its URDF origin): {names}")
    if info["frames"]:
        more = f", … ({info['frame_count']} in all)" if info["frame_count"] > len(info["frames"]) else ""
        lines.append("frames, the end-effector-like first: " + ", ".join(info["frames"]) + more)
    lines += [f"warning: {w}" for w in info["warnings"]]
    return "\n".join(lines)
