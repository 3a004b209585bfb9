"""The record of one closed-loop run: its time series and what produced it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mintorque.metrics import compute_metrics
from mintorque.robots.base import Array, Robot
from mintorque.robots.limits import joint_limits
from mintorque.schemes.objectives import Weighting
from mintorque.schemes.registry import PTR
from mintorque.schemes.scheme import Scheme
from mintorque.tasks.base import Task

#: the method of a run that is the whole-trajectory optimum
OPTIMUM = "OPT"


@dataclass(frozen=True)
class Origin:
    """What produced a run: a scheme (its method, W, damping d, window p and previewed steps N)
    or the whole-trajectory optimum (`method = "OPT"`, rest-to-rest or not), the plant that
    integrated it, and whether the torque limits were enforced. `label` names it in figures."""

    method: str
    weighting: Weighting
    damping: float = 0.0
    #: p (0 for an instantaneous scheme), or the window policy's name when p changes
    preview: int | str = 0
    plant: str = "ideal"
    bounded: bool = False
    rest: bool = False
    label: str = ""
    #: N, the previewed steps (0 for an instantaneous scheme and the optimum)
    preview_steps: int = 0

    @classmethod
    def of(cls, scheme: Scheme, plant: str = "ideal", bounded: bool = False) -> Origin:
        """The origin of a run of `scheme`."""
        w = scheme.info.weighting
        return cls(
            scheme.method,
            w,
            scheme.damping,
            scheme.preview_name,
            plant,
            bounded,
            False,
            scheme.label(),
            scheme.previewed,
        )

    @classmethod
    def optimum(cls, weighting: Weighting, rest: bool = False, bounded: bool = False) -> Origin:
        """The origin of a whole-trajectory optimum."""
        label = f"{OPTIMUM} (W = {weighting.label}{', rest' if rest else ''})"
        return cls(OPTIMUM, weighting, 0.0, 0, "ideal", bounded, rest, label)

    @property
    def optimal(self) -> bool:
        return self.method == OPTIMUM


@dataclass(eq=False)  # runs are records, compared by identity, not by their arrays
class Run:
    """Samples k = 0 … K−1 of a run: t_k, q_k, q̇_k, q̈_k, τ_k, x_k = f(q_k), x_d(t_k), sampled
    every T_s = `ts`, and what produced them (`origin`; `scheme` for a scheme's run, None for
    the optimum). For a pose task x and x_d are the positions (the first rows), and
    `orientation_error` holds ‖log(R_dᵀ R_k)‖ (rad) of each sample (None for a position task).
    `extra` holds what the run measured besides the metrics (window statistics, deviation from
    the ideal run, the steps where a bounded scheme relaxed the task, the optimum's solver
    status, …).

    A run that diverged stops at the first sample whose state was non-finite or faster than
    the divergence speed; the samples before it are kept.
    """

    robot: Robot
    task: Task
    origin: Origin
    ts: float
    t: Array
    q: Array
    qd: Array
    qdd: Array
    tau: Array
    x: Array
    x_d: Array
    diverged: bool
    extra: dict[str, object] = field(default_factory=dict)
    scheme: Scheme | None = None
    orientation_error: Array | None = None
    #: the metrics as the engine accumulated them while it ran (the compiled rollout's, equal to
    #: `compute_metrics` of the series to round-off, tested); None: computed from the series. Not
    #: an argument: a run made from another (`dataclasses.replace`) computes its own
    computed: dict[str, float | bool] | None = field(default=None, init=False)

    @property
    def samples(self) -> int:
        return len(self.t)

    def metrics(self) -> dict[str, float | bool]:
        """The metrics of the run (see :mod:`mintorque.metrics`): those its engine accumulated,
        or computed from its series."""
        if self.computed is not None:
            return dict(self.computed)
        limits = joint_limits(self.robot)
        series = (self.tau, self.qd, self.x, self.x_d)
        return compute_metrics(*series, self.ts, self.diverged, self.q, limits, self.orientation_error)

    def results(self) -> dict[str, object]:
        """The metrics, then what else the run recorded (`extra`: window statistics, deviation
        from the ideal run, …), with `relaxed_steps` counted for a run that keeps limits (a bounded
        one, PTR)."""
        out: dict[str, object] = dict(self.metrics())
        if self.origin.bounded or self.origin.method == PTR:
            out["relaxed_steps"] = len(self.extra.get("relaxed_steps", []))  # type: ignore[arg-type]
        if self.origin.optimal:
            out.update(weighting=self.origin.weighting.name, rest=self.origin.rest)
        out.update({k: v for k, v in self.extra.items() if k != "relaxed_steps"})
        return out

    def columns(self) -> dict[str, Array]:
        """The time series as named columns (t, q1 …, qd1 …, qdd1 …, tau1 …, g1 … (the gravity
        torque g(q_k), which τ − g of a gravity-compensating scheme leaves out), x1 …, xd1 …, and
        orientation_error for a pose task)."""
        cols: dict[str, Array] = {"t": self.t}
        gravity = (
            self.robot.along(self.robot.g, self.q).reshape(len(self.t), -1) + 0.0  # no −0
            if len(self.t)
            else np.empty((0, self.q.shape[1]))
        )
        for name, data in (
            ("q", self.q),
            ("qd", self.qd),
            ("qdd", self.qdd),
            ("tau", self.tau),
            ("g", gravity),
            ("x", self.x),
            ("x_d", self.x_d),
        ):
            for i in range(data.shape[1]):
                cols[f"{name}{i + 1}"] = data[:, i]
        if self.orientation_error is not None:
            cols["orientation_error"] = self.orientation_error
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
