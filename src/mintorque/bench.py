"""`mintorque bench`: what a control step and a rollout cost, compiled, in NumPy and through Pinocchio.

Every time is the median of repeated runs (`time.perf_counter`). A control step is measured inside
a whole long-path rollout of the seed's 3R (1823 steps, metrics accumulated, no logging), so
it includes the reference, the checks and the integration; the Pinocchio step is the MBP step as
a Pinocchio user writes it (CRBA, Coriolis matrix, frame Jacobian and classical acceleration at
q_k and at the preview state, NumPy for the rest), timed over the states of a seed run.
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from mintorque.robots.base import Array
from mintorque.robots.planar import SEED_Q0_DEG, PlanarArm
from mintorque.schemes.registry import SEED_ORDER
from mintorque.schemes.scheme import SEED_KD, SEED_KP, Scheme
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
    T: float,
    kp: float = SEED_KP,
    kd: float = SEED_KD,
) -> tuple[Array, Array]:
    """The MBP step (W = I, no damping, ω = 1) with Pinocchio's algorithms and NumPy for the rest.

    Returns (q̈_k, τ_k); equal to `Scheme("MBP").step` on the same arm (tested).
    """
    import pinocchio as pin

    axes = [0, 1]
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
    e0, e1 = S @ qd + g, Sp @ qd + gp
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


def run_bench(repeat: int = 20, batch_size: int = 1000, pin_steps: int = 300) -> dict[str, Any]:
    """Measure everything `mintorque bench` reports; returns the JSON object it prints."""
    import numba

    from mintorque.fast import kernels
    from mintorque.fast.simulate import arm_record, gains_record, run_batch, window_record
    from mintorque.robots.pinocchio import planar_model
    from mintorque.simulation.loop import sample_count, simulate

    arm = PlanarArm.seed()
    q0 = np.radians(SEED_Q0_DEG)
    task = LineTask.seed("long", arm.f(q0))
    K = sample_count(task, 1e-3)
    record = arm_record(arm)
    line = kernels.Line(np.asarray(task.x0), np.asarray(task.direction), task.length, task.profile.accel)
    e1, e2, ex = np.empty(0), np.empty((0, arm.n)), np.empty((0, 2))
    logs, metrics = kernels.Logs(e1, e2, e2, e2, e2, ex, ex), np.zeros(kernels.N_SCALAR_METRICS + arm.n)
    token = (0.0,) * arm.n

    def rollout(name: str) -> Callable[[], object]:
        scheme = Scheme(name)
        gains, window = gains_record(scheme), window_record(None, scheme.preview)
        return lambda: kernels.rollout(
            q0, line, K, scheme.ts, gains, window, record, False, logs, metrics, token
        )

    start = time.perf_counter()
    rollout("MBP")()
    first_call = time.perf_counter() - start
    stats = kernels.rollout.stats
    from_cache = bool(sum(stats.cache_hits.values())) and not sum(stats.cache_misses.values())

    schemes = {}
    for name in SEED_ORDER:
        rollout(name)()  # compile or load this specialisation before timing
        seconds = _median_time(rollout(name), repeat)
        schemes[name] = {"us_per_step": 1e6 * seconds / K, "rollouts_per_s": 1.0 / seconds}

    # the reference NumPy step and the Pinocchio step, over states of a seed run
    scheme = Scheme("MBP")
    run = simulate(arm, task, scheme, q0)
    picks = np.linspace(0, run.samples - 1, pin_steps).astype(int)
    states = [(run.q[k], run.qd[k], task.reference(run.t[k], scheme.horizon)) for k in picks]
    model, frame = planar_model(arm)
    data = model.createData()

    def pin_pass() -> None:
        for q, qd, ref in states:
            pinocchio_mbp_step(model, data, frame, q, qd, ref, scheme.horizon)

    def numpy_pass() -> None:
        for q, qd, ref in states[:100]:
            scheme.step(arm, q, qd, ref)

    pin_pass()
    pin_us = 1e6 * _median_time(pin_pass, max(3, repeat // 4)) / len(states)
    numpy_us = 1e6 * _median_time(numpy_pass, 3) / 100

    # the bounded MBP step (the paper's limits, ProxSuite) over the states of a bounded run
    from mintorque.robots.planar import PAPER_TORQUE_LIMITS
    from mintorque.schemes.bounded import BoundedScheme

    bounded = BoundedScheme(scheme, PAPER_TORQUE_LIMITS)
    bounded_run = simulate(arm, task, scheme, q0, stepper=lambda q, qd, ref: bounded.step(arm, q, qd, ref))
    bounded_states = [
        (bounded_run.q[k], bounded_run.qd[k], task.reference(bounded_run.t[k], scheme.horizon)) for k in picks
    ]
    stages = [bounded.step(arm, q, qd, ref).stage for q, qd, ref in bounded_states]

    def bounded_pass() -> None:
        for q, qd, ref in bounded_states:
            bounded.step(arm, q, qd, ref)

    bounded_us = 1e6 * _median_time(bounded_pass, 3) / len(bounded_states)

    # batch throughput: long-path MBP rollouts from nearby start configurations
    rng = np.random.default_rng(0)
    Q0 = q0 + np.radians(2.0) * rng.standard_normal((batch_size, arm.n))
    cores = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]

    def batch(threads: int) -> Callable[[], object]:
        return lambda: run_batch(arm, Q0, line.u, task.length, task.profile.accel, "MBP", threads=threads)

    start = time.perf_counter()
    batch(cores)()  # compile or load
    batch_first_call = time.perf_counter() - start
    reps = max(3, repeat // 5)
    steps = batch_size * K
    one = steps / _median_time(batch(1), reps)
    every = steps / _median_time(batch(cores), reps)

    return {
        "schemes": schemes,
        "pinocchio_mbp_us_per_step": pin_us,
        "numpy_mbp_us_per_step": numpy_us,
        "bounded_mbp_us_per_step": bounded_us,
        "bounded_mbp_qp_fraction": sum(stage != "closed form" for stage in stages) / len(stages),
        "speedup_vs_pinocchio": {name: pin_us / s["us_per_step"] for name, s in schemes.items()},
        "batch": {
            "cores": cores,
            "rollouts": batch_size,
            "steps_per_s_1core": one,
            "steps_per_s_all": every,
            "scaling": every / one,
        },
        "compile": {
            "rollout_first_call_s": first_call,
            "batch_first_call_s": batch_first_call,
            "from_cache": from_cache,
            "cache_dir": stats.cache_path,
        },
        "steps_per_rollout": K,
        "repeat": repeat,
        "machine": _machine(),
        "versions": {"numba": numba.__version__, "numpy": np.__version__},
    }
