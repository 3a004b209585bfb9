"""Experiment files: TOML with [robot], [task] and [control], every key defaulting to the seed.

    [robot]   model = "planar" | "panda" | "urdf"
              planar: links, mass, length (scalar or one per link), com, inertia
              urdf: urdf (path), frame, space ("position" | "planar"), lock (joints to fix)
              all: gravity, q0_deg, torque_limits ("paper", "urdf", "none" or one per joint)
    [task]    path = "long" | "short" | "line"; for "line": direction, length, accel
    [control] method, preview, damping, weights, kp, kd, ts, hold, plant ("ideal" | "mujoco"), substeps,
              gravity_compensation, bounded

Types and key names are checked here; values (signs, sizes, reach) by the objects built.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from mintorque.exceptions import ConfigError, MintorqueError
from mintorque.preview import named_policy
from mintorque.robots import PAPER_TORQUE_LIMITS, SEED_Q0_DEG, PlanarArm, Robot
from mintorque.schemes import Scheme
from mintorque.simulation import check_start
from mintorque.tasks import SEED_ACCEL, SEED_DIRECTION, SEED_LENGTHS, LineTask

_TYPE_TAG = re.compile(r"^(float|int|str|bool|list\[.*\]|literal\[.*\]|function-.*)$")
_STRICT = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


class RobotConfig(BaseModel):
    model_config = _STRICT
    model: Literal["planar", "panda", "urdf"] = "planar"
    # planar arms
    links: int = 3
    mass: float | list[float] = 10.0
    length: float | list[float] = 1.0
    com: list[float] | None = None
    inertia: list[float] | None = None
    # URDF arms
    urdf: str | None = None
    frame: str | None = None
    space: Literal["position", "planar"] = "position"
    lock: list[str] = Field(default_factory=list)
    # all
    gravity: list[float] | None = None
    q0_deg: list[float] | None = None
    torque_limits: Literal["paper", "urdf", "none"] | list[float] | None = None


class TaskConfig(BaseModel):
    model_config = _STRICT
    path: Literal["long", "short", "line"] | None = None
    direction: list[float] | None = None
    length: float | None = None
    accel: float | None = None


class ControlConfig(BaseModel):
    model_config = _STRICT
    method: str = "MBP"
    #: the window p (samples), or a policy that changes it each step: "adaptive" or "learned"
    preview: int | Literal["adaptive", "learned"] = 100
    damping: float = 0.0
    weights: list[float] = Field(default_factory=lambda: [1.0, 1.0])
    kp: float = 10.0
    kd: float = 1.0
    ts: float = 1e-3
    hold: float = 0.0
    plant: Literal["ideal", "mujoco"] = "ideal"
    substeps: int = 10
    #: minimise τ − g(q) instead of τ; default: false for planar arms, true for URDF arms
    gravity_compensation: bool | None = None
    #: enforce the robot's torque limits each step (a QP, ProxSuite)
    bounded: bool = False


class ExperimentConfig(BaseModel):
    model_config = _STRICT
    robot: RobotConfig = Field(default_factory=RobotConfig)
    task: TaskConfig = Field(default_factory=TaskConfig)
    control: ControlConfig = Field(default_factory=ControlConfig)


#: defaults of a line for URDF arms: 0.3 m along +y at 1 m/s²
URDF_LINE = {"direction": [0.0, 1.0, 0.0], "length": 0.3, "accel": 1.0}


@dataclass(frozen=True)
class Experiment:
    """Everything one run needs: the robot, its start configuration, the task and the scheme."""

    robot: Robot
    q0: np.ndarray
    task: LineTask
    scheme: Scheme
    hold: float = 0.0
    name: str = "experiment"
    plant: str = "ideal"
    substeps: int = 10
    bounded: bool = False


def _format_validation_error(error: ValidationError, model: type[BaseModel]) -> str:
    errors = error.errors()
    first = errors[0]
    if isinstance(first.get("input"), str):
        # a string given to a union (an integer or a name): the names it accepts say more
        named = [e for e in errors if e["type"] == "literal_error" and e.get("input") == first.get("input")]
        first = named[0] if named else first
    # drop list indices and the tags pydantic gives the members of a union ("float", "list[float]")
    loc = [str(part) for part in first["loc"] if not isinstance(part, int) and not _TYPE_TAG.match(str(part))]
    where = ".".join(loc)
    if first["type"] == "extra_forbidden":
        section: type[BaseModel] = model
        for part in loc[:-1]:
            annotation = section.model_fields[part].annotation
            assert isinstance(annotation, type) and issubclass(annotation, BaseModel)
            section = annotation
        known = ", ".join(section.model_fields)
        return f"{where}: unknown key {loc[-1]!r} (known: {known})"
    value = first.get("input")
    shown = f", got {value!r}" if not isinstance(value, dict) else ""
    return f"{where}: {first['msg'].lower()}{shown}"


def parse_config(data: dict[str, Any]) -> ExperimentConfig:
    """Validate a decoded TOML document; raise ConfigError with one line on failure."""
    try:
        return ExperimentConfig.model_validate(data)
    except ValidationError as error:
        raise ConfigError(_format_validation_error(error, ExperimentConfig)) from None


def read_toml(path: str | Path) -> dict[str, Any]:
    """Decode a TOML file; raise ConfigError naming the file on any failure."""
    path = Path(path)
    try:
        with path.open("rb") as handle:
            return tomllib.load(handle)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a directory, not an experiment file") from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{path}: not valid TOML: {error}") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(f"{path}: cannot be read: {error}") from None


def _planar_robot(rc: RobotConfig) -> PlanarArm:
    for key in ("urdf", "frame"):
        if key in rc.model_fields_set:
            raise ConfigError(f"robot.{key}: only for model = 'urdf'")
    limits: tuple[float, ...] | None
    if rc.torque_limits == "paper" or (rc.torque_limits is None and rc.links == 3):
        if rc.links != 3:
            raise ConfigError(f"robot.torque_limits: the paper's limits are for 3 links, not {rc.links}")
        limits = PAPER_TORQUE_LIMITS
    elif rc.torque_limits == "urdf":
        raise ConfigError("robot.torque_limits: 'urdf' is only for URDF arms")
    elif isinstance(rc.torque_limits, list):
        limits = tuple(rc.torque_limits)
    else:
        limits = None
    gravity = rc.gravity if rc.gravity is not None else [0.0, 0.0]
    if len(gravity) != 2:
        raise ConfigError(f"robot.gravity: needs 2 components in the plane, got {len(gravity)}")
    return PlanarArm.uniform(
        rc.links,
        rc.mass,
        rc.length,
        com=tuple(rc.com or ()),
        inertias=tuple(rc.inertia or ()),
        gravity_vector=(gravity[0], gravity[1]),
        torque_limits=limits,
    )


def _urdf_robot(rc: RobotConfig) -> Robot:
    from mintorque.robots.urdf import load_urdf, panda

    for key in ("links", "mass", "length", "com", "inertia"):
        if key in rc.model_fields_set:
            raise ConfigError(f"robot.{key}: only for model = 'planar'")
    if rc.model == "panda":
        for key in ("urdf", "frame", "lock"):
            if key in rc.model_fields_set:
                raise ConfigError(f"robot.{key}: the Panda's own is used; set model = 'urdf' for another")
        arm = panda(rc.space, rc.gravity)
    else:
        if rc.urdf is None or rc.frame is None:
            raise ConfigError("robot.urdf and robot.frame: both are needed for model = 'urdf'")
        arm = load_urdf(rc.urdf, rc.frame, rc.space, rc.lock, rc.gravity)
    if rc.torque_limits == "paper":
        raise ConfigError("robot.torque_limits: 'paper' is for the seed's planar 3R arm")
    if rc.torque_limits == "none":
        arm.torque_limits = None
    elif isinstance(rc.torque_limits, list):
        if len(rc.torque_limits) != arm.n or not all(v > 0 for v in rc.torque_limits):
            raise ConfigError(f"robot.torque_limits: needs {arm.n} positive values, got {rc.torque_limits}")
        arm.torque_limits = tuple(rc.torque_limits)
    return arm


def build_robot(rc: RobotConfig) -> tuple[Robot, np.ndarray]:
    """The robot and its start configuration (rad)."""
    if rc.model == "planar":
        robot: Robot = _planar_robot(rc)
        q0_deg = rc.q0_deg if rc.q0_deg is not None else list(SEED_Q0_DEG)
    else:
        robot = _urdf_robot(rc)
        if rc.q0_deg is not None:
            q0_deg = rc.q0_deg
        elif rc.model == "panda":
            from mintorque.robots.urdf import PANDA_Q0_DEG

            q0_deg = list(PANDA_Q0_DEG)
        else:
            raise ConfigError("robot.q0_deg: needed for model = 'urdf' (one angle per joint, degrees)")
    q0 = np.radians(np.asarray(q0_deg, dtype=float))
    check_start(robot, q0)
    return robot, q0


def build_task(tc: TaskConfig, robot: Robot, x0: np.ndarray) -> LineTask:
    """The seed's long or short path (for arms with a 2-D task), or a line."""
    planar = robot.m == 2
    path = tc.path or ("long" if planar else "line")
    if path != "line":
        given = sorted(tc.model_fields_set & {"direction", "length", "accel"})
        if given:
            raise ConfigError(f"task.{given[0]}: only for path = 'line'; path {path!r} is the seed's own")
        if not planar:
            raise ConfigError(f"task.path: {path!r} is one of the seed's planar paths; use path = 'line'")
        return LineTask.seed(path, x0)
    if planar:
        defaults = {"direction": list(SEED_DIRECTION), "length": SEED_LENGTHS["long"], "accel": SEED_ACCEL}
    else:
        defaults = URDF_LINE
    direction = tc.direction if tc.direction is not None else defaults["direction"]
    length = tc.length if tc.length is not None else defaults["length"]
    accel = tc.accel if tc.accel is not None else defaults["accel"]
    return LineTask.from_start(x0, direction, float(length), float(accel))  # type: ignore[arg-type]


def build(config: ExperimentConfig, name: str = "experiment") -> Experiment:
    """Build and check the robot, task and scheme an experiment describes."""
    cc = config.control
    robot, q0 = build_robot(config.robot)
    task = build_task(config.task, robot, robot.f(q0))
    if len(cc.weights) != 2:
        raise ConfigError(f"control.weights: needs two values (ω_k, ω_k+1), got {len(cc.weights)}")
    compensate = (
        cc.gravity_compensation if cc.gravity_compensation is not None else config.robot.model != "planar"
    )
    window = None if isinstance(cc.preview, int) else named_policy(cc.preview)
    p = cc.preview if isinstance(cc.preview, int) else named_policy(cc.preview).p_max
    scheme = Scheme(
        cc.method, cc.damping, p, (cc.weights[0], cc.weights[1]), cc.kp, cc.kd, cc.ts, compensate, window
    )
    if window is not None and (cc.bounded or cc.plant != "ideal"):
        raise ConfigError(f"control.preview: {cc.preview!r} runs on the ideal plant without torque bounds")
    if not (math.isfinite(cc.hold) and cc.hold >= 0):
        raise ConfigError(f"control.hold: must be non-negative, got {cc.hold}")
    if cc.substeps < 1:
        raise ConfigError(f"control.substeps: must be ≥ 1, got {cc.substeps}")
    if cc.bounded and robot.torque_limits is None:
        raise ConfigError('control.bounded: needs robot.torque_limits ("paper", "urdf" or one per joint)')
    task.check_reachable(robot)
    return Experiment(robot, q0, task, scheme, cc.hold, name, cc.plant, cc.substeps, cc.bounded)


def load(path: str | Path) -> Experiment:
    """Read, validate and build the experiment in a TOML file."""
    path = Path(path)
    data = read_toml(path)
    try:
        return build(parse_config(data), name=path.stem)
    except MintorqueError as error:
        raise type(error)(f"{path}: {error}") from None
