"""A chunk of a sweep: its rollouts run (compiled batches where they can, one by one where
not), each a row, failed or not; a pure function of the sweep and the chunk's index."""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from mintorque.exceptions import MintorqueError, WorkspaceError
from mintorque.experiment import Experiment, build, parse_config
from mintorque.metrics import LIMIT_METRICS, METRIC_NAMES
from mintorque.robots.planar import PlanarArm
from mintorque.simulation.loop import sample_count
from mintorque.sweeps.spec import Kind, Sweep
from mintorque.tasks.line import LineTask
from mintorque.tasks.pose import PoseTask

if TYPE_CHECKING:
    import pyarrow as pa


STATUSES = ("ok", "diverged", "failed")


def metric_columns(joints: int) -> list[str]:
    """The metric columns of a row: metrics.csv's, then `samples` and the optional ones."""
    per_joint = [f"peak_torque_j{i + 1}" for i in range(joints)]
    windows = ["preview_mean", "preview_min", "preview_max"]
    optional = ["peak_deviation_from_ideal", "relaxed_steps"]
    return [*METRIC_NAMES, *per_joint, "diverged", "samples", *windows, *optional]


def schema(sweep: Sweep) -> pa.Schema:
    """The columns of every chunk file: run, the swept keys, status, error, the metrics."""
    import pyarrow as pa

    types: dict[Kind, pa.DataType] = {
        "float": pa.float64(),
        "int": pa.int64(),
        "str": pa.string(),
        "bool": pa.bool_(),
        "floats": pa.list_(pa.float64()),
        "strs": pa.list_(pa.string()),
    }
    special = {"diverged": pa.bool_(), "samples": pa.int64(), "relaxed_steps": pa.int64()}
    fields = [pa.field("run", pa.int64(), nullable=False)]
    fields += [pa.field(axis.key, types[axis.kind]) for axis in sweep.axes]
    fields += [pa.field("status", pa.string(), nullable=False), pa.field("error", pa.string())]
    fields += [pa.field(name, special.get(name, pa.float64())) for name in metric_columns(sweep.joints)]
    return pa.schema(fields)


@dataclass(frozen=True)
class ChunkResult:
    """The rows of one chunk, the process that computed them and its compute time [s]."""

    index: int
    table: pa.Table
    pid: int
    seconds: float


def _line(e: Experiment) -> LineTask | None:
    """The line of a rollout the compiled batch can run: a line, or a pose task holding its start
    orientation along a line (the batch holds the start orientation); None otherwise."""
    task = e.task
    if isinstance(task, PoseTask) and not task.turns:
        task = task.position
    return task if isinstance(task, LineTask) else None


def _batchable(e: Experiment) -> bool:
    from mintorque.fast import supports

    # the batch runs one window policy for all its rollouts: a changing window runs on its own
    fixed = e.scheme.window is None and e.receding is None  # a receding horizon runs on its own too
    return supports(e.robot) and e.plant == "ideal" and fixed and _line(e) is not None


def _in_batch_reach(e: Experiment) -> bool:
    """Whether run_batch's exact line check accepts this rollout (it rejects a whole batch)."""
    from mintorque.fast.simulate import check_lines

    line = _line(e)
    assert line is not None
    try:
        check_lines(e.robot, np.asarray([line.x0]), np.asarray([line.direction]), np.asarray([line.length]))
    except WorkspaceError:
        return False
    return True


def _batch_key(e: Experiment) -> tuple[tuple[str, tuple[int, ...], bytes], ...]:
    """What rollouts run together in one compiled batch share: every field of the arm's record and
    of its limits, exactly, whether they are kept, and whether PTR runs (a batch runs it in all
    its rollouts or in none) with which K_V."""
    from mintorque.fast.simulate import arm_record, limits_record

    ptr = e.scheme.info.next_torque
    records = (*arm_record(e.robot), *limits_record(e.robot), e.bounded, ptr, e.scheme.kv if ptr else 0.0)
    return tuple((a.dtype.str, a.shape, a.tobytes()) for a in map(np.asarray, records))


def _failure(error: BaseException) -> str:
    text = str(error).splitlines()[0] if str(error) else ""
    return text if isinstance(error, MintorqueError) else f"{type(error).__name__}: {text}"


def _run_batch(group: list[Experiment], joints: int) -> list[dict[str, Any]]:
    """Metrics of rollouts of one arm, run together by the compiled batch on one thread."""
    from mintorque.fast import BatchControl, run_batch

    s = [e.scheme for e in group]
    lines = [line for line in map(_line, group) if line is not None]
    assert len(lines) == len(group)  # `_batchable`
    cols = run_batch(
        group[0].robot,
        np.stack([e.q0 for e in group]),
        np.asarray([task.direction for task in lines]),
        np.asarray([task.length for task in lines]),
        np.asarray([task.accel for task in lines]),
        BatchControl(
            method=[x.method for x in s],
            damping=np.asarray([x.damping for x in s]),
            preview=np.asarray([x.preview for x in s]),
            preview_steps=np.asarray([x.preview_steps for x in s]),
            weights=np.asarray([x.weights for x in s]),
            kp=np.asarray([x.kp for x in s]),
            kd=np.asarray([x.kd for x in s]),
            ts=np.asarray([x.ts for x in s]),
            hold=np.asarray([e.hold for e in group]),
            gravity_compensation=np.asarray([x.gravity_compensation for x in s]),
            bounded=group[0].bounded,
            kv=group[0].scheme.kv,  # one K_V per batch (`_batch_key`)
        ),
        threads=1,
    )
    names = [name for name in metric_columns(joints) if name in cols]
    return [{name: cols[name][i].item() for name in names} for i in range(len(group))]


def _run_one(e: Experiment) -> dict[str, Any]:
    from mintorque.runner import compiled_simulator

    run = compiled_simulator(e)
    row = run.results()
    out = {name: row[name] for name in metric_columns(run.robot.n) if name in row}
    out["samples"] = run.samples
    return out


#: a sweep of at least this many rollouts is announced with an estimate of its time
LARGE_SWEEP = 100_000
#: rough cost of one control step [s]: compiled batches (ideal plant, no bounds) of planar and
#: of URDF arms, and every other rollout (MuJoCo, torque bounds), from `mintorque bench` on a
#: 2-core machine
STEP_SECONDS = {"planar": 1.5e-6, "chain": 5e-6, "other": 4e-4}


def estimate(sweep: Sweep, workers: int | None) -> str:
    """One line: the sweep's rollouts and chunks, and a rough time from its first rollout
    (on `workers` processes; None: a cluster, whose size is not known here)."""
    line = f"{sweep.size:,} rollouts in {sweep.chunks:,} chunks"
    if workers is None:
        return line
    try:
        e = build(parse_config(sweep.config(sweep.rows(0, 1)[0])))
    except MintorqueError:
        return line
    steps = sample_count(e.task, e.scheme.ts, e.hold)
    kind = "other" if not _batchable(e) else "planar" if isinstance(e.robot, PlanarArm) else "chain"
    cost = STEP_SECONDS[kind]
    seconds = sweep.size * steps * cost / max(workers, 1)
    return f"{line}, about {_duration(seconds)} on {workers} workers ({steps:,} steps each)"


def _duration(seconds: float) -> str:
    for unit, size in (("days", 86400.0), ("hours", 3600.0), ("minutes", 60.0)):
        if seconds >= 2 * size:
            return f"{seconds / size:,.0f} {unit}"
    return f"{seconds:.0f} s"


def evaluate_chunk(sweep: Sweep, index: int) -> ChunkResult:
    """Run the rollouts of chunk `index`; every rollout gives a row, failed or not."""
    import pyarrow as pa

    started = time.perf_counter()
    runs = sweep.chunk_runs(index)
    rows: list[dict[str, Any]] = []
    built: dict[int, Experiment] = {}
    for run, values in zip(runs, sweep.rows(runs.start, runs.stop), strict=True):
        rows.append({"run": run, **values, "status": "failed", "error": None})
        try:
            built[len(rows) - 1] = build(parse_config(sweep.config(values)), name=f"run{run}")
        except Exception as error:  # a rollout that cannot be built is a row saying why
            rows[-1]["error"] = _failure(error)
    groups: dict[tuple[tuple[str, tuple[int, ...], bytes], ...], list[int]] = {}
    singles = []
    for i, e in built.items():
        if _batchable(e) and _in_batch_reach(e):
            groups.setdefault(_batch_key(e), []).append(i)
        else:
            singles.append(i)
    for members in groups.values():
        # Every rollout here is built (its inputs checked) and in the batch's reach, so run_batch's
        # own checks pass but for one: it checks the line again from its own x0 (its start
        # kinematics, not f(q0)) and its own renormalised u, which can differ from the task's in
        # the last bit, so a line ending at the workspace's edge can pass `_in_batch_reach` and be
        # refused there. Its refusal is the whole batch's: run them one by one instead.
        try:
            metrics = _run_batch([built[i] for i in members], sweep.joints)
        except MintorqueError:
            singles.extend(members)
            continue
        for i, m in zip(members, metrics, strict=True):
            rows[i].update(m)
    for i in sorted(singles):
        try:
            rows[i].update(_run_one(built[i]))
        except Exception as error:  # a rollout that raises is a row saying so
            rows[i]["error"] = _failure(error)
    for row in rows:
        if row["error"] is None:
            row["status"] = "diverged" if row["diverged"] else "ok"
        for name in LIMIT_METRICS:  # a limit the arm does not have: an empty cell, not NaN
            if isinstance(row.get(name), float) and math.isnan(row[name]):
                row[name] = None
    table = pa.Table.from_pylist(rows, schema=schema(sweep))
    return ChunkResult(index, table, os.getpid(), time.perf_counter() - started)
