"""`mintorque bench`: what a control step and a rollout cost, compiled, in NumPy and through Pinocchio.

Every time is the median of repeated runs (`time.perf_counter`). A control step is measured inside
a whole rollout (metrics accumulated, no logging): the seed's long path on its 3R (1823 steps) and
the Panda's default line (1096 steps), so it includes the reference, the checks and the
integration. The Pinocchio step is the MBP step as a Pinocchio user writes it (CRBA, Coriolis
matrix, gravity, frame Jacobian and classical acceleration at q_k and at the preview state, NumPy
for the rest), timed over the states of a run, as is the compiled step called from Python.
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
from mintorque.schemes.registry import ALL_ORDER, HORIZONS, MULTI_STEP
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

        scheme = Scheme(name, preview=p, preview_steps=N, gravity_compensation=self.compensate, window=policy)
        gains, window = gains_record(scheme, self.robot), window_record(scheme.window, scheme.preview)
        line = task_record(self.task, scheme, self.K)
        args = (self.q0, line, gains, window, self.arm, limits or self.free, logs or self.empty, self.metrics)
        return lambda: int(kernels.rollout(*args, self.token))

    def per_step(self, call: Callable[[], int], repeat: int) -> dict[str, float]:
        """µs per step and rollouts per second of a rollout, compiled (or loaded) before timing."""
        call()
        seconds = _median_time(call, repeat)
        return {"us_per_step": 1e6 * seconds / self.K, "rollouts_per_s": 1.0 / seconds}

    def schemes(self, repeat: int) -> tuple[dict[str, Any], dict[str, Any]]:
        """Each scheme unbounded and bounded (with the fraction of QP steps), and the multi-step previews."""
        from mintorque.fast.bounds import QP

        schemes, bounded = {}, {}
        for name in ALL_ORDER:
            schemes[name] = self.per_step(self.rollout(name), repeat)
            steps = self.rollout(name, self.kept, self.logs)()  # the bounded rollout, its stages recorded
            per_step = _median_time(self.rollout(name, self.kept), repeat) / max(steps, 1)
            bounded[name] = {
                "us_per_step": 1e6 * per_step,
                "qp_fraction": float(np.mean(self.logs.stage[:steps] >= QP)) if steps else float("nan"),
                "ratio": 1e6 * per_step / schemes[name]["us_per_step"],
            }
        for label, name, p, N in MULTI_STEP:  # the multi-step previews, N steps of p samples
            schemes[label] = self.per_step(self.rollout(name, p=p, N=N), repeat)
        return schemes, bounded

    def windows(self, repeat: int, mbp_us: float) -> dict[str, Any]:
        """MBP with each named window policy, and what choosing the window costs."""
        from mintorque.fast.simulate import simulate_fast, task_record, window_record
        from mintorque.fast.windows import policy_loop

        windows = {}
        run = simulate_fast(
            self.robot, self.task, Scheme("MBP", gravity_compensation=self.compensate), self.q0
        )
        Q, QD, T = (np.ascontiguousarray(v) for v in (run.q, run.qd, run.t))
        for label in NAMED:
            policy = named_policy(label)
            row: dict[str, float] = {
                "us_per_step": self.per_step(self.rollout("MBP", policy=policy), repeat)["us_per_step"]
            }
            if isinstance(policy, Lookahead):  # a planner: its cost is its rollouts, the run's difference
                row["policy_us_per_step"] = row["us_per_step"] - mbp_us
            else:  # one evaluation (features and network) timed over the states of an MBP run
                record = window_record(policy, policy.p_max)
                args = (record, Q, QD, T, task_record(self.task, Scheme("MBP"), self.K), self.arm, self.token)
                evaluate = functools.partial(policy_loop, *args)
                evaluate()
                evaluation = _median_time(evaluate, repeat) / len(T)
                row["policy_us_per_evaluation"] = 1e6 * evaluation
                row["policy_us_per_step"] = 1e6 * evaluation / policy.every
            windows[label] = row
        return windows

    def receding(self, repeat: int) -> dict[str, Any]:
        """The receding horizons (W = I), re-solved every 25 samples, without building their functions."""
        from mintorque.frontier import step_time
        from mintorque.optimum import simulate_receding
        from mintorque.schemes.receding import RecedingHorizon

        rows = {}
        for label, knots in HORIZONS:
            horizon = RecedingHorizon(knots=knots, gravity_compensation=self.compensate)
            runs = [
                simulate_receding(self.robot, self.task, horizon, self.q0)
                for _ in range(max(1, repeat // 10))
            ]
            seconds = self.K * statistics.median(step_time(run) for run in runs)
            rows[label] = {"us_per_step": 1e6 * seconds / self.K, "rollouts_per_s": 1.0 / seconds}
        return rows

    def steps(self, repeat: int, pin_steps: int) -> dict[str, float]:
        """The MBP step called from Python (compiled, Pinocchio + NumPy, NumPy) over an MBP run's states."""
        from mintorque.fast import CompiledStep
        from mintorque.fast.simulate import simulate_fast
        from mintorque.robots.pinocchio import PinocchioArm, planar_model

        robot, task = self.robot, self.task
        scheme = Scheme("MBP", gravity_compensation=self.compensate)
        run = simulate_fast(robot, task, scheme, self.q0)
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


def _arm_bench(
    robot: Any, task: LineTask, q0: Array, compensate: bool, repeat: int, pin_steps: int, limited: Any
) -> dict[str, Any]:
    """One arm: µs per step of each scheme inside compiled rollouts, unbounded and keeping the limits
    of `limited` (the same arm with its bounded runs' limits), the compiled step called from Python
    and the Pinocchio + NumPy MBP step over the states of an MBP run, and the NumPy step."""
    bench = _ArmBench(robot, task, q0, compensate, limited)
    start = time.perf_counter()
    bench.rollout("MBP")()
    first_call = time.perf_counter() - start
    schemes, bounded = bench.schemes(repeat)
    windows = bench.windows(repeat, schemes["MBP"]["us_per_step"])
    schemes.update(bench.receding(repeat))
    steps = bench.steps(repeat, pin_steps)
    pin_us = steps["pinocchio_mbp_us_per_step"]
    return {
        "schemes": schemes,
        "windows": windows,
        "bounded": bounded,
        **steps,
        "speedup_vs_pinocchio": {name: pin_us / s["us_per_step"] for name, s in schemes.items()},
        "steps_per_rollout": bench.K,
        "rollout_first_call_s": first_call,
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


def run_bench(repeat: int = 20, batch_size: int = 1000, pin_steps: int = 300) -> dict[str, Any]:
    """Measure everything `mintorque bench` reports; returns the JSON object it prints.

    The top-level keys are the seed's 3R; `arms` holds the same for the Panda.
    """
    import numba

    from mintorque.experiment import build, parse_config
    from mintorque.fast import rollout as kernels
    from mintorque.runner import bounded_experiments
    from mintorque.simulation.loop import simulate

    arm = PlanarArm.seed()
    q0 = np.radians(SEED_Q0_DEG)
    task = LineTask.seed("long", arm.f(q0))
    limited = bounded_experiments("planar")[0].robot  # the 3R with its bounded runs' limits
    planar = _arm_bench(arm, task, q0, False, repeat, pin_steps, limited)
    stats = kernels.rollout.stats
    from_cache = bool(sum(stats.cache_hits.values())) and not sum(stats.cache_misses.values())
    scheme = Scheme("MBP")

    # the reference bounded MBP step (NumPy and ProxSuite) over the states of a bounded run
    from mintorque.schemes.bounded import BoundedScheme

    bounded = BoundedScheme.of(scheme, limited)
    bounded_run = simulate(limited, task, scheme, q0, controller=bounded.on(limited))
    picks = np.linspace(0, bounded_run.samples - 1, pin_steps).astype(int)
    bounded_states = [
        (bounded_run.q[k], bounded_run.qd[k], task.reference(bounded_run.t[k], scheme.horizon)) for k in picks
    ]
    stages = [bounded.step(limited, q, qd, ref).stage for q, qd, ref in bounded_states]

    def bounded_pass() -> None:
        for q, qd, ref in bounded_states:
            bounded.step(limited, q, qd, ref)

    bounded_us = 1e6 * _median_time(bounded_pass, 3) / len(bounded_states)
    batch = _batch_bench(arm, task, q0, False, batch_size, repeat)

    # the Panda's default experiment: its line in space, gravity compensated
    p = build(parse_config({"robot": {"model": "panda"}}))
    compensate = p.scheme.gravity_compensation
    assert isinstance(p.task, LineTask)  # the Panda's default task
    panda_limited = bounded_experiments("panda")[0].robot
    panda_row = _arm_bench(p.robot, p.task, p.q0, compensate, repeat, pin_steps, panda_limited)
    panda_row["batch"] = _batch_bench(p.robot, p.task, p.q0, compensate, batch_size, repeat)

    return {
        "schemes": planar["schemes"],
        "windows": planar["windows"],
        "bounded": planar["bounded"],
        "pinocchio_mbp_us_per_step": planar["pinocchio_mbp_us_per_step"],
        "compiled_step_from_python_us": planar["compiled_step_from_python_us"],
        "numpy_mbp_us_per_step": planar["numpy_mbp_us_per_step"],
        "bounded_mbp_us_per_step": bounded_us,
        "bounded_mbp_qp_fraction": sum(stage != "closed form" for stage in stages) / len(stages),
        "speedup_vs_pinocchio": planar["speedup_vs_pinocchio"],
        "batch": {key: value for key, value in batch.items() if key != "first_call_s"},
        "arms": {"panda": panda_row},
        "compile": {
            "rollout_first_call_s": planar["rollout_first_call_s"],
            "batch_first_call_s": batch["first_call_s"],
            "panda_rollout_first_call_s": panda_row["rollout_first_call_s"],
            "from_cache": from_cache,
            "cache_dir": stats.cache_path,
        },
        "steps_per_rollout": planar["steps_per_rollout"],
        "repeat": repeat,
        "machine": _machine(),
        "versions": {"numba": numba.__version__, "numpy": np.__version__},
    }
