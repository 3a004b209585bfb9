"""A scheme inside your own control loop: read the state, ask for τ, apply it.

Here the "robot" is the arm's own model integrated with a finer step than the controller's,
standing in for hardware or a simulator.
"""

import numpy as np

from mintorque import LineTask, PlanarArm, Scheme

arm = PlanarArm.seed()
q = np.radians([-45.0, 135.0, -135.0])
qd = np.zeros(3)
task = LineTask.seed("long", arm.f(q))
scheme = Scheme("MBP", damping=10.0, preview=100)  # Ts = 1 ms, K_P = 10 I, K_D = I

substeps = 10
for k in range(round(task.duration / scheme.ts) + 1):
    ref = task.reference(k * scheme.ts, scheme.horizon)  # x_d, ẋ_d, ẍ_d now and ẍ_d(t + T)
    step = scheme.step(arm, q, qd, ref)  # q̈ to follow and the torque τ that produces it
    for _ in range(substeps):  # the plant: τ held for one sample, forward dynamics
        qdd = np.linalg.solve(arm.M(q), step.tau - arm.n_vec(q, qd))
        h = scheme.ts / substeps
        q, qd = q + qd * h + 0.5 * qdd * h**2, qd + qdd * h

error = np.linalg.norm(task.desired(task.duration)[0] - arm.f(q))
speed = np.linalg.norm(qd)
print(f"end-effector error at the end: {1e3 * error:.3f} mm, final joint speed {speed:.4f} rad/s")
