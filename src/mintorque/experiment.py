"""Experiment files: TOML with [robot], [task] and [control], every key defaulting to the seed.

    [robot]   model = "planar" | "panda" | "urdf"
              planar: links, mass, length (scalar or one per link), com, inertia
              urdf: urdf (path), frame, space ("position" | "planar" | "pose"), lock (joints to fix)
              all: gravity, q0_deg (or q0: rad, and m for prismatic joints), torque_limits ("paper",
              "urdf", "none" or one per joint), velocity_limits, position_limits ("urdf", "none" or one
              value / [lower, upper] per joint, rad/s and rad), acceleration_limits ("auto", "none" or
              one per joint, rad/s²)
    [task]    path = "long" | "short" | "line" | "circle" | "waypoints" | "file"; for "line": direction,
              length, accel; "circle": center (or radius and toward: from the start), angle, normal
              (3-D), accel; "waypoints": points, accel or duration, orientation (pose tasks: a
              rotation vector per waypoint, from the start orientation, rad); "file": file (CSV of
              t, x, y (, z) and optional derivatives)
    [control] method, preview, preview_steps, damping, weights, kp, kd, ts, hold,
              plant ("ideal" | "mujoco"), substeps, gravity_compensation, bounded; for
              method = "RH": weighting, knots, spacing, resolve_every, iterations, terminal

Types and key names are checked here; values (signs, sizes, reach) by the objects built.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from mintorque.exceptions import ConfigError, MintorqueError
from mintorque.files import MAX_TOML_BYTES, read_text
from mintorque.input_limits import (
    MAX_JOINTS,
    MAX_MAGNITUDE,
    MAX_PREVIEW,
    MAX_PREVIEW_STEPS,
    MAX_SAMPLES,
    MAX_SUBSTEPS,
    check_plant_steps,
    check_weights,
)
from mintorque.robots import PAPER_TORQUE_LIMITS, SEED_Q0_DEG, PlanarArm, Robot
from mintorque.robots.limits import auto_braking, check_pairs, check_values, defined, start_within
from mintorque.schemes import SEED_KD, SEED_KP, SEED_PREVIEW, SEED_TS, Scheme
from mintorque.schemes.objectives import Weighting, torque_span
from mintorque.schemes.ptr import torque_max
from mintorque.schemes.receding import MAX_ITERATIONS, MAX_KNOTS, RECEDING, RecedingHorizon
from mintorque.schemes.registry import PTR
from mintorque.schemes.scheme import SEED_KV
from mintorque.schemes.window import Lookahead, named_policy, require_ideal_plant
from mintorque.simulation.loop import check_first_step, check_size, check_start
from mintorque.tasks import (
    SEED_ACCEL,
    SEED_DIRECTION,
    SEED_LENGTHS,
    CircleTask,
    LineTask,
    PoseTask,
    Task,
    WaypointsTask,
    read_trajectory,
)
from mintorque.tasks.line import unit_vector
from mintorque.tasks.waypoints import MAX_WAYPOINTS

_STRICT = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)

#: a real number of an experiment: finite, and small enough that its square is too
Real = Annotated[float, Field(ge=-MAX_MAGNITUDE, le=MAX_MAGNITUDE)]
Positive = Annotated[float, Field(gt=0, le=MAX_MAGNITUDE)]
NonNegative = Annotated[float, Field(ge=0, le=MAX_MAGNITUDE)]
#: one value per joint (or per link, per component)
Reals = Annotated[list[Real], Field(max_length=MAX_JOINTS)]
Vector3 = Annotated[list[Real], Field(min_length=3, max_length=3)]
Positives = Annotated[list[Positive], Field(max_length=MAX_JOINTS)]
#: a position range [lower, upper]: finite, or ±inf for no limit on that side
Pair = Annotated[list[Annotated[float, Field(allow_inf_nan=True)]], Field(min_length=2, max_length=2)]


class RobotConfig(BaseModel):
    model_config = _STRICT
    model: Literal["planar", "panda", "urdf"] = "planar"
    # planar arms
    links: int = Field(3, ge=2, le=MAX_JOINTS)
    mass: Positive | Positives = 10.0
    length: Positive | Positives = 1.0
    com: Reals | None = None
    inertia: Annotated[list[NonNegative], Field(max_length=MAX_JOINTS)] | None = None
    # URDF arms
    urdf: str | None = None
    frame: str | None = None
    #: the task: the frame's position (x, y, z), its x-y, or its pose (position and orientation)
    space: Literal["position", "planar", "pose"] = "position"
    lock: Annotated[list[str], Field(max_length=10 * MAX_JOINTS)] = Field(default_factory=list)
    # all
    gravity: Annotated[list[Real], Field(max_length=3)] | None = None
    q0_deg: Reals | None = None
    #: the start in the joints' own units, rad and (prismatic joints) m; instead of q0_deg
    q0: Reals | None = None
    torque_limits: Literal["paper", "urdf", "none"] | Positives | None = None
    velocity_limits: Literal["urdf", "none"] | Positives | None = None
    #: [lower, upper] per joint (rad, or m for a prismatic joint); ±inf for a joint without a range
    position_limits: Literal["urdf", "none"] | Annotated[list[Pair], Field(max_length=MAX_JOINTS)] | None = (
        None
    )
    #: the braking the viability bound counts on; "auto": `mintorque.robots.limits.auto_braking`
    acceleration_limits: Literal["auto", "none"] | Positives | None = None


class TaskConfig(BaseModel):
    model_config = _STRICT
    path: Literal["long", "short", "line", "circle", "waypoints", "file"] | None = None
    direction: Annotated[list[Real], Field(max_length=3)] | None = None
    length: Positive | None = None
    accel: Positive | None = None
    # circles
    center: Annotated[list[Real], Field(max_length=3)] | None = None
    #: or the centre from the start: `radius` m along `toward` (a direction, normalised)
    radius: Positive | None = None
    toward: Annotated[list[Real], Field(max_length=3)] | None = None
    angle: Real | None = None
    normal: Annotated[list[Real], Field(max_length=3)] | None = None
    # waypoints
    points: (
        Annotated[list[Annotated[list[Real], Field(max_length=3)]], Field(max_length=MAX_WAYPOINTS)] | None
    ) = None
    duration: Positive | None = None
    #: the frame's orientation at each waypoint (pose tasks): the rotation from the start's, world
    #: axes, as a rotation vector [rx, ry, rz] (rad)
    orientation: Annotated[list[Vector3], Field(min_length=1, max_length=MAX_WAYPOINTS)] | None = None
    # a recorded trajectory (CSV)
    file: str | None = None


#: the [task] keys each path takes (the seed's paths take none)
TASK_KEYS = {
    "line": ("direction", "length", "accel"),
    "circle": ("center", "radius", "toward", "angle", "normal", "accel"),
    "waypoints": ("points", "accel", "duration", "orientation"),
    "file": ("file",),
    "long": (),
    "short": (),
}


#: a receding horizon's defaults (method = "RH")
RH_DEFAULTS = RecedingHorizon()


class ControlConfig(BaseModel):
    model_config = _STRICT
    method: str = Field("MBP", max_length=64)
    #: the window p (samples), or a policy that changes it: "adaptive", "learned", "rl" or "lookahead"
    preview: (
        Annotated[int, Field(ge=1, le=MAX_PREVIEW)] | Literal["adaptive", "learned", "rl", "lookahead"]
    ) = SEED_PREVIEW
    #: N, the previewed steps of a preview scheme, each of length T = p T_s (1: the seed's preview)
    preview_steps: int = Field(1, ge=1, le=MAX_PREVIEW_STEPS)
    damping: NonNegative = 0.0
    weights: Annotated[list[Positive], Field(max_length=2)] = Field(default_factory=lambda: [1.0, 1.0])
    kp: NonNegative = SEED_KP
    kd: NonNegative = SEED_KD
    #: method = "PTR" only: K_V = kv I of its velocity-level task (s⁻¹)
    kv: NonNegative = SEED_KV
    ts: Positive = SEED_TS
    hold: NonNegative = 0.0
    plant: Literal["ideal", "mujoco"] = "ideal"
    substeps: int = Field(10, ge=1, le=MAX_SUBSTEPS)
    #: minimise τ − g(q) instead of τ; default: false for planar arms, true for URDF arms
    gravity_compensation: bool | None = None
    #: enforce the robot's torque limits each step (a QP, ProxSuite)
    bounded: bool = False
    #: method = "RH" only: W, the horizon's knots H and spacing Δ (s), the control samples between
    #: two solves (default Δ / T_s), SQP iterations per solve, and the terminal condition
    weighting: Literal["I", "Minv", "Minv2"] = "I"
    knots: int = Field(RH_DEFAULTS.knots, ge=2, le=MAX_KNOTS)
    spacing: Positive = RH_DEFAULTS.spacing
    resolve_every: int | None = Field(None, ge=1, le=MAX_SAMPLES)
    iterations: int = Field(RH_DEFAULTS.iterations, ge=1, le=MAX_ITERATIONS)
    terminal: Literal["free", "rest"] = "free"


#: the [control] keys only a receding horizon reads, and those only the closed-form schemes read
RECEDING_KEYS = ("weighting", "knots", "spacing", "resolve_every", "iterations", "terminal")
SCHEME_KEYS = ("preview", "preview_steps", "weights")
#: the [control] keys only PTR reads, and those it has no use for (its unknown is the torque now,
#: its cost the next sample's: no window, weights or damping; it keeps the torque limits itself)
NOT_PTR_KEYS = (*SCHEME_KEYS, "damping")


class ExperimentConfig(BaseModel):
    model_config = _STRICT
    robot: RobotConfig = Field(default_factory=RobotConfig)
    task: TaskConfig = Field(default_factory=TaskConfig)
    control: ControlConfig = Field(default_factory=ControlConfig)


#: defaults of a line for URDF arms: 0.3 m along +y at 1 m/s²
URDF_LINE = {"direction": [0.0, 1.0, 0.0], "length": 0.3, "accel": 1.0}


def default_q0_deg(model: str) -> list[float] | None:
    """The start angles (degrees) of a robot without robot.q0_deg: the seed's, the Panda's, or none (a
    URDF arm needs its own)."""
    if model == "planar":
        return list(SEED_Q0_DEG)
    if model == "panda":
        from mintorque.robots.urdf import PANDA_Q0_DEG

        return list(PANDA_Q0_DEG)
    return None


def default_line(planar: bool) -> dict[str, Any]:
    """The direction, length and accel of a task without them: the seed's line for a task in the
    plane (planar arms, URDF arms with space = "planar"), `URDF_LINE` else."""
    if planar:
        return {"direction": list(SEED_DIRECTION), "length": SEED_LENGTHS["long"], "accel": SEED_ACCEL}
    return copy.deepcopy(URDF_LINE)


@dataclass(frozen=True)
class Experiment:
    """Everything one run needs: the robot, its start configuration, the task and the scheme."""

    robot: Robot
    q0: np.ndarray
    task: Task
    scheme: Scheme
    hold: float = 0.0
    name: str = "experiment"
    plant: str = "ideal"
    substeps: int = 10
    bounded: bool = False
    #: the receding horizon of method = "RH" (then `scheme` is the instantaneous scheme of its W,
    #: whose task feedback it shares); None for a scheme
    receding: RecedingHorizon | None = None


def _location(loc: tuple[Any, ...], model: type[BaseModel]) -> tuple[list[str], type[BaseModel]]:
    """The keys of an error's location, and the table (model) that holds the last one.

    The location is walked along the models: list indices, and the tags pydantic gives the
    members of a union below a field ("float", "list[...]"), are dropped.
    """
    keys: list[str] = []
    holder: type[BaseModel] = model
    section: type[BaseModel] | None = model
    for part in loc:
        if not isinstance(part, str) or section is None:
            continue
        keys.append(part)
        holder = section
        field = section.model_fields.get(part)
        annotation = field.annotation if field is not None else None
        section = annotation if isinstance(annotation, type) and issubclass(annotation, BaseModel) else None
    return keys, holder


def format_validation_error(error: ValidationError, model: type[BaseModel], where: str | None = None) -> str:
    """One line for a pydantic error: `key: what is wrong, got value`.

    The key is the error's location in `model` (`control.damping`), or `where` if given: the key
    of a value validated on its own, which is shown even if it is a table.
    """
    errors = error.errors()
    first = errors[0]
    if isinstance(first.get("input"), str):
        # a string given to a union (an integer or a name): the names it accepts say more
        named = [e for e in errors if e["type"] == "literal_error" and e.get("input") == first.get("input")]
        first = named[0] if named else first
    elif first["type"].endswith("_type") or first["type"] == "literal_error":
        # a union's member of the right type says what is wrong with the value ("must be positive")
        valued = [e for e in errors if not e["type"].endswith("_type") and e["type"] != "literal_error"]
        first = valued[0] if valued else first
    keys, holder = _location(tuple(first["loc"]), model)
    own, where = where is not None, where or ".".join(keys) or "the file"
    if first["type"] == "missing":
        return f"{where}: needed"
    if first["type"] == "extra_forbidden":
        top = " at the top level" if len(keys) == 1 else ""
        return f"{where}: unknown key {keys[-1]!r}{top} (known: {', '.join(holder.model_fields)})"
    value = first.get("input")
    shown = f", got {_short(value)}" if own or not isinstance(value, dict) else ""
    bounds = {
        "less_than_equal": ("le", "≤"),
        "greater_than_equal": ("ge", "≥"),
        "too_long": ("max_length", ""),
    }
    if first["type"] == "too_short" and not value:
        return f"{where}: empty list; give at least one value"
    zero = first.get("ctx", {}).get("gt" if first["type"] == "greater_than" else "ge")
    if first["type"] in ("greater_than", "greater_than_equal") and zero == 0:
        sign = "positive" if first["type"] == "greater_than" else "non-negative"
        return f"{where}: must be {sign}{shown}"
    if first["type"] in bounds:
        name, sign = bounds[first["type"]]
        limit = first.get("ctx", {}).get(name)
        if first["type"] == "too_long":
            return f"{where}: at most {limit:,} values, got {_short(value)}"
        shown_limit = f"{limit:g}" if isinstance(limit, float) else f"{limit:,}"
        return f"{where}: must be {sign} {shown_limit}{shown}"
    message = first["msg"]  # "Input should be 'I', 'Minv' …": only its first letter lowered
    return f"{where}: {message[:1].lower()}{message[1:]}{shown}"


def _short(value: Any, width: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= width else text[: width - 1] + "…"


def parse_config(data: dict[str, Any]) -> ExperimentConfig:
    """Validate a decoded TOML document; raise ConfigError with one line on failure."""
    try:
        return ExperimentConfig.model_validate(data)
    except ValidationError as error:
        raise ConfigError(format_validation_error(error, ExperimentConfig)) from None


def read_toml(path: str | Path) -> dict[str, Any]:
    """Decode a TOML file (a regular file, at most `files.MAX_TOML_BYTES`); ConfigError naming it."""
    path = Path(path)
    text = read_text(path, "a TOML file", MAX_TOML_BYTES)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{path}: not valid TOML: {error}") from None
    except RecursionError:
        raise ConfigError(f"{path}: not valid TOML: nested too deeply") from None


def _planar_robot(rc: RobotConfig) -> PlanarArm:
    for key in ("urdf", "frame"):
        if key in rc.model_fields_set:
            raise ConfigError(f"robot.{key}: only for model = 'urdf'")
    if "space" in rc.model_fields_set:
        raise ConfigError(
            f"robot.space: {rc.space!r} is for URDF arms (model = 'panda' or 'urdf'); "
            "a planar arm's task is its end effector's x-y position"
        )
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
    for key in ("velocity_limits", "position_limits"):
        if getattr(rc, key) == "urdf":
            raise ConfigError(f"robot.{key}: 'urdf' is only for URDF arms")
    velocity = rc.velocity_limits if isinstance(rc.velocity_limits, list) else None
    position = rc.position_limits if isinstance(rc.position_limits, list) else None
    return PlanarArm.uniform(
        rc.links,
        rc.mass,
        rc.length,
        com=tuple(rc.com or ()),
        inertias=tuple(rc.inertia or ()),
        gravity_vector=(gravity[0], gravity[1]),
        torque_limits=limits,
        velocity_limits=None if velocity is None else tuple(velocity),
        position_limits=None if position is None else tuple(tuple(p) for p in position),
    )


@functools.lru_cache(maxsize=8)
def _loaded_arm(
    path: Path | None,
    stamp: tuple[int, int],
    frame: str | None,
    space: str,
    lock: tuple[str, ...],
    gravity: Any,
) -> Robot:
    """A URDF arm as loaded (the Panda for path None), kept for the next experiment on the same
    file (`stamp`: its modification time and size), as a sweep builds one per rollout."""
    from mintorque.robots.urdf import load_urdf, panda

    if path is None:
        return panda(space, gravity)
    assert frame is not None
    return load_urdf(path, frame, space, lock, gravity)


def _urdf_robot(rc: RobotConfig, root: Path | None = None) -> Robot:
    for key in ("links", "mass", "length", "com", "inertia"):
        if key in rc.model_fields_set:
            raise ConfigError(f"robot.{key}: only for model = 'planar'")
    if rc.model == "panda":
        for key in ("urdf", "frame", "lock"):
            if key in rc.model_fields_set:
                raise ConfigError(f"robot.{key}: the Panda's own is used; set model = 'urdf' for another")
        path, stamp = None, (0, 0)
    else:
        if rc.urdf is None or rc.frame is None:
            raise ConfigError("robot.urdf and robot.frame: both are needed for model = 'urdf'")
        path = resolve(rc.urdf, root)
        try:
            info = path.stat()
            stamp = (info.st_mtime_ns, info.st_size)
        except OSError:
            stamp = (0, 0)  # load_urdf says what is wrong with the path
    gravity = None if rc.gravity is None else tuple(rc.gravity)
    # a copy of the loaded arm: it shares the (read-only) model, and takes its own torque limits
    arm = copy.copy(_loaded_arm(path, stamp, rc.frame, rc.space, tuple(rc.lock), gravity))
    if rc.torque_limits == "paper":
        raise ConfigError("robot.torque_limits: 'paper' is for the seed's planar 3R arm")
    if rc.torque_limits == "none":
        arm.torque_limits = None
    elif isinstance(rc.torque_limits, list):
        if len(rc.torque_limits) != arm.n or not all(v > 0 for v in rc.torque_limits):
            raise ConfigError(f"robot.torque_limits: needs {arm.n} positive values, got {rc.torque_limits}")
        arm.torque_limits = tuple(rc.torque_limits)
    if rc.velocity_limits == "none":
        arm.velocity_limits = None
    elif isinstance(rc.velocity_limits, list):
        arm.velocity_limits = check_values("velocity_limits", rc.velocity_limits, arm.n)
    if rc.position_limits == "none":
        arm.position_limits = None
    elif isinstance(rc.position_limits, list):
        arm.position_limits = check_pairs(rc.position_limits, arm.n)
    return arm


def resolve(file: str | Path, root: Path | None) -> Path:
    """A path named in a file: relative paths are from that file's folder `root`."""
    path = Path(file).expanduser()
    return path if path.is_absolute() or root is None else root / path


def build_robot(rc: RobotConfig, root: Path | None = None) -> tuple[Robot, np.ndarray]:
    """The robot and its start configuration (rad); a relative URDF path is from `root`."""
    robot: Robot = _planar_robot(rc) if rc.model == "planar" else _urdf_robot(rc, root)
    q0 = start_of(rc, robot)
    check_start(robot, q0)
    return _with_braking(robot, rc.acceleration_limits, q0), q0


def start_of(rc: RobotConfig, robot: Robot) -> np.ndarray:
    """q0 (rad, and m for prismatic joints): robot.q0 as given, or robot.q0_deg in radians (an arm
    with a prismatic joint takes q0, as a length in degrees means nothing), or the model's default."""
    if rc.q0 is not None:
        if rc.q0_deg is not None:
            raise ConfigError("robot.q0 or robot.q0_deg: give one of them")
        if len(rc.q0) != robot.n:
            raise ConfigError(f"robot.q0: needs {robot.n} values (rad, and m for a slide), got {len(rc.q0)}")
        return np.asarray(rc.q0, dtype=float)
    q0_deg = rc.q0_deg if rc.q0_deg is not None else default_q0_deg(rc.model)
    if q0_deg is None:
        raise ConfigError(
            "robot.q0_deg: needed for model = 'urdf' (one angle per joint, degrees; or robot.q0 in rad and m)"
        )
    sliding = [i for i, slides in enumerate(robot.prismatic) if slides]
    if sliding:
        names = getattr(robot, "joint_names", ())
        joint = repr(names[sliding[0]]) if len(names) > sliding[0] else f"{sliding[0] + 1}"
        raise ConfigError(
            f"robot.q0_deg: joint {joint} is prismatic; give robot.q0 instead (rad, and m for a slide)"
        )
    return np.radians(np.asarray(q0_deg, dtype=float))


def _with_braking(robot: Robot, given: str | list[float] | None, q0: np.ndarray) -> Robot:
    """The robot with its acceleration_limits: given, none, or `auto_braking` at q0 (the default)."""
    if given == "none":
        braking = None
    elif isinstance(given, list):
        braking = check_values("acceleration_limits", given, robot.n)
    else:
        braking = auto_braking(robot, q0)
    if isinstance(robot, PlanarArm):
        return dataclasses.replace(robot, acceleration_limits=braking)
    robot.acceleration_limits = braking
    return robot


def build_task(tc: TaskConfig, robot: Robot, x0: np.ndarray, root: Path | None = None) -> Task:
    """The seed's long or short path (for arms with a 2-D task), a line, a circle, waypoints or a
    recorded trajectory (a relative file path is from `root`). x0 is the start position; for a
    pose task (`Robot.pose`) the task is the position's with the orientation held (`PoseTask`)."""
    planar = robot.position_rows == 2
    path = tc.path or ("long" if planar else "line")
    given = sorted(k for k in tc.model_fields_set if k != "path")
    wrong = [k for k in given if k not in TASK_KEYS[path]]
    if wrong:
        owners = [p for p, keys in TASK_KEYS.items() if wrong[0] in keys]
        raise ConfigError(f"task.{wrong[0]}: only for path = {' or '.join(map(repr, owners))}, not {path!r}")
    if path in ("long", "short"):
        if not planar:
            raise ConfigError(f"task.path: {path!r} is one of the seed's planar paths; use path = 'line'")
        return LineTask.seed(path, x0)
    defaults = default_line(planar)
    accel = tc.accel if tc.accel is not None else defaults["accel"]
    if path == "circle":
        return CircleTask.from_start(
            x0, circle_center(tc, x0), _needed(tc.angle, "task.angle"), float(accel), tc.normal
        )
    if path == "waypoints":
        if tc.points is None:
            raise ConfigError(
                "task.points: needed for path = 'waypoints' ([[x, y], ...] or [[x, y, z], ...])"
            )
        if tc.duration is not None:
            if tc.accel is not None:
                raise ConfigError("task.accel or task.duration: give one of them for waypoints")
            return WaypointsTask.from_start(x0, tc.points, None, tc.duration)
        return WaypointsTask.from_start(x0, tc.points, float(accel))
    if path == "file":
        if tc.file is None:
            raise ConfigError("task.file: needed for path = 'file' (a CSV of t, x, y (, z) …)")
        return read_trajectory(resolve(tc.file, root), robot.position_rows, x0)
    direction = tc.direction if tc.direction is not None else defaults["direction"]
    length = tc.length if tc.length is not None else defaults["length"]
    return LineTask.from_start(x0, direction, float(length), float(accel))


def _needed(value: float | None, key: str) -> float:
    if value is None:
        raise ConfigError(f"{key}: needed for path = 'circle'")
    return value


def circle_center(tc: TaskConfig, x0: np.ndarray) -> list[float]:
    """A circle's centre: task.center, or x0 + radius u from the start, u = toward / ‖toward‖."""
    relative = (tc.radius, tc.toward)
    if tc.center is not None:
        if any(v is not None for v in relative):
            raise ConfigError("task.center or task.radius and task.toward: give the centre one way")
        return list(tc.center)
    if tc.radius is None or tc.toward is None:
        raise ConfigError(
            "task.center (or task.radius and task.toward: the centre from the start): needed for a circle"
        )
    if len(tc.toward) != len(x0):
        raise ConfigError(f"task.toward: needs {len(x0)} components for this robot, got {len(tc.toward)}")
    return [
        float(c)
        for c in np.asarray(x0, dtype=float) + tc.radius * unit_vector(np.asarray(tc.toward), "task.toward")
    ]


def build(config: ExperimentConfig, name: str = "experiment", root: Path | None = None) -> Experiment:
    """Build and check the robot, task and scheme an experiment describes.

    `root` is the folder of the experiment file, that relative paths in it are read from. The
    run's size is checked here too (`mintorque.input_limits`), before anything is allocated.
    """
    cc = config.control
    robot, q0 = build_robot(config.robot, root)
    x0 = robot.f(q0)
    task = build_task(config.task, robot, x0[: robot.position_rows], root)
    turns = [(float(r[0]), float(r[1]), float(r[2])) for r in config.task.orientation or []]
    if robot.pose:  # the orientation held at the start's, or turning through the waypoints'
        rotation = x0[robot.position_rows :]
        task = PoseTask(task, (float(rotation[0]), float(rotation[1]), float(rotation[2])), tuple(turns))
    elif config.task.orientation is not None:
        raise ConfigError("task.orientation: needs a pose task ([robot] space = 'pose')")
    wk, wk1 = check_weights(cc.weights)
    compensate = (
        cc.gravity_compensation if cc.gravity_compensation is not None else config.robot.model != "planar"
    )
    receding = _receding(cc, compensate)
    _check_ptr_keys(cc, robot)
    window = None if isinstance(cc.preview, int) else named_policy(cc.preview)
    p = cc.preview if isinstance(cc.preview, int) else named_policy(cc.preview).p_max
    scheme = (
        receding.scheme()
        if receding is not None
        else Scheme(
            cc.method,
            cc.damping,
            p,
            (float(wk), float(wk1)),
            cc.kp,
            cc.kd,
            cc.ts,
            compensate,
            window,
            cc.preview_steps,
            kv=cc.kv,
        )
    )
    scheme.torque_span(robot)  # W_B needs the robot's torque limits
    if window is not None:
        require_ideal_plant(repr(cc.preview), cc.bounded, cc.plant == "ideal")
    task.check_reachable(robot)  # before the run's size: a path out of reach is blamed on the path
    samples = check_size(robot, task, scheme.ts, cc.hold)
    if isinstance(scheme.window, Lookahead):  # its rollouts grow with the samples²
        scheme.window.check_run(task.duration, scheme.ts, cc.hold, robot.n)
    if cc.plant != "ideal":
        check_plant_steps(samples, cc.substeps)
    if cc.bounded:
        if (
            not any(defined(v) for v in (robot.torque_limits, robot.velocity_limits))
            and robot.position_limits is None
        ):
            raise ConfigError(
                "control.bounded: needs robot.torque_limits, velocity_limits or position_limits "
                '("paper" or "urdf", or one per joint)'
            )
        start_within(robot, q0)
    if receding is not None and receding.torque_bounds and torque_span(robot.torque_limits) is None:
        raise ConfigError("control.bounded: RH keeps the torque limits and needs one for every joint")
    return Experiment(robot, q0, task, scheme, cc.hold, name, cc.plant, cc.substeps, cc.bounded, receding)


def _check_ptr_keys(cc: ControlConfig, robot: Robot) -> None:
    """PTR's keys for PTR only, the keys it has no use for refused for it, and its torque limits."""
    given = cc.model_fields_set
    if cc.method.upper() != PTR:
        if "kv" in given:
            raise ConfigError("control.kv: only for method = 'PTR' (its velocity-level task gain)")
        return
    others = [k for k in NOT_PTR_KEYS if k in given]
    if others:
        raise ConfigError(
            f"control.{others[0]}: not for method = 'PTR' (its cost is the next sample's torque)"
        )
    if cc.bounded:
        raise ConfigError(
            "control.bounded: not for method = 'PTR': it keeps the torque limits itself "
            "(its unknown is the torque), and no joint-speed or range limit"
        )
    torque_max(robot)  # a finite torque limit on every joint


def _receding(cc: ControlConfig, compensate: bool) -> RecedingHorizon | None:
    """The receding horizon of method = "RH" (None for a scheme, which takes none of its keys)."""
    if cc.method.upper() != RECEDING:
        given = [k for k in RECEDING_KEYS if k in cc.model_fields_set]
        if given:
            raise ConfigError(f"control.{given[0]}: only for method = 'RH' (a receding horizon)")
        return None
    others = [k for k in SCHEME_KEYS if k in cc.model_fields_set]
    if others:
        raise ConfigError(f"control.{others[0]}: not for method = 'RH' (its horizon is knots × spacing)")
    return RecedingHorizon(
        Weighting.parse(cc.weighting),
        cc.knots,
        cc.spacing,
        cc.resolve_every,
        cc.iterations,
        terminal=cc.terminal,
        damping=cc.damping,
        kp=cc.kp,
        kd=cc.kd,
        ts=cc.ts,
        gravity_compensation=compensate,
        torque_bounds=cc.bounded,
    )


def inspect_robot(path: str | Path) -> dict[str, Any]:
    """`mintorque.report.arm.summary` of the robot an experiment (or a file of only [robot]) builds."""
    from mintorque.report.arm import summary

    path = Path(path)
    data = read_toml(path)
    try:
        config = parse_config(data)
        robot, q0 = build_robot(config.robot, path.parent)
    except MintorqueError as error:
        raise type(error)(f"{path}: {error}") from None
    return summary(robot, q0)


def load(path: str | Path) -> Experiment:
    """Read, validate and build the experiment in a TOML file, and check that its first control
    step computes (`check_first_step`: a reference step, 0.5–1.3 ms, which `build` leaves
    out so that a sweep's rollouts do not pay it; one of them that overflows is a diverged row)."""
    path = Path(path)
    data = read_toml(path)
    try:
        e = build(parse_config(data), name=path.stem, root=path.parent)
        check_first_step(e.robot, e.task, e.scheme, e.q0)
        return e
    except MintorqueError as error:
        raise type(error)(f"{path}: {error}") from None
