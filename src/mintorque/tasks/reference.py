"""What a scheme reads of the task at one control step."""

from __future__ import annotations

from dataclasses import dataclass

from mintorque.robots.base import Array


@dataclass(frozen=True)
class TaskReference:
    """Desired task motion at t_k: x_d(t_k), ẋ_d(t_k), ẍ_d(t_k), and ẍ_d(t_k + T) for a preview
    (for a preview of N > 1 steps, ẍ_d(t_k + j T) for j = 1 … N as N rows)."""

    x: Array
    xd: Array
    xdd: Array
    xdd_preview: Array
