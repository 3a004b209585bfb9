"""`mintorque bench`: what a control step and a rollout cost, compiled, in NumPy and through Pinocchio.

Every time is the median of repeated runs (`time.perf_counter`). A control step is measured inside
a whole rollout (metrics accumulated, no logging): the seed's long path on its 3R (1823 steps) and
the Panda's default line (1096 steps), so it includes the reference, the checks and the
integration. The Pinocchio step is the MBP step as a Pinocchio user writes it (CRBA, Coriolis
matrix, gravity, frame Jacobian and classical acceleration at q_k and at the preview state, NumPy
for the rest), timed over the states of a run, as is the compiled step called from Python.
`run_bench` measures the arms, schemes and sections it is given, one job at a time (each named to
a progress callback), every compiled call made once before it is timed.
"""

from __future__ import annotations

import functools
import os
import platform
import statistics
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from mintorque.robots.base import Array
from mintorque.robots.planar import SEED_Q0_DEG, PlanarArm
from mintorque.schemes.registry import ALL_ORDER, HORIZONS, MULTI_STEP, PTR
from mintorque.schemes.scheme import Scheme
from mintorque.schemes.window import NAMED, Lookahead, named_policy
from mintorque.tasks.line import LineTask
from mintorque.tasks.reference import TaskReference


def _median_time(fn: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def pinocchio_mbp_step(
    model: Any,
    data: Any,
    frame: int,
    q: Array,
    qd: Array,
    ref: TaskReference,
    scheme: Scheme,
    axes: Sequence[int] = (0, 1),
) -> tuple[Array, Array]:
    """The MBP step (W = I, no damping, ω = 1) with Pinocchio's algorithms and NumPy for the rest,
    with the gains, preview T = p T_s and gravity compensation of `scheme` (an MBP).

    The task is the frame's position on `axes`; with gravity compensation the objective's
    torques leave g out. Returns (q̈_k, τ_k); equal to `scheme.step` on the same arm (tested).
    """
    if (
        scheme.method != "MBP"
        or scheme.damping
        or scheme.previewed != 1
        or tuple(scheme.weights) != (1.0, 1.0)
    ):
        raise ValueError(f"pinocchio_mbp_step: the undamped one-step MBP only, got {scheme.label()}")
    T, kp, kd = scheme.horizon, scheme.kp, scheme.kd
    import pinocchio as pin

    axes = list(axes)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    S = pin.computeCoriolisMatrix(model, data, q, qd).copy()
    g = pin.computeGeneralizedGravity(model, data, q).copy()
    pin.forwardKinematics(model, data, q, qd, np.zeros_like(q))
    pin.updateFramePlacements(model, data)
    x = data.oMf[frame].translation[axes]
    J = pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)[axes]
    h = pin.getFrameClassicalAcceleration(model, data, frame, pin.LOCAL_WORLD_ALIGNED).linear[axes]
    q_plus = q + qd * T
    Mp = pin.crba(model, data, q_plus)
    Mp = np.triu(Mp) + np.triu(Mp, 1).T
    Sp = pin.computeCoriolisMatrix(model, data, q_plus, qd).copy()
    gp = pin.computeGeneralizedGravity(model, data, q_plus).copy()
    Jp = pin.computeFrameJacobian(model, data, q_plus, frame, pin.LOCAL_WORLD_ALIGNED)[axes]
    n = q.shape[0]
    Phi0 = np.hstack((M, np.zeros((n, n))))
    Phi1 = np.hstack((T * Sp, Mp))
    gamma = 0.0 if scheme.gravity_compensation else 1.0
    e0, e1 = S @ qd + gamma * g, Sp @ qd + gamma * gp
    Q = Phi0.T @ Phi0 + Phi1.T @ Phi1
    r = Phi0.T @ e0 + Phi1.T @ e1
    A = np.block([[J, np.zeros_like(J)], [Jp - J, Jp]])
    b = np.concatenate(
        (
            ref.xdd + kd * (ref.xd - J @ qd) + kp * (ref.x - x) - h,
            ref.xdd_preview - (Jp - J) @ qd / T,
        )
    )
    Qinv_At = np.linalg.solve(Q, A.T)
    Qinv_r = np.linalg.solve(Q, r)
    z = Qinv_At @ np.linalg.solve(A @ Qinv_At, b + A @ Qinv_r) - Qinv_r
    qdd = z[:n]
    return qdd, M @ qdd + S @ qd + g


def _machine() -> dict[str, Any]:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as handle:
            for line in handle:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "system": platform.system(),
    }


class _ArmBench:
    """The compiled rollouts of one arm's line task, each scheme's built once per call."""

    def __init__(self, robot: Any, task: LineTask, q0: Array, compensate: bool, limited: Any) -> None:
        from mintorque.fast import rollout as kernels
        from mintorque.fast.simulate import arm_record, joint_token, limits_record
        from mintorque.simulation.loop import sample_count

        self.robot, self.task, self.q0, self.compensate = robot, task, q0, compensate
        self.K, n, m = sample_count(task, 1e-3), robot.n, robot.m
        self.arm, self.token = arm_record(robot), joint_token(robot)
        self.empty = kernels.empty_logs(n, m)
        self.metrics = np.zeros(kernels.N_SCALAR_METRICS + n)
        self.free, self.kept = limits_record(robot), limits_record(limited, bounded=True)
        #: PTR's limits: the bounded runs' torque limits, kept by its own step
        self.ptr_limits = limits_record(limited, scheme=Scheme(PTR))
        K = self.K
        q, qd, qdd, tau = (np.empty((K, n)) for _ in range(4))
        self.logs = kernels.Logs(
            np.empty(K),
            q,
            qd,
            qdd,
            tau,
            np.empty((K, m)),
            np.empty((K, m)),
            np.zeros(K, dtype=int),
            np.empty(0),
        )

    def rollout(
        self, name: str, limits: Any = None, logs: Any = None, p: int = 100, N: int = 1, policy: Any = None
    ) -> Callable[[], int]:
        """One compiled rollout of scheme `name` (unbounded unless `limits`), as a call."""
        from mintorque.fast import rollout as kernels
        from mintorque.fast.simulate import gains_record, task_record, window_record

        closed_form = name != PTR  # PTR takes no window
        scheme = (
            Scheme(name, preview=p, preview_steps=N, gravity_compensation=self.compensate, window=policy)
            if closed_form
            else Scheme(name, gravity_compensation=self.compensate)
        )
        gains, window = gains_record(scheme, self.robot), window_record(scheme.window, scheme.preview)
        line = task_record(self.task, scheme, self.K)
        args = (self.q0, line, gains, window, self.arm, limits or self.free, logs or self.empty, self.metrics)
        return lambda: int(kernels.rollout(*args, self.token))

    def per_step(self, call: Callable[[], int], repeat: int) -> dict[str, float]:
        """µs per step and rollouts per second of a rollout, compiled (or loaded) before timing."""
        call()
        seconds = _median_time(call, repeat)
        return {"us_per_step": 1e6 * seconds / self.K, "rollouts_per_s": 1.0 / seconds}

    def unbounded(self, name: str, repeat: int) -> dict[str, float]:
        """One scheme's rollout, unbounded: one of `ALL_ORDER`, a multi-step preview or a receding horizon."""
        previews = {label: (method, p, N) for label, method, p, N in MULTI_STEP}
        if name in previews:  # N steps of p samples
            method, p, N = previews[name]
            return self.per_step(self.rollout(method, p=p, N=N), repeat)
        knots = dict(HORIZONS)
        if name in knots:
            return self.receding(knots[name], repeat)
        return self.per_step(self.rollout(name), repeat)

    def bounded(self, name: str, repeat: int, unbounded_us: float) -> dict[str, float]:
        """One scheme's rollout keeping the limits, with the fraction of QP steps and its ratio to
        the unbounded rollout's step (`unbounded_us`)."""
        from mintorque.fast.bounds import QP

        steps = self.rollout(name, self.kept, self.logs)()  # the bounded rollout, its stages recorded
        per_step = _median_time(self.rollout(name, self.kept), repeat) / max(steps, 1)
        return {
            "us_per_step": 1e6 * per_step,
            "qp_fraction": float(np.mean(self.logs.stage[:steps] >= QP)) if steps else float("nan"),
            "ratio": 1e6 * per_step / unbounded_us,
        }

    def ptr(self, repeat: int, mbp_us: float) -> dict[str, float]:
        """PTR's rollout (keeping the bounded runs' torque limits) with its share of relaxed steps
        and its ratio to the unbounded MBP rollout's step (`mbp_us`)."""
        from mintorque.fast.bounds import RELAXED

        steps = self.rollout(PTR, self.ptr_limits, self.logs)()
        per_step = _median_time(self.rollout(PTR, self.ptr_limits), repeat) / max(steps, 1)
        return {
            "us_per_step": 1e6 * per_step,
            "relaxed_fraction": float(np.mean(self.logs.stage[:steps] >= RELAXED)) if steps else float("nan"),
            "ratio_to_mbp": 1e6 * per_step / mbp_us,
        }

    def window(self, label: str, repeat: int, mbp_us: float) -> dict[str, float]:
        """MBP with the named window policy `label`, and what choosing the window costs."""
        from mintorque.fast.simulate import task_record, window_record
        from mintorque.fast.windows import policy_loop

        policy = named_policy(label)
        row: dict[str, float] = {
            "us_per_step": self.per_step(self.rollout("MBP", policy=policy), repeat)["us_per_step"]
        }
        if isinstance(policy, Lookahead):  # a planner: its cost is its rollouts, the run's difference
            row["policy_us_per_step"] = row["us_per_step"] - mbp_us
        else:  # one evaluation (features and network) timed over the states of an MBP run
            Q, QD, T = self.mbp_states()
            record = window_record(policy, policy.p_max)
            args = (record, Q, QD, T, task_record(self.task, Scheme("MBP"), self.K), self.arm, self.token)
            evaluate = functools.partial(policy_loop, *args)
            evaluate()
            evaluation = _median_time(evaluate, repeat) / len(T)
            row["policy_us_per_evaluation"] = 1e6 * evaluation
            row["policy_us_per_step"] = 1e6 * evaluation / policy.every
        return row

    @functools.cached_property
    def mbp_run(self) -> Any:
        """An MBP run: the states the window policies and the steps are timed over."""
        from mintorque.fast.simulate import simulate_fast

        return simulate_fast(
            self.robot, self.task, Scheme("MBP", gravity_compensation=self.compensate), self.q0
        )

    def mbp_states(self) -> tuple[Array, Array, Array]:
        """q, q̇ and t of `mbp_run`, contiguous."""
        run = self.mbp_run
        return np.ascontiguousarray(run.q), np.ascontiguousarray(run.qd), np.ascontiguousarray(run.t)

    def receding(self, knots: int, repeat: int) -> dict[str, float]:
        """A receding horizon (W = I) of `knots`, re-solved every 25 samples (its functions built before)."""
        from mintorque.frontier import step_time
        from mintorque.optimum import RecedingController
        from mintorque.schemes.receding import RecedingHorizon

        horizon = RecedingHorizon(knots=knots, gravity_compensation=self.compensate)
        runs = [
            RecedingController(self.robot, self.task, horizon).run(self.q0)
            for _ in range(max(1, repeat // 10))
        ]
        seconds = self.K * statistics.median(step_time(run) for run in runs)
        return {"us_per_step": 1e6 * seconds / self.K, "rollouts_per_s": 1.0 / seconds}

    def steps(self, repeat: int, pin_steps: int) -> dict[str, float]:
        """The MBP step called from Python (compiled, Pinocchio + NumPy, NumPy) over an MBP run's states."""
        from mintorque.fast import CompiledStep
        from mintorque.robots.pinocchio import PinocchioArm, planar_model

        robot, task = self.robot, self.task
        scheme = Scheme("MBP", gravity_compensation=self.compensate)
        run = self.mbp_run
        picks = np.linspace(0, run.samples - 1, pin_steps).astype(int)
        states = [(run.q[k], run.qd[k], task.reference(run.t[k], scheme.horizon)) for k in picks]
        if isinstance(robot, PinocchioArm):
            model, frame, axes = robot.model, robot.frame, robot.axes
        else:
            (model, frame), axes = planar_model(robot), (0, 1)
        data = model.createData()
        step = CompiledStep(robot, scheme)

        def pin_pass() -> None:
            for q, qd, ref in states:
                pinocchio_mbp_step(model, data, frame, q, qd, ref, scheme, axes)

        def compiled_pass() -> None:
            for q, qd, ref in states:
                step(q, qd, ref)

        def numpy_pass() -> None:
            for q, qd, ref in states[:100]:
                scheme.step(robot, q, qd, ref)

        pin_pass()
        compiled_pass()
        return {
            "pinocchio_mbp_us_per_step": 1e6 * _median_time(pin_pass, max(3, repeat // 4)) / len(states),
            "compiled_step_from_python_us": 1e6
            * _median_time(compiled_pass, max(3, repeat // 4))
            / len(states),
            "numpy_mbp_us_per_step": 1e6 * _median_time(numpy_pass, 3) / 100,
        }


def _batch_bench(
    robot: Any, task: LineTask, q0: Array, compensate: bool, size: int, repeat: int
) -> dict[str, Any]:
    """Steps per second of a batch of MBP rollouts from nearby starts, on one core and on all."""
    import numba

    from mintorque.fast.batch import BatchControl, run_batch
    from mintorque.simulation.loop import sample_count

    rng = np.random.default_rng(0)
    Q0 = q0 + np.radians(2.0) * rng.standard_normal((size, robot.n))
    cores = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
    u, L, A = np.asarray(task.direction), task.length, task.profile.accel

    def batch(threads: int) -> Callable[[], object]:
        return lambda: run_batch(
            robot, Q0, u, L, A, BatchControl(method="MBP", gravity_compensation=compensate), threads=threads
        )

    start = time.perf_counter()
    batch(cores)()  # compile or load
    first_call = time.perf_counter() - start
    reps = max(3, repeat // 5)
    steps = size * sample_count(task, 1e-3)
    one = steps / _median_time(batch(1), reps)
    every = steps / _median_time(batch(cores), reps)
    return {
        "cores": cores,
        "rollouts": size,
        "steps_per_s_1core": one,
        "steps_per_s_all": every,
        "scaling": every / one,
        "first_call_s": first_call,
    }


#: what `mintorque bench` can measure, each arm on its own: the rollouts of each scheme (unbounded),
#: the same keeping the limits, MBP's window policies, the MBP step called from Python (compiled,
#: Pinocchio + NumPy, NumPy; on the 3R the bounded NumPy + ProxSuite step too) and a batch
ARMS = ("planar", "panda")
SECTIONS = ("rollouts", "bounded", "windows", "step", "batch")
#: the schemes: the eight local ones, PTR (in the bounded section: it keeps the torque limits), the
#: multi-step previews and the receding horizons
SCHEMES = (*ALL_ORDER, PTR, *(label for label, *_ in MULTI_STEP), *(label for label, _ in HORIZONS))
#: the default run's: every compiled one (a receding horizon's rollouts, NumPy and CasADi, take
#: minutes on the Panda: `--scheme RH`, `--full`)
DEFAULT_SCHEMES = (*ALL_ORDER, PTR, *(label for label, *_ in MULTI_STEP))
#: the default run's repetitions and batch: half a minute where `FULL` takes ten (on a shared
#: machine the medians of repeated runs spread with its load, as much at 10 repetitions as at 5)
REPEAT, BATCH_SIZE = 5, 200
#: the thorough run (`--full`)
FULL_REPEAT, FULL_BATCH_SIZE = 20, 1000

Progress = Callable[[str, int, int], None]


class _Arm:
    """One arm's measurements as jobs, each adding to `row` (the arm's object in the JSON)."""

    def __init__(self, name: str, repeat: int, pin_steps: int) -> None:
        self.name, self.repeat, self.pin_steps = name, repeat, pin_steps
        self.label = "3R" if name == "planar" else "Panda"
        self.row: dict[str, Any] = {}
        self.bench: _ArmBench | None = None
        self._unbounded: dict[str, dict[str, float]] = {}

    def setup(self, compile_rollout: bool) -> None:
        """The arm, its task and its bounded runs' limits; with `compile_rollout`, the first call of
        its rollout (compiled or loaded from the cache), timed."""
        from mintorque.experiment import build, parse_config
        from mintorque.runner import bounded_experiments

        if self.name == "planar":
            robot: Any = PlanarArm.seed()
            q0 = np.radians(SEED_Q0_DEG)
            task, compensate = LineTask.seed("long", robot.f(q0)), False
        else:  # the Panda's default experiment: its line in space, gravity compensated
            p = build(parse_config({"robot": {"model": "panda"}}))
            assert isinstance(p.task, LineTask)  # the Panda's default task
            robot, task, q0, compensate = p.robot, p.task, p.q0, p.scheme.gravity_compensation
        self.limited = bounded_experiments(self.name)[0].robot  # the arm with its bounded runs' limits
        self.bench = _ArmBench(robot, task, q0, compensate, self.limited)
        self.row["steps_per_rollout"] = self.bench.K
        if compile_rollout:
            start = time.perf_counter()
            self.bench.rollout("MBP")()
            self.row["rollout_first_call_s"] = time.perf_counter() - start

    @property
    def arm(self) -> _ArmBench:
        assert self.bench is not None, "setup first"
        return self.bench

    def measured(self, name: str) -> dict[str, float]:
        """The unbounded rollout of `name`: the rollouts' measurement, or one of its own (the
        bounded rollouts' ratio and the look-ahead's cost need it when the rollouts are not measured)."""
        if name not in self._unbounded:
            self._unbounded[name] = self.arm.unbounded(name, self.repeat)
        return self._unbounded[name]

    def unbounded(self, name: str) -> None:
        self.row.setdefault("schemes", {})[name] = self.measured(name)

    def bounded(self, name: str) -> None:
        if name == PTR:  # no unbounded form: measured against MBP's
            row = self.arm.ptr(self.repeat, self.measured("MBP")["us_per_step"])
        else:
            row = self.arm.bounded(name, self.repeat, self.measured(name)["us_per_step"])
        self.row.setdefault("bounded", {})[name] = row

    def window(self, label: str) -> None:
        self.row.setdefault("windows", {})[label] = self.arm.window(
            label, self.repeat, self.measured("MBP")["us_per_step"]
        )

    def step(self) -> None:
        self.row.update(self.arm.steps(self.repeat, self.pin_steps))
        if self.name == "planar":
            self.row.update(_bounded_reference(self.arm, self.limited, self.pin_steps))

    def batch(self, size: int) -> None:
        b = self.arm
        self.row["batch"] = _batch_bench(b.robot, b.task, b.q0, b.compensate, size, self.repeat)

    def jobs(
        self, schemes: Sequence[str], sections: Sequence[str], batch_size: int
    ) -> list[tuple[str, Callable[[], None]]]:
        """(what is measured, the call measuring it), in order: the setup first."""
        compiled = bool({"rollouts", "bounded", "windows"} & set(sections))
        what = "its rollout compiled or loaded" if compiled else "its model"
        jobs: list[tuple[str, Callable[[], None]]] = [
            (f"{self.label}: {what}", functools.partial(self.setup, compiled))
        ]
        if "rollouts" in sections:
            free = [n for n in schemes if n != PTR]
            jobs += [(f"{self.label}: rollouts, {n}", functools.partial(self.unbounded, n)) for n in free]
        if "bounded" in sections:
            kept = [n for n in schemes if n in (*ALL_ORDER, PTR)]
            jobs += [
                (f"{self.label}: bounded rollouts, {n}", functools.partial(self.bounded, n)) for n in kept
            ]
        if "windows" in sections:
            jobs += [(f"{self.label}: window policy {w}", functools.partial(self.window, w)) for w in NAMED]
        if "step" in sections:
            jobs.append((f"{self.label}: the MBP step from Python (compiled, Pinocchio, NumPy)", self.step))
        if "batch" in sections:
            what = f"{self.label}: batch of {batch_size} MBP rollouts (1 core, all)"
            jobs.append((what, functools.partial(self.batch, batch_size)))
        return jobs

    def result(self) -> dict[str, Any]:
        """The arm's object: what was measured, with each scheme's speed-up on the Pinocchio step."""
        row = dict(self.row)
        if "pinocchio_mbp_us_per_step" in row and "schemes" in row:
            pin_us = row["pinocchio_mbp_us_per_step"]
            row["speedup_vs_pinocchio"] = {n: pin_us / s["us_per_step"] for n, s in row["schemes"].items()}
        return row


def _bounded_reference(bench: _ArmBench, limited: Any, pin_steps: int) -> dict[str, float]:
    """The reference bounded MBP step (NumPy and ProxSuite) over the states of a bounded run."""
    from mintorque.schemes.bounded import BoundedScheme
    from mintorque.simulation.loop import simulate

    scheme, task = Scheme("MBP"), bench.task
    bounded = BoundedScheme.of(scheme, limited)
    run = simulate(limited, task, scheme, bench.q0, controller=bounded.on(limited))
    picks = np.linspace(0, run.samples - 1, pin_steps).astype(int)
    states = [(run.q[k], run.qd[k], task.reference(run.t[k], scheme.horizon)) for k in picks]
    stages = [bounded.step(limited, q, qd, ref).stage for q, qd, ref in states]

    def bounded_pass() -> None:
        for q, qd, ref in states:
            bounded.step(limited, q, qd, ref)

    return {
        "bounded_mbp_us_per_step": 1e6 * _median_time(bounded_pass, 3) / len(states),
        "bounded_mbp_qp_fraction": sum(stage != "closed form" for stage in stages) / len(stages),
    }


def _check(kind: str, chosen: Sequence[str], allowed: Sequence[str]) -> list[str]:
    """`chosen` in the order of `allowed`, each once; a name not in `allowed` raises ValueError."""
    unknown = [c for c in chosen if c not in allowed]
    if unknown:
        raise ValueError(f"bench: unknown {kind} {', '.join(unknown)} (one of {', '.join(allowed)})")
    return [a for a in allowed if a in chosen]


def run_bench(
    repeat: int = REPEAT,
    batch_size: int = BATCH_SIZE,
    pin_steps: int = 300,
    arms: Sequence[str] = ARMS,
    schemes: Sequence[str] = DEFAULT_SCHEMES,
    sections: Sequence[str] = SECTIONS,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Measure what `mintorque bench` reports of `arms`, `schemes` and `sections`; returns the JSON
    object it prints. `progress(what, done, total)` is told before each measurement and at the end.

    The top-level keys are the seed's 3R's (when measured); `arms` holds the same for the Panda.
    Every time is a median of `repeat` runs (the compiled code compiled or loaded before).
    """
    import numba

    from mintorque.fast import rollout as kernels

    chosen_arms = _check("arm", arms, ARMS)
    chosen_schemes = _check("scheme", schemes, SCHEMES)
    chosen_sections = _check("section", sections, SECTIONS)
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    benches = {name: _Arm(name, repeat, pin_steps) for name in chosen_arms}
    jobs = [job for a in benches.values() for job in a.jobs(chosen_schemes, chosen_sections, batch_size)]
    for done, (what, job) in enumerate(jobs):
        if progress is not None:
            progress(what, done, len(jobs))
        job()
    if progress is not None:
        progress("done", len(jobs), len(jobs))

    stats = kernels.rollout.stats
    compile_: dict[str, Any] = {}
    result: dict[str, Any] = {}
    if "planar" in benches:
        planar = benches["planar"].result()
        if "rollout_first_call_s" in planar:
            compile_["rollout_first_call_s"] = planar.pop("rollout_first_call_s")
        if "batch" in planar:
            batch = planar.pop("batch")
            compile_["batch_first_call_s"] = batch.pop("first_call_s")
            planar["batch"] = batch
        result.update(planar)
    result["arms"] = {}
    if "panda" in benches:
        panda = benches["panda"].result()
        if "rollout_first_call_s" in panda:
            compile_["panda_rollout_first_call_s"] = panda["rollout_first_call_s"]
        result["arms"]["panda"] = panda
    compile_["from_cache"] = bool(sum(stats.cache_hits.values())) and not sum(stats.cache_misses.values())
    compile_["cache_dir"] = stats.cache_path
    result.update(
        {
            "compile": compile_,
            "repeat": repeat,
            "batch_size": batch_size,
            "selected": {"arms": chosen_arms, "schemes": chosen_schemes, "sections": chosen_sections},
            "machine": {**_machine(), "load_average": list(load) if load else None},
            "versions": {"numba": numba.__version__, "numpy": np.__version__},
        }
    )
    return result


def complete(result: dict[str, Any]) -> bool:
    """Whether `result` holds every arm and section (what `report.table.print_bench` shows)."""
    selected = result.get("selected", {})
    return set(selected.get("arms", ARMS)) == set(ARMS) and set(selected.get("sections", SECTIONS)) == set(
        SECTIONS
    )


def _words(key: str) -> str:
    """A JSON key as a heading: `pinocchio_mbp_us_per_step` → `pinocchio mbp µs per step`."""
    return " ".join("µs" if word == "us" else word for word in key.split("_"))


_FIRST_CALLS = {
    "rollout_first_call_s": "3R rollout",
    "batch_first_call_s": "3R batch",
    "panda_rollout_first_call_s": "Panda rollout",
}


def _number(value: Any) -> str:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return str(value)
    if abs(value) >= 1000:
        return f"{value:,.0f}"
    return f"{value:.1f}" if abs(value) >= 10 else f"{value:.3f}"


def _table(title: str, rows: dict[str, dict[str, Any]], first: str) -> Any:
    """`rows` (name → measures) as a table: a column per measure, blank where a row has none."""
    from rich.table import Table

    table = Table(title=title, header_style="bold")
    keys = list(dict.fromkeys(key for row in rows.values() for key in row))
    table.add_column(first)
    for key in keys:
        table.add_column(_words(key), justify="right")
    for name, row in rows.items():
        table.add_row(name, *(_number(row[key]) if key in row else "" for key in keys))
    return table


def print_partial(result: dict[str, Any], console: Any = None) -> None:
    """What a benchmark of some arms or sections measured: per arm, its schemes (unbounded and
    bounded), its window policies and its steps and batch."""
    from rich.console import Console

    console = console or Console()
    arms = []
    if "steps_per_rollout" in result:
        arms.append((f"seed's 3R, long path ({result['steps_per_rollout']} steps)", result))
    if "panda" in result["arms"]:
        panda = result["arms"]["panda"]
        arms.append(
            (f"Franka Panda (7 joints), its default line ({panda['steps_per_rollout']} steps)", panda)
        )
    for title, arm in arms:
        schemes: dict[str, dict[str, Any]] = {name: dict(row) for name, row in arm.get("schemes", {}).items()}
        for name, row in arm.get("bounded", {}).items():
            schemes.setdefault(name, {}).update({f"bounded {key}": value for key, value in row.items()})
        for name, speedup in arm.get("speedup_vs_pinocchio", {}).items():
            schemes[name]["× faster than Pinocchio MBP"] = speedup
        if schemes:
            console.print(_table(f"rollouts, {title}", schemes, "scheme"))
        if arm.get("windows"):
            console.print(_table(f"MBP's window policies, {title}", arm["windows"], "window"))
        steps = {_words(key): {"value": arm[key]} for key in _STEP_KEYS if key in arm}
        steps.update({f"batch {_words(key)}": {"value": v} for key, v in arm.get("batch", {}).items()})
        if steps:
            console.print(_table(f"steps and batch, {title}", steps, "measure"))
    c, m = result["compile"], result["machine"]
    first = ", ".join(f"{what} {c[key]:.2f} s" for key, what in _FIRST_CALLS.items() if key in c)
    origin = "loaded from the cache" if c["from_cache"] else "compiled"
    console.print(
        f"medians of {result['repeat']} runs; first call: {first or 'none timed'}, {origin} "
        f"({c['cache_dir']}); "
        f"{m['cpu']}, {m['cores']} cores, Python {m['python']}"
    )


_STEP_KEYS = (
    "compiled_step_from_python_us",
    "pinocchio_mbp_us_per_step",
    "numpy_mbp_us_per_step",
    "bounded_mbp_us_per_step",
    "bounded_mbp_qp_fraction",
)
