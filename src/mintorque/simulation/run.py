"""The record of one closed-loop run: its time series and what produced it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mintorque.metrics import compute_metrics
from mintorque.robots.base import Array, Robot
from mintorque.schemes.scheme import Scheme
from mintorque.tasks.line import LineTask


@dataclass(eq=False)  # runs are records, compared by identity, not by their arrays
class Run:
    """Samples k = 0 … K−1 of a run: t_k, q_k, q̇_k, q̈_k, τ_k, x_k = f(q_k), x_d(t_k).

    A run that diverged stops at the first sample whose state was non-finite or faster than
    the divergence speed; the samples before it are kept.
    """

    robot: Robot
    task: LineTask
    scheme: Scheme
    t: Array
    q: Array
    qd: Array
    qdd: Array
    tau: Array
    x: Array
    x_d: Array
    diverged: bool
    extra: dict[str, object] = field(default_factory=dict)

    @property
    def samples(self) -> int:
        return len(self.t)

    def metrics(self) -> dict[str, float | bool]:
        """The metrics of the run (see :mod:`mintorque.metrics`)."""
        return compute_metrics(self.tau, self.qd, self.x, self.x_d, self.scheme.ts, self.diverged)

    def results(self) -> dict[str, object]:
        """The metrics, then what else the run recorded (`extra`: window statistics, deviation
        from the ideal run, …), with `relaxed_steps` counted for a bounded run."""
        out: dict[str, object] = dict(self.metrics())
        if self.extra.get("bounded"):
            out["relaxed_steps"] = len(self.extra.get("relaxed_steps", []))  # type: ignore[arg-type]
        out.update({k: v for k, v in self.extra.items() if k not in ("plant", "bounded", "relaxed_steps")})
        return out

    def columns(self) -> dict[str, Array]:
        """The time series as named columns (t, q1 …, qd1 …, qdd1 …, tau1 …, x1 …, xd1 …)."""
        cols: dict[str, Array] = {"t": self.t}
        for name, data in (
            ("q", self.q),
            ("qd", self.qd),
            ("qdd", self.qdd),
            ("tau", self.tau),
            ("x", self.x),
            ("x_d", self.x_d),
        ):
            for i in range(data.shape[1]):
                cols[f"{name}{i + 1}"] = data[:, i]
        return cols

    def write_csv(self, path: str) -> None:
        cols = self.columns()
        np.savetxt(
            path,
            np.column_stack(list(cols.values())),
            delimiter=",",
            header=",".join(cols),
            comments="",
            fmt="%.10g",
        )
