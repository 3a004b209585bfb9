"""Experiment files: TOML with [robot], [task] and [control], every key defaulting to the seed.

    [robot]   model = "planar", links, mass, length (scalar or one per link), com, inertia,
              gravity, q0_deg, torque_limits ("paper", "none" or one per link)
    [task]    path = "long" | "short" | "line"; for "line": direction, length, accel
    [control] method, preview, damping, weights, kp, kd, ts, hold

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
from mintorque.robots import PAPER_TORQUE_LIMITS, SEED_Q0_DEG, PlanarArm, Robot
from mintorque.schemes import Scheme
from mintorque.simulation import check_start
from mintorque.tasks import SEED_ACCEL, SEED_DIRECTION, SEED_LENGTHS, LineTask

_TYPE_TAG = re.compile(r"^(float|int|str|bool|list\[.*\]|literal\[.*\]|function-.*)$")
_STRICT = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


class RobotConfig(BaseModel):
    model_config = _STRICT
    model: Literal["planar"] = "planar"
    links: int = 3
    mass: float | list[float] = 10.0
    length: float | list[float] = 1.0
    com: list[float] | None = None
    inertia: list[float] | None = None
    gravity: list[float] = Field(default_factory=lambda: [0.0, 0.0])
    q0_deg: list[float] = Field(default_factory=lambda: list(SEED_Q0_DEG))
    torque_limits: Literal["paper", "none"] | list[float] | None = None


class TaskConfig(BaseModel):
    model_config = _STRICT
    path: Literal["long", "short", "line"] = "long"
    direction: list[float] = Field(default_factory=lambda: list(SEED_DIRECTION))
    length: float = SEED_LENGTHS["long"]
    accel: float = SEED_ACCEL


class ControlConfig(BaseModel):
    model_config = _STRICT
    method: str = "MBP"
    preview: int = 100
    damping: float = 0.0
    weights: list[float] = Field(default_factory=lambda: [1.0, 1.0])
    kp: float = 10.0
    kd: float = 1.0
    ts: float = 1e-3
    hold: float = 0.0


class ExperimentConfig(BaseModel):
    model_config = _STRICT
    robot: RobotConfig = Field(default_factory=RobotConfig)
    task: TaskConfig = Field(default_factory=TaskConfig)
    control: ControlConfig = Field(default_factory=ControlConfig)


@dataclass(frozen=True)
class Experiment:
    """Everything one run needs: the robot, its start configuration, the task and the scheme."""

    robot: Robot
    q0: np.ndarray
    task: LineTask
    scheme: Scheme
    hold: float = 0.0
    name: str = "experiment"


def _format_validation_error(error: ValidationError, model: type[BaseModel]) -> str:
    first = error.errors()[0]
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


def build(config: ExperimentConfig, name: str = "experiment") -> Experiment:
    """Build and check the robot, task and scheme an experiment describes."""
    rc, tc, cc = config.robot, config.task, config.control
    limits: tuple[float, ...] | None
    if rc.torque_limits == "paper":
        if rc.links != 3:
            raise ConfigError(f"robot.torque_limits: the paper's limits are for 3 links, not {rc.links}")
        limits = PAPER_TORQUE_LIMITS
    elif rc.torque_limits is None:
        limits = PAPER_TORQUE_LIMITS if rc.links == 3 else None
    elif rc.torque_limits == "none":
        limits = None
    else:
        limits = tuple(rc.torque_limits)
    if len(rc.gravity) != 2:
        raise ConfigError(f"robot.gravity: needs 2 components in the plane, got {len(rc.gravity)}")
    robot = PlanarArm.uniform(
        rc.links,
        rc.mass,
        rc.length,
        com=tuple(rc.com or ()),
        inertias=tuple(rc.inertia or ()),
        gravity_vector=(rc.gravity[0], rc.gravity[1]),
        torque_limits=limits,
    )
    q0 = np.radians(np.asarray(rc.q0_deg, dtype=float))
    check_start(robot, q0)
    x0 = robot.f(q0)
    if tc.path == "line":
        task = LineTask.from_start(x0, tc.direction, tc.length, tc.accel)
    else:
        given = sorted(tc.model_fields_set & {"direction", "length", "accel"})
        if given:
            raise ConfigError(f"task.{given[0]}: only for path = 'line'; path {tc.path!r} is the seed's own")
        task = LineTask.seed(tc.path, x0)
    if len(cc.weights) != 2:
        raise ConfigError(f"control.weights: needs two values (ω_k, ω_k+1), got {len(cc.weights)}")
    scheme = Scheme(cc.method, cc.damping, cc.preview, (cc.weights[0], cc.weights[1]), cc.kp, cc.kd, cc.ts)
    if not (math.isfinite(cc.hold) and cc.hold >= 0):
        raise ConfigError(f"control.hold: must be non-negative, got {cc.hold}")
    task.check_reachable(robot)
    return Experiment(robot, q0, task, scheme, cc.hold, name)


def load(path: str | Path) -> Experiment:
    """Read, validate and build the experiment in a TOML file."""
    path = Path(path)
    data = read_toml(path)
    try:
        return build(parse_config(data), name=path.stem)
    except MintorqueError as error:
        raise type(error)(f"{path}: {error}") from None
