"""`mintorque.Arm`: the documented constructors of URDF and planar arms, and what `CompiledStep`
does with a bounded step."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mintorque
from mintorque import Arm, LineTask, PlanarArm, Scheme
from mintorque.exceptions import ConfigError
from mintorque.fast import CompiledStep
from mintorque.robots.pinocchio import PinocchioArm
from mintorque.robots.urdf import PANDA_FRAME, PANDA_LOCKED, PANDA_Q0_DEG, load_urdf, panda_urdf_path
from mintorque.schemes.bounded import BoundedScheme


@pytest.fixture(scope="module")
def urdf_arm() -> PinocchioArm:
    return Arm.from_urdf(panda_urdf_path(), PANDA_FRAME, lock=PANDA_LOCKED)


def test_from_urdf_is_the_loaders_arm(urdf_arm: PinocchioArm) -> None:
    want = load_urdf(panda_urdf_path(), PANDA_FRAME, "position", PANDA_LOCKED)
    assert isinstance(urdf_arm, PinocchioArm)
    assert (urdf_arm.n, urdf_arm.m) == (7, 3)
    assert urdf_arm.joint_names == want.joint_names
    assert urdf_arm.locked_joints == PANDA_LOCKED
    assert urdf_arm.torque_limits == want.torque_limits
    assert urdf_arm.velocity_limits == want.velocity_limits
    assert urdf_arm.position_limits == want.position_limits
    rng = np.random.default_rng(7)
    for _ in range(5):
        q, qd = rng.uniform(-2.0, 2.0, 7), rng.uniform(-1.0, 1.0, 7)
        for name in ("M", "g", "J", "f"):
            np.testing.assert_allclose(getattr(urdf_arm, name)(q), getattr(want, name)(q), rtol=0, atol=1e-12)
        for name in ("S", "h"):
            got, expected = getattr(urdf_arm, name)(q, qd), getattr(want, name)(q, qd)
            np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)


def test_panda_is_from_urdf_of_its_file(urdf_arm: PinocchioArm) -> None:
    arm = Arm.panda()
    q = np.radians(PANDA_Q0_DEG)
    np.testing.assert_allclose(arm.M(q), urdf_arm.M(q), rtol=0, atol=1e-12)
    np.testing.assert_allclose(arm.J(q), urdf_arm.J(q), rtol=0, atol=1e-12)
    assert arm.torque_limits == (87.0,) * 4 + (12.0,) * 3
    assert Arm.panda("pose").m == 6
    assert Arm.panda("planar").m == 2


def test_from_urdf_takes_gravity_space_and_limits() -> None:
    path = panda_urdf_path()
    q = np.radians(PANDA_Q0_DEG)
    up = Arm.from_urdf(path, PANDA_FRAME, lock=PANDA_LOCKED, gravity=(0.0, 0.0, 9.81))
    down = Arm.from_urdf(path, PANDA_FRAME, lock=PANDA_LOCKED)
    np.testing.assert_allclose(up.g(q), -down.g(q), rtol=0, atol=1e-12)
    pose = Arm.from_urdf(path, PANDA_FRAME, space="pose", lock=PANDA_LOCKED)
    assert pose.m == 6 and pose.pose
    free = Arm.from_urdf(
        path, PANDA_FRAME, lock=PANDA_LOCKED, torque_limits=None, velocity_limits=None, position_limits=None
    )
    assert (free.torque_limits, free.velocity_limits, free.position_limits) == (None, None, None)
    given = Arm.from_urdf(
        path,
        PANDA_FRAME,
        lock=PANDA_LOCKED,
        torque_limits=[50] * 7,
        velocity_limits=[1.0] * 6 + [np.inf],
        position_limits=[(-1, 1)] * 7,
    )
    assert given.torque_limits == (50.0,) * 7
    assert given.velocity_limits == (1.0,) * 6 + (np.inf,)
    assert given.position_limits == ((-1.0, 1.0),) * 7
    arrays = Arm.from_urdf(
        path,
        PANDA_FRAME,
        lock=PANDA_LOCKED,
        torque_limits=np.full(7, 50.0),
        position_limits=np.ones((7, 2)) * [-1, 1],
    )
    assert (arrays.torque_limits, arrays.position_limits) == (given.torque_limits, given.position_limits)
    # the fingers left in q: 9 joints
    assert Arm.from_urdf(path, PANDA_FRAME).n == 9


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"path": "no/such/arm.urdf"}, "robot.urdf"),
        ({"frame": "no_such_frame"}, "no frame 'no_such_frame'.*panda_hand_tcp"),
        ({"lock": ("no_such_joint",)}, "no joint 'no_such_joint'"),
        ({"space": "joint"}, "unknown space 'joint'"),
        ({"torque_limits": [87.0] * 6}, "torque_limits: needs 7 values"),
        ({"torque_limits": [-1.0] * 7}, "torque_limits: values must be positive"),
        ({"torque_limits": "paper"}, "torque_limits: 'urdf', None or one value per joint"),
        ({"torque_limits": ["a"] * 7}, "torque_limits: needs a sequence of numbers"),
        ({"velocity_limits": [2.0] * 8}, "velocity_limits: needs 7 values"),
        ({"position_limits": [(-1.0, 1.0)] * 6}, "position_limits: needs 7"),
        ({"position_limits": [(1.0, -1.0)] * 7}, "lower < upper"),
        ({"position_limits": [1.0] * 7}, "position_limits: needs one"),
        ({"gravity": (0.0, -9.81)}, "gravity: needs 3 components"),
    ],
)
def test_from_urdf_refuses_bad_input_in_one_line(kwargs: dict[str, object], message: str) -> None:
    args: dict[str, object] = {"path": panda_urdf_path(), "frame": PANDA_FRAME, "lock": PANDA_LOCKED}
    args.update(kwargs)
    path, frame = args.pop("path"), args.pop("frame")
    with pytest.raises(ConfigError, match=message) as caught:
        Arm.from_urdf(path, frame, **args)  # type: ignore[arg-type]
    assert "\n" not in str(caught.value)


def test_a_file_that_is_no_urdf_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "arm.urdf"
    path.write_text("<sdf/>")
    with pytest.raises(ConfigError, match="not a URDF"):
        Arm.from_urdf(path, "tool")


def test_planar_is_the_planar_arm() -> None:
    assert Arm.planar([10.0] * 3, [1.0] * 3, torque_limits=(54, 24, 6)) == PlanarArm.seed()
    arm = Arm.planar(
        (2.0, 1.0), (0.5, 0.4), com=(0.2, 0.1), gravity=(0.0, -9.81), position_limits=[(-3, 3), (-2, 2)]
    )
    assert arm.gravity_vector == (0.0, -9.81)
    assert arm.position_limits == ((-3.0, 3.0), (-2.0, 2.0))
    with pytest.raises(ConfigError, match="at least 2 links"):
        Arm.planar([1.0], [1.0])
    with pytest.raises(ConfigError, match=r"robot\.length"):
        Arm.planar([1.0, 1.0], [1.0])
    with pytest.raises(ConfigError, match="gravity: needs 2"):
        Arm.planar([1.0, 1.0], [1.0, 1.0], gravity=(0.0, 0.0, -9.81))
    with pytest.raises(ConfigError, match="torque_limits: needs 2"):
        Arm.planar([1.0, 1.0], [1.0, 1.0], torque_limits=[1.0])
    with pytest.raises(TypeError, match="namespace"):
        Arm()


def test_arm_is_a_lazy_export() -> None:
    assert "Arm" in mintorque.__all__
    assert mintorque.Arm is Arm
    assert mintorque.robots.Arm is Arm
    code = (
        "import sys, mintorque; assert 'mintorque.robots.arm' not in sys.modules; mintorque.Arm; print('ok')"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "ok"


def test_the_compiled_step_refuses_a_bounded_step(urdf_arm: PinocchioArm) -> None:
    scheme = Scheme("MBP", damping=10.0)
    with pytest.raises(ConfigError, match=r"BoundedScheme\.of\(scheme, robot\)\.on\(robot\)"):
        CompiledStep(urdf_arm, scheme, bounded=True)
    with pytest.raises(ConfigError, match="no bounded mode"):
        CompiledStep(urdf_arm, BoundedScheme.of(scheme, urdf_arm))  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="must be a mintorque Scheme"):
        CompiledStep(urdf_arm, "MBP")  # type: ignore[arg-type]
    # the bounded step the message names runs on the same arm
    q, qd = np.radians(PANDA_Q0_DEG), np.zeros(7)
    ref = LineTask.from_start(urdf_arm.f(q), (0.0, 1.0, 0.0), 0.1, 1.0).reference(0.0, scheme.horizon)
    step = BoundedScheme.of(scheme, urdf_arm).on(urdf_arm)(q, qd, ref)
    assert np.all(np.abs(step.tau) <= np.array(urdf_arm.torque_limits) + 1e-9)


def test_the_compiled_step_of_a_urdf_arm_is_the_schemes(urdf_arm: PinocchioArm) -> None:
    scheme = Scheme("MBP", damping=10.0, gravity_compensation=True)
    compiled = CompiledStep(urdf_arm, scheme, bounded=False)
    rng = np.random.default_rng(3)
    task = LineTask.from_start(urdf_arm.f(np.radians(PANDA_Q0_DEG)), (0.0, 1.0, 0.0), 0.2, 1.0)
    for k in range(3):
        q = np.radians(PANDA_Q0_DEG) + rng.uniform(-0.3, 0.3, 7)
        qd = rng.uniform(-0.5, 0.5, 7)
        ref = task.reference(0.1 * k, scheme.horizon)
        want, got = scheme.step(urdf_arm, q, qd, ref), compiled(q, qd, ref)
        np.testing.assert_allclose(got.qdd, want.qdd, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(got.tau, want.tau, rtol=1e-9, atol=1e-9)
