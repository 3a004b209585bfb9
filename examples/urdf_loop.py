"""A URDF arm in a 1 kHz loop of your own: the compiled step, read the state, apply τ.

The arm is built from a URDF file (here the Franka Panda's, shipped with example-robot-data, its
fingers locked); the "robot" is the arm's own model integrated with a finer step than the
controller's, standing in for hardware or a simulator.
"""

import time

import numpy as np

from mintorque import Arm, LineTask, Scheme
from mintorque.fast import CompiledStep
from mintorque.robots.urdf import panda_urdf_path

arm = Arm.from_urdf(
    panda_urdf_path(),
    "panda_hand_tcp",
    lock=("panda_finger_joint1", "panda_finger_joint2"),
)
q = np.radians([0.0, -45.0, 0.0, -135.0, 0.0, 90.0, 45.0])  # rad, one per joint of arm.joint_names
qd = np.zeros(arm.n)
task = LineTask.from_start(arm.f(q), (0.0, 1.0, 0.0), length=0.25, accel=1.0)  # m, m/s²: 1 s
# Ts = 1 ms, K_P = 100 I, K_D = 20 I; the objective measures τ − g(q)
scheme = Scheme("MBP", damping=10.0, preview=100, kp=100.0, kd=20.0, gravity_compensation=True)
step_fn = CompiledStep(arm, scheme)  # compiled once (cached on disk), then µs a call
# (the compiled step is the unbounded one: BoundedScheme.of(scheme, arm).on(arm) keeps the limits)

substeps = 4
h = scheme.ts / substeps
times, worst = [], 0.0
for k in range(round(task.duration / scheme.ts) + 1):
    ref = task.reference(k * scheme.ts, scheme.horizon)  # x_d, ẋ_d, ẍ_d now and ẍ_d(t + T)
    start = time.perf_counter_ns()
    step = step_fn(q, qd, ref)  # q̈ to follow and the torque τ that produces it
    times.append(time.perf_counter_ns() - start)
    worst = max(worst, float(np.linalg.norm(ref.x - arm.f(q))))
    for _ in range(substeps):  # the plant: τ held for one sample, forward dynamics
        qdd = np.linalg.solve(arm.M(q), step.tau - arm.n_vec(q, qd))
        q, qd = q + qd * h + 0.5 * qdd * h**2, qd + qdd * h

error = np.linalg.norm(task.desired(task.duration)[0] - arm.f(q))
print(f"{len(times)} steps of {1e3 * scheme.ts:g} ms on the {arm.describe()}")
print(f"compiled step: {np.median(times) / 1e3:.2f} µs median (called from Python)")
print(f"tracking error: {1e3 * worst:.3f} mm at most, {1e3 * error:.3f} mm at the end")
