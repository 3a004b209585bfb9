"""URDF arms through Pinocchio: any URDF file, and the Franka Panda of `example-robot-data`.

The URDF is read once as text and prepared for dynamics: visual and collision geometry are
dropped (the model needs inertias, not meshes), so are joint friction and damping (not part of
τ = M q̈ + S q̇ + g), and the joints asked to be locked become fixed.
The same prepared text builds the Pinocchio model and, for a MuJoCo plant, the MuJoCo model, so
both engines simulate one description.
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import math
import os
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mintorque.exceptions import ConfigError
from mintorque.files import read_text
from mintorque.input_limits import MAX_JOINTS, MAX_MAGNITUDE
from mintorque.robots.pinocchio import PinocchioArm

#: the Panda's ready pose (deg), a common non-singular start configuration
PANDA_Q0_DEG = (0.0, -45.0, 0.0, -135.0, 0.0, 90.0, 45.0)
PANDA_FRAME = "panda_hand_tcp"
PANDA_LOCKED = ("panda_finger_joint1", "panda_finger_joint2")

TASK_AXES = {"position": (0, 1, 2), "planar": (0, 1), "pose": (0, 1, 2, 3, 4, 5)}
#: the position range written for a continuous joint made revolute: no limit in practice
CONTINUOUS_RANGE = 1e9
#: the attribute that marks such a joint in the prepared URDF
CONTINUOUS_MARK = "mintorque_continuous"


def panda_urdf_path() -> Path:
    """The Panda's URDF as installed by the `example-robot-data` package."""
    try:
        root = importlib.metadata.distribution("example-robot-data").locate_file("cmeel.prefix/share")
    except importlib.metadata.PackageNotFoundError:
        raise ConfigError("robot.model: 'panda' needs the example-robot-data package") from None
    path = Path(str(root)) / "example-robot-data/robots/panda_description/urdf/panda.urdf"
    if not path.exists():
        raise ConfigError(f"robot.model: the Panda's URDF is missing from example-robot-data ({path})")
    return path


#: the numeric attributes of the elements the dynamics read
NUMERIC = {
    "mass": ("value",),
    "inertia": ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"),
    "origin": ("xyz", "rpy"),
    "axis": ("xyz",),
    "limit": ("effort", "velocity", "lower", "upper"),
}


def _check_numbers(root: ET.Element, source: str) -> None:
    """Refuse a number of the model that is not one, not finite, beyond ±1e150, or a negative mass
    (the URDF parser would read it as 0, or build a model that is no arm)."""
    for owner in [*root.iter("link"), *root.iter("joint")]:
        for element in owner.iter():
            for name in NUMERIC.get(element.tag, ()):
                text = element.get(name)
                if text is None:
                    continue
                where = f"{owner.tag} {owner.get('name')!r}: <{element.tag} {name}={text[:40]!r}>"
                try:
                    values = [float(v) for v in text.split()]
                except ValueError:
                    raise ConfigError(f"robot.urdf: {source}: {where} is not a number") from None
                if not all(math.isfinite(v) and abs(v) <= MAX_MAGNITUDE for v in values):
                    raise ConfigError(f"robot.urdf: {source}: {where} must be finite and within ±1e150")
                if element.tag == "mass" and values and values[0] < 0:
                    raise ConfigError(f"robot.urdf: {source}: {where}: a mass cannot be negative")
                if element.tag == "limit" and name in ("effort", "velocity") and values and values[0] < 0:
                    raise ConfigError(f"robot.urdf: {source}: {where}: a limit cannot be negative")
        _check_element(owner, source)


def _check_element(owner: ET.Element, source: str) -> None:
    """Refuse what the URDF parser takes but no arm has: an inertia that is not positive
    semi-definite, a moving joint's axis of length 0, and a position range with lower > upper."""
    what = f"robot.urdf: {source}: {owner.tag} {owner.get('name')!r}"
    inertia = owner.find("inertial/inertia")
    if owner.tag == "link" and inertia is not None:
        i = {k: float(inertia.get(k, "0")) for k in NUMERIC["inertia"]}
        matrix = np.array(
            [[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]], [i["ixz"], i["iyz"], i["izz"]]]
        )
        scale = float(np.max(np.abs(matrix)))
        if scale > 0 and np.linalg.eigvalsh(matrix / scale)[0] < -1e-12:
            raise ConfigError(f"{what}: its inertia is not positive semi-definite (no body's is negative)")
    if owner.tag != "joint" or owner.get("type") in ("fixed", "floating", "planar"):
        return
    axis = owner.find("axis")
    if axis is not None and not any(float(v) != 0 for v in axis.get("xyz", "1 0 0").split()):
        raise ConfigError(f"{what}: <axis xyz={axis.get('xyz')!r}> has no direction")
    limit = owner.find("limit")
    if limit is not None and owner.get("type") != "continuous":
        lower, upper = float(limit.get("lower", "0")), float(limit.get("upper", "0"))
        if lower > upper:
            raise ConfigError(f"{what}: its position range has lower {lower:g} > upper {upper:g}")


def _check_tree(root: ET.Element, source: str) -> None:
    """Refuse joints that do not make a tree of the links: a link that is the child of two joints
    (a loop below the root), a joint that names a link the file lacks, or no root (a loop through
    every link)."""
    links = {link.get("name") for link in root.findall("link")}
    parent_of: dict[str | None, str | None] = {}
    for joint in root.findall("joint"):  # the model's joints (a <transmission> names joints too)
        name = joint.get("name")
        parent, child = joint.find("parent"), joint.find("child")
        ends = (None if parent is None else parent.get("link"), None if child is None else child.get("link"))
        for end in ends:
            if end not in links:
                raise ConfigError(
                    f"robot.urdf: {source}: joint {name!r} names a link {end!r} the file does not have"
                )
        if ends[1] in parent_of:
            raise ConfigError(
                f"robot.urdf: {source}: link {ends[1]!r} is the child of two joints "
                f"({parent_of[ends[1]]!r} and {name!r}): the links must form a tree, with no loop"
            )
        parent_of[ends[1]] = name
    if links and all(link in parent_of for link in links):
        raise ConfigError(
            f"robot.urdf: {source}: every link is some joint's child, so there is no root: a loop"
        )


def prepare_urdf(text: str, locked: Sequence[str] = (), source: str = "URDF") -> str:
    """The URDF without visual and collision geometry and with the `locked` joints fixed."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as error:
        raise ConfigError(f"robot.urdf: {source} is not valid XML: {error}") from None
    if root.tag != "robot":
        raise ConfigError(
            f"robot.urdf: {source} is not a URDF (its root element is <{root.tag}>, not <robot>)"
        )
    for link in root.iter("link"):
        for child in [c for c in link if c.tag in ("visual", "collision")]:
            link.remove(child)
    _check_numbers(root, source)
    _check_tree(root, source)
    for joint in root.iter("joint"):
        # joint friction and damping are not part of the rigid-body model τ = M q̈ + S q̇ + g
        for child in [c for c in joint if c.tag in ("dynamics", "safety_controller")]:
            joint.remove(child)
    for joint in root.iter("joint"):
        if joint.get("type") == "continuous":
            # one angle, no position limit: the same dynamics as Pinocchio's unbounded revolute
            # joint, whose configuration is (cos q, sin q), with q itself as the coordinate
            joint.set("type", "revolute")
            limit = joint.find("limit")
            if limit is None:
                limit = ET.SubElement(joint, "limit", {"effort": "0", "velocity": "0"})
            limit.set("lower", f"{-CONTINUOUS_RANGE:g}")
            limit.set("upper", f"{CONTINUOUS_RANGE:g}")
            joint.set(CONTINUOUS_MARK, "true")
    names = {j.get("name") for j in root.iter("joint")}
    for name in locked:
        if name not in names:
            raise ConfigError(f"robot.lock: no joint {name!r} in {source}")
    for joint in root.iter("joint"):
        if joint.get("name") in locked:
            joint.set("type", "fixed")
            for child in [c for c in joint if c.tag in ("limit", "axis", "dynamics", "mimic")]:
                joint.remove(child)
    return ET.tostring(root, encoding="unicode")


@contextlib.contextmanager
def _captured_stderr() -> Iterator[Callable[[], list[str]]]:
    """Collect what C++ libraries (urdfdom) write to file descriptor 2 instead of showing it."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 2)
        lines: list[str] = []
        try:
            yield lambda: lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            lines.extend(sink.read().decode(errors="replace").splitlines())


#: words of a frame name that suggest a tool or end effector
TOOL_WORDS = ("tcp", "tool", "ee", "end_effector", "effector", "hand", "gripper", "flange", "tip", "wrist")


def ranked_frames(model: Any) -> list[str]:
    """The model's frame names, the end-effector-like first: frames at the end of a branch (no
    other frame hangs from them), then names with a tool word, then deeper in the tree (more joints
    above); the model's order breaks ties."""
    frames = [f for f in model.frames if f.name != "universe"]
    parents = {model.frames[int(f.parentFrame)].name for f in frames}

    def depth(joint: int) -> int:
        count = 0
        while joint > 0:
            joint, count = int(model.parents[joint]), count + 1
        return count

    def words(name: str) -> bool:
        parts = name.lower().replace("-", "_").split("_")
        return any(w in parts or (len(w) > 3 and w in name.lower()) for w in TOOL_WORDS)

    ranked = sorted(
        enumerate(frames),
        key=lambda item: (
            item[1].name in parents,
            not words(item[1].name),
            -depth(int(item[1].parentJoint)),
            item[0],
        ),
    )
    seen: list[str] = []
    for _, f in ranked:
        if f.name not in seen:
            seen.append(f.name)
    return seen


def load_urdf(
    path: str | Path,
    frame: str,
    task: str = "position",
    locked: Sequence[str] = (),
    gravity: Sequence[float] | None = None,
    name: str | None = None,
) -> PinocchioArm:
    """A `PinocchioArm` from a URDF file: the position of `frame` (3-D, or x-y for task='planar')."""
    import pinocchio as pin

    path = Path(path)
    try:
        text = read_text(path, "a URDF file")
    except ConfigError as error:
        raise ConfigError(f"robot.urdf: {error}") from None
    if task not in TASK_AXES:
        raise ConfigError(f"robot.task: unknown task {task!r} (known: {', '.join(TASK_AXES)})")
    prepared = prepare_urdf(text, locked, str(path))
    failure: Exception | None = None
    with _captured_stderr() as captured:
        try:
            model = pin.buildModelFromXML(prepared)
        except (RuntimeError, ValueError) as exc:
            failure = exc
    if failure is not None:
        said = [line.strip() for line in captured() if line.strip().startswith("Error:")]
        message = said[0].removeprefix("Error:").strip() if said else str(failure).strip().split("\n")[0]
        raise ConfigError(f"robot.urdf: Pinocchio cannot build a model from {path}: {message}")
    if model.nv == 0:
        raise ConfigError(f"robot.urdf: {path} has no movable joint")
    if model.nv > MAX_JOINTS:
        raise ConfigError(f"robot.urdf: {path} has {model.nv} movable joints; the limit is {MAX_JOINTS}")
    if model.nq != model.nv:  # prepare_urdf leaves only one-angle joints: this is some other kind
        odd = [model.names[j] for j in range(1, model.njoints) if model.joints[j].nq != model.joints[j].nv]
        raise ConfigError(
            f"robot.urdf: joint {odd[0] if odd else '?'!r} of {path} is neither revolute, continuous "
            "nor prismatic (floating and planar joints are not supported)"
        )
    if not model.existFrame(frame):
        names = ranked_frames(model)
        shown = ", ".join(names[:12]) + (f", … ({len(names)} in all)" if len(names) > 12 else "")
        raise ConfigError(
            f"robot.frame: no frame {frame!r} in {path} (frames, the end-effector-like first: {shown}; "
            "mintorque inspect lists them)"
        )
    if gravity is not None:
        if len(gravity) != 3:
            raise ConfigError(f"robot.gravity: needs 3 components for a URDF arm, got {len(gravity)}")
        model.gravity.linear[:] = gravity
    limits = tuple(float(v) for v in model.effortLimit)
    usable = all(np.isfinite(v) and v > 0 for v in limits) and len(limits) == model.nv
    arm = PinocchioArm(
        model,
        model.getFrameId(frame),
        TASK_AXES[task],
        name or f"{path.stem} ({model.nv} joints, frame {frame})",
        limits if usable else None,
    )
    arm.urdf = prepared
    arm.source = str(path)
    arm.locked_joints = tuple(locked)
    arm.joint_names = tuple(model.names[j] for j in range(1, model.njoints))
    continuous = {j.get("name") for j in ET.fromstring(prepared).iter("joint") if j.get(CONTINUOUS_MARK)}
    arm.continuous_joints = tuple(name for name in arm.joint_names if name in continuous)
    arm.velocity_limits, arm.position_limits = urdf_kinematic_limits(model, arm.joint_names, continuous)
    return arm


def urdf_kinematic_limits(
    model: Any, names: Sequence[str], continuous: set[str | None]
) -> tuple[tuple[float, ...] | None, tuple[tuple[float, float], ...] | None]:
    """The velocity and position limits a URDF's `limit` tags give (None where no joint has one):
    a velocity of 0 is none, and a continuous joint has no position range."""
    speed = [float(v) if np.isfinite(v) and v > 0 else np.inf for v in model.velocityLimit]
    pairs = []
    for name, lo, hi in zip(names, model.lowerPositionLimit, model.upperPositionLimit, strict=True):
        free = name in continuous or not (np.isfinite(lo) and np.isfinite(hi) and lo < hi)
        pairs.append((-np.inf, np.inf) if free else (float(lo), float(hi)))
    velocity = tuple(speed) if any(np.isfinite(speed)) else None
    position = tuple(pairs) if any(np.isfinite(p[0]) for p in pairs) else None
    return velocity, position


def panda(task: str = "position", gravity: Sequence[float] | None = None) -> PinocchioArm:
    """The 7-joint Franka Panda (fingers locked), position of its tool centre point."""
    return load_urdf(panda_urdf_path(), PANDA_FRAME, task, PANDA_LOCKED, gravity, "Franka Panda (7 joints)")
