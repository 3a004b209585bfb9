"""Sweep files: a base experiment and the keys to vary, expanded lazily into rollouts.

A sweep file is an experiment file (the [robot], [task] and [control] tables of
`mintorque simulate`, every key defaulting to the seed) with up to three more tables:

    [sweep]   chunk = 256            rollouts per chunk: the unit of work, of a Parquet file, of resuming
              base = "exp.toml"      optional: an experiment file to start from (relative to this
                                     file); the [robot], [task], [control] keys here override its keys
    [grid]    KEY = [v1, v2, …]                   each of these values
              KEY = { start = a, stop = b, num = n }   n evenly spaced values from a to b, both
                                                  included (real-valued keys)
    [random]  samples = S                         number of random samples (required)
              seed = 0                            seed of the sampler (default 0)
              KEY = { low = a, high = b }         uniform on [a, b) (integers: a … b, both included;
                                                  a list-valued key takes a list for a and b)
              KEY = [v1, v2, …]                   one of the values, each equally likely

KEY is `table.key` of the experiment (`control.method`, `control.preview`, `control.damping`,
`task.length`, `robot.q0_deg`, …), or `table.key.i` for component i (1-based) of a list-valued
key (`robot.q0_deg.2`: the start angle of joint 2, the other components those of the base).
TOML nests dotted keys, so `control.method = [...]` and `"control.method" = [...]` are the same.
A list-valued key swept whole takes a list of lists, e.g. `robot.q0_deg = [[-45, 135, -135], …]`.

The rollouts are the cartesian product of the grid's keys (the last key varying fastest),
repeated for each of the S random samples (S = 1 without [random]): rollout r is grid point
g = r mod G of sample s = r div G, so the same random draws meet every grid point (MTN and MBP
on the same random start configurations). Sample s's draws are the uniforms
u[sD], …, u[sD + D − 1] of one PCG64 stream (D = one per key, or per component of a vector
range), so any chunk is expanded without the others.

Checked before anything runs, each failure one line: unknown tables and keys, empty lists and
ranges, and every value (each grid value, each choice, both ends of each range) validated as the
experiment schema (`mintorque.experiment`) validates its key; since the schema checks each key on
its own, that is every rollout's configuration validated. What only a built experiment can tell
(a line out of reach from that start, a singular start, a divergence) is a row of the results.

    # examples/sweeps/stability_map.toml: final joint speed over start configurations
    [task]
    path = "long"
    [control]
    damping = 0.0
    [grid]
    control.method = ["MTN", "MBP"]
    robot.q0_deg.2 = { start = -175.0, stop = 175.0, num = 71 }
    robot.q0_deg.3 = { start = -175.0, stop = 175.0, num = 71 }
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import operator
import types
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Generic, Literal, TypeVar, Union, cast, get_args, get_origin

import numpy as np
from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, TypeAdapter, ValidationError
from pydantic.functional_validators import AfterValidator, field_validator, model_validator
from pydantic_core import PydanticCustomError

from mintorque.exceptions import ConfigError
from mintorque.experiment import (
    TASK_KEYS,
    ControlConfig,
    ExperimentConfig,
    RobotConfig,
    TaskConfig,
    default_line,
    default_q0_deg,
    format_validation_error,
    parse_config,
    read_toml,
    resolve,
)
from mintorque.input_limits import MAX_AXIS_VALUES, MAX_CHUNK, MAX_ROLLOUTS, MAX_SEED
from mintorque.schemes.receding import RECEDING
from mintorque.schemes.registry import method as lookup_method

#: version of the normalised document stored with the results
FORMAT = 1
DEFAULT_CHUNK = 256
SECTIONS: dict[str, type[BaseModel]] = {"robot": RobotConfig, "task": TaskConfig, "control": ControlConfig}
TABLES = (*SECTIONS, "sweep", "grid", "random")
RANDOM_OPTIONS = ("samples", "seed")
_SCALARS: dict[type, Kind] = {bool: "bool", int: "int", float: "float", str: "str"}
_STRICT = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)

#: what one value of a key is: a column type of the results
Kind = Literal["float", "int", "str", "bool", "floats", "strs"]


@dataclass(frozen=True)
class Axis:
    """One swept key: the values of its grid, the values a sample chooses from, or a range [low, high).

    Values are as the schema validated them (integers of real-valued keys become floats; vectors
    are tuples). A range has `low` and `high` (numbers, or tuples for a list-valued key) and no values.
    """

    key: str
    kind: Kind
    values: tuple[Any, ...] = ()
    low: Any = None
    high: Any = None

    @property
    def is_range(self) -> bool:
        return self.low is not None

    @property
    def width(self) -> int:
        """Uniforms a sample draws for this key: one per component of a vector range, else one."""
        return len(self.low) if self.is_range and self.kind == "floats" else 1

    def draw(self, u: np.ndarray) -> list[Any]:
        """Values for B samples from their uniforms u ∈ [0, 1) (B × width)."""
        if not self.is_range:
            k = len(self.values)
            return [self.values[i] for i in np.minimum((u[:, 0] * k).astype(np.int64), k - 1)]
        if self.kind == "int":
            span = self.high - self.low
            steps = np.minimum(np.floor(u[:, 0] * (span + 1)).astype(np.int64), span)
            return [int(self.low + i) for i in steps]
        low, high = np.asarray(self.low, dtype=float), np.asarray(self.high, dtype=float)
        x = low + u * (high - low) if self.kind == "floats" else low + u[:, 0] * (high - low)
        return [tuple(float(v) for v in row) for row in x] if self.kind == "floats" else [float(v) for v in x]

    def document(self) -> dict[str, Any]:
        """The axis as JSON: key, kind, then values or low and high."""
        out: dict[str, Any] = {"key": self.key, "kind": self.kind}
        if self.is_range:
            out.update(low=_plain(self.low), high=_plain(self.high))
        else:
            out["values"] = [_plain(v) for v in self.values]
        return out


@dataclass(frozen=True)
class Sweep:
    """A base experiment and its swept keys: G grid points × S samples = `size` rollouts, in chunks.

    `rows(start, stop)` gives the swept values of rollouts start … stop − 1 and `config(values)`
    the experiment document of one of them (the base with those values in it).
    """

    name: str
    base: dict[str, dict[str, Any]]
    grid: tuple[Axis, ...]
    random: tuple[Axis, ...]
    samples: int
    seed: int
    chunk: int
    #: the most joints any rollout's robot can have: the per-joint metric columns
    joints: int
    #: the files the sweep was read from (its base experiment), not part of what it is
    sources: tuple[str, ...] = ()

    @property
    def inputs(self) -> tuple[Path, ...]:
        """The files the rollouts read (URDFs), which a results folder must not hold."""
        files = {self.base.get("robot", {}).get("urdf"), *self.sources}
        for axis in self.axes:
            if axis.key == "robot.urdf":
                files.update(axis.values)
        return tuple(Path(f) for f in sorted(f for f in files if isinstance(f, str)))

    @property
    def axes(self) -> tuple[Axis, ...]:
        return self.grid + self.random

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(axis.key for axis in self.axes)

    @property
    def grid_size(self) -> int:
        return math.prod(len(axis.values) for axis in self.grid)

    @property
    def size(self) -> int:
        return self.grid_size * self.samples

    @property
    def chunks(self) -> int:
        return -(-self.size // self.chunk)

    def chunk_runs(self, index: int) -> range:
        """The run ids of chunk `index`."""
        return range(index * self.chunk, min((index + 1) * self.chunk, self.size))

    def uniforms(self, first: int, last: int) -> np.ndarray:
        """The draws of samples first … last − 1: (last − first) × D uniforms of the seeded stream."""
        width = sum(axis.width for axis in self.random)
        bits = np.random.PCG64(self.seed)
        bits.advance(first * width)
        return np.random.Generator(bits).random((last - first, width))

    def rows(self, start: int, stop: int) -> list[dict[str, Any]]:
        """The swept values of rollouts start … stop − 1, one dict (key → value) each."""
        runs = np.arange(start, stop)
        sample, point = np.divmod(runs, self.grid_size)
        columns: dict[str, list[Any]] = {}
        if self.grid:
            index = np.unravel_index(point, [len(axis.values) for axis in self.grid])
            for axis, i in zip(self.grid, index, strict=True):
                columns[axis.key] = [axis.values[k] for k in i]
        if self.random and len(runs):
            first = int(sample[0])
            u = self.uniforms(first, int(sample[-1]) + 1)[sample - first]
            column = 0
            for axis in self.random:
                columns[axis.key] = axis.draw(u[:, column : column + axis.width])
                column += axis.width
        return [{key: _plain(columns[key][i]) for key in self.keys} for i in range(len(runs))]

    def config(self, values: dict[str, Any]) -> dict[str, dict[str, Any]]:
        """The experiment document of one rollout: the base with its swept values in place."""
        doc = {section: dict(table) for section, table in self.base.items()}
        for key, value in values.items():
            _assign(doc, key, value)
        return doc

    def document(self) -> dict[str, Any]:
        """The normalised sweep, as JSON: what identifies it (not its name); an infinite number (a
        joint range's open end) as the string TOML writes it, "inf" or "-inf"."""
        random = None
        if self.random:
            random = {"samples": self.samples, "seed": self.seed, "keys": [a.document() for a in self.random]}
        return _json_numbers(
            {
                "format": FORMAT,
                "base": self.base,
                "grid": [axis.document() for axis in self.grid],
                "random": random,
                "chunk": self.chunk,
            }
        )

    @property
    def digest(self) -> str:
        """SHA-256 of the normalised document: equal for the same rollouts in the same chunks."""
        text = json.dumps(self.document(), sort_keys=True, separators=(",", ":"), allow_nan=False)
        return hashlib.sha256(text.encode()).hexdigest()


def _json_numbers(value: Any) -> Any:
    """`value` with every non-finite float as the string TOML writes it (JSON has no infinity)."""
    if isinstance(value, dict):
        return {k: _json_numbers(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_numbers(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value


def _plain(value: Any) -> Any:
    """Tuples as lists, so that values are what TOML and JSON give."""
    return [_plain(v) for v in value] if isinstance(value, tuple | list) else value


def _assign(doc: dict[str, dict[str, Any]], key: str, value: Any) -> None:
    section, field, *component = key.split(".")
    table = doc.setdefault(section, {})
    if component:
        vector = list(table[field])
        vector[int(component[0]) - 1] = value
        table[field] = vector
    else:
        table[field] = list(value) if isinstance(value, tuple | list) else value


def _element(annotation: Any) -> Any:
    """The type of one component of a list-valued annotation (None: the key takes no list)."""
    if get_origin(annotation) in (Union, types.UnionType, Annotated):  # the list among its members
        return next((e for e in map(_element, get_args(annotation)) if e is not None), None)
    return get_args(annotation)[0] if get_origin(annotation) is list else None


def _value_type(key: str) -> Any:
    """What one value of a swept key is in the experiment schema (a component's, for `table.key.i`)."""
    section, field, *component = key.split(".")
    info = SECTIONS[section].model_fields[field]
    given: Any = info.annotation
    if get_origin(given) in (Union, types.UnionType):  # None is the schema's "not given": not a value
        given = functools.reduce(operator.or_, (a for a in get_args(given) if a is not type(None)))
    whole = Annotated[(given, *info.metadata)] if info.metadata else given
    return _element(whole) if component else whole


def _swept_keys(table: dict[str, Any], where: str) -> list[tuple[str, Any]]:
    """The (dotted key, specification) pairs of a [grid] or [random] table (nested as TOML nests
    dotted keys), keys checked."""
    found: list[tuple[str, Any]] = []

    def visit(parts: list[str], value: Any) -> None:
        dotted, section = ".".join(parts), parts[0]
        if section not in SECTIONS:
            raise ConfigError(f"[{where}] {dotted}: unknown key; swept keys are robot.*, task.*, control.*")
        fields = SECTIONS[section].model_fields
        components = len(parts) == 2 and isinstance(value, dict) and value and all(map(str.isdigit, value))
        if len(parts) == 1 or components:
            if not isinstance(value, dict):
                raise ConfigError(f"[{where}] {section}: needs a key, e.g. {section}.{next(iter(fields))}")
            for name, inner in value.items():
                visit([*parts, *name.split(".")], inner)
            return
        if parts[1] not in fields:
            known = ", ".join(fields)
            raise ConfigError(f"[{where}] {section}.{parts[1]}: unknown key {parts[1]!r} (known: {known})")
        if len(parts) > 3:
            raise ConfigError(f"[{where}] {dotted}: unknown key; a swept key is table.key or table.key.i")
        if len(parts) == 3:
            if _element(fields[parts[1]].annotation) is None:
                raise ConfigError(f"[{where}] {dotted}: {section}.{parts[1]} is not a list; sweep it whole")
            if not parts[2].isdigit() or int(parts[2]) < 1:
                raise ConfigError(f"[{where}] {dotted}: a component is numbered 1, 2, …, got {parts[2]!r}")
        found.append((dotted, value))

    for name, value in table.items():
        visit(name.split("."), value)
    return found


def _kind(value: Any) -> Kind | None:
    """The column type of a validated value (None: not one, as a list of lists or of mixed values)."""
    if isinstance(value, list | tuple) and value:
        kinds = {_kind(v) for v in value}
        return "floats" if kinds <= {"float", "int"} else "strs" if kinds == {"str"} else None
    return _SCALARS.get(type(value))


def _one_kind(values: list[Any]) -> list[Any]:
    """The values of an axis, all of one column type."""
    if len({_kind(v) for v in values}) != 1 or _kind(values[0]) is None:
        raise PydanticCustomError("sweep", "the values must all be of one kind")
    return values


T = TypeVar("T")
#: the values of a grid axis, or the values a sample chooses from
Values = Annotated[list[T], Field(min_length=1, max_length=MAX_AXIS_VALUES), AfterValidator(_one_kind)]


class Linspace(BaseModel, Generic[T]):
    """`{start, stop, num}` of a grid: num evenly spaced values from start to stop, both included."""

    model_config = _STRICT
    start: T
    stop: T
    num: int

    @field_validator("num", mode="before")
    @classmethod
    def _count(cls, num: Any) -> int:
        if type(num) is not int or not 1 <= num <= MAX_AXIS_VALUES:
            raise PydanticCustomError("sweep", f"num must be an integer from 1 to {MAX_AXIS_VALUES:,}")
        return num

    @model_validator(mode="after")
    def _real(self) -> Linspace[T]:
        if {_kind(self.start), _kind(self.stop)} != {"float"}:
            raise PydanticCustomError("sweep", "start/stop/num is for real-valued keys; list the values")
        return self


class Range(BaseModel, Generic[T]):
    """`{low, high}` of [random]: uniform on [low, high) (integers: low … high), per component for lists."""

    model_config = _STRICT
    low: T
    high: T

    @model_validator(mode="after")
    def _nonempty(self) -> Range[T]:
        kind, low, high = _kind(self.low), _plain(self.low), _plain(self.high)
        if _kind(high) != kind:
            raise PydanticCustomError("sweep", "low and high must be of one kind")
        if kind not in ("float", "int", "floats"):
            raise PydanticCustomError("sweep", "a range needs numbers; else list the values to choose from")
        if kind == "floats" and len(low) != len(high):
            raise PydanticCustomError("sweep", "low and high need as many components")
        pairs = list(zip(low, high, strict=True)) if kind == "floats" else [(low, high)]
        if any(b < a if kind == "int" else b <= a for a, b in pairs):
            raise PydanticCustomError("sweep", "empty range")
        return self


def _shape(raw: Any) -> str | None:
    """The tag of a swept key's specification: a list, or the keys of its table."""
    return "values" if isinstance(raw, list) else ",".join(sorted(raw)) if isinstance(raw, dict) else None


@functools.lru_cache(maxsize=256)
def _spec(where: str, key: str) -> TypeAdapter[Any]:
    """The specifications a key of [grid] or [random] takes, its values of the experiment schema's type."""
    value = _value_type(key)
    if where == "grid":
        table: Any = Annotated[Linspace[value], Tag("num,start,stop")]  # type: ignore[valid-type]
        message = "needs a list of values or {start, stop, num}; {low, high} ranges are for [random]"
    else:
        table = Annotated[Range[value], Tag("high,low")]  # type: ignore[valid-type]
        message = "needs {low, high} or a list of values to choose from"
    values: Any = Annotated[Values[value], Tag("values")]  # type: ignore[valid-type]
    shape = Discriminator(_shape, custom_error_type="shape", custom_error_message=message)
    return TypeAdapter(Annotated[values | table, shape], config=_STRICT)


def _axis(where: str, key: str, raw: Any) -> Axis:
    """The axis of one key of [grid] or [random]; each value checked by the experiment schema."""
    try:
        spec = _spec(where, key).validate_python(raw)
    except ValidationError as error:
        raise ConfigError(f"[{where}] {format_validation_error(error, ExperimentConfig, key)}") from None
    if isinstance(spec, Range):
        return Axis(key, cast(Kind, _kind(spec.low)), low=_tuple(spec.low), high=_tuple(spec.high))
    if isinstance(spec, Linspace):
        return Axis(key, "float", tuple(np.linspace(spec.start, spec.stop, spec.num).tolist()))
    if key == "control.method":
        for name in spec:
            if name.upper() == RECEDING:  # the receding horizon, not a closed-form scheme
                continue
            try:
                lookup_method(name)
            except KeyError as error:
                raise ConfigError(f"[{where}] {key}: {error.args[0]}") from None
    return Axis(key, cast(Kind, _kind(spec[0])), tuple(_tuple(v) for v in spec))


def _tuple(value: Any) -> Any:
    return tuple(value) if isinstance(value, list) else value


class _Options(BaseModel):
    model_config = _STRICT
    chunk: int = Field(DEFAULT_CHUNK, ge=1, le=MAX_CHUNK)
    base: str | None = None


class _Sampling(BaseModel):
    model_config = _STRICT
    samples: int = Field(ge=1, le=MAX_ROLLOUTS)
    seed: int = Field(0, ge=0, le=MAX_SEED)


class _Settings(BaseModel):
    """The [sweep] table, and [random]'s own keys (when it has keys to sample)."""

    model_config = _STRICT
    sweep: _Options = Field(default_factory=_Options)
    random: _Sampling = Field(default_factory=lambda: _Sampling(samples=1))


def _base_vector(config: ExperimentConfig, section: str, field: str) -> list[Any] | None:
    """The value of a list-valued key in the base, or the default the experiment builder uses."""
    value = getattr(getattr(config, section), field)
    if value is None and (section, field) == ("robot", "q0_deg"):
        value = default_q0_deg(config.robot.model)
    if value is None and (section, field) == ("task", "direction"):
        value = default_line(config.robot.model == "planar" or config.robot.space == "planar")["direction"]
    return list(value) if isinstance(value, list) else None


#: the keys that name a file (a URDF, a trajectory CSV): relative to the file that names them
FILE_KEYS = ("robot.urdf", "task.file")


def _resolve_urdf(doc: dict[str, Any], root: Path | None) -> None:
    """Make a relative robot.urdf or task.file of a file's document absolute: relative to that
    file's folder."""
    for key in FILE_KEYS:
        section, field = key.split(".")
        table = doc.get(section)
        if isinstance(table, dict) and isinstance(table.get(field), str) and root is not None:
            table[field] = str(resolve(table[field], root).absolute())


def _resolved_files(key: str, raw: Any, root: Path) -> Any:
    if key not in FILE_KEYS or not isinstance(raw, list):
        return raw
    return [str(resolve(v, root).absolute()) if isinstance(v, str) else v for v in raw]


def _check_files(base: dict[str, Any], swept: list[tuple[str, str, Any]]) -> None:
    """Every file the rollouts read, the base's and each swept one (`swept`: table, key, values),
    exists: a missing one is an error of the sweep file, not a failed row of each rollout naming it."""
    named = [(key, base.get(key.split(".")[0], {}).get(key.split(".")[1])) for key in FILE_KEYS]
    for where, key, raw in swept:
        if key in FILE_KEYS and isinstance(raw, list):  # a grid's values or a [random] key's choices
            named += [(f"[{where}] {key}", value) for value in raw]
    for where, value in named:
        if isinstance(value, str) and not Path(value).is_file():
            raise ConfigError(f"{where}: no such file {value}")


def parse_sweep(data: dict[str, Any], name: str = "sweep", root: Path | None = None) -> Sweep:
    """Check and normalise a decoded sweep file; raise ConfigError with one line on failure.

    `root` is the folder that a relative `[sweep] base` is read from.
    """
    unknown = [t for t in data if t not in TABLES]
    if unknown:
        raise ConfigError(f"unknown table {unknown[0]!r} (known: {', '.join(TABLES)})")
    for table in TABLES:
        if table in data and not isinstance(data[table], dict):
            raise ConfigError(f"{table}: must be a table ([{table}])")
    grid_keys = _swept_keys(data.get("grid", {}), "grid")
    random_table = dict(data.get("random", {}))
    random_options = {k: random_table.pop(k) for k in RANDOM_OPTIONS if k in random_table}
    random_keys = _swept_keys(random_table, "random")
    if random_options and not random_keys:
        raise ConfigError(f"[random] {next(iter(random_options))}: there are no keys to sample")
    try:
        settings = _Settings.model_validate(
            {"sweep": data.get("sweep", {}), **({"random": random_options} if random_keys else {})}
        )
    except ValidationError as error:
        raise ConfigError(format_validation_error(error, _Settings)) from None

    base, sources = _base(data, settings.sweep.base, root)
    config = parse_config(base)
    if not grid_keys and not random_keys:
        raise ConfigError("nothing to sweep: give keys to vary in [grid] or [random]")

    _check_swept(grid_keys, random_keys, config, base)

    if root is not None:  # swept URDF files, like the base's, are relative to this file's folder
        grid_keys = [(k, _resolved_files(k, raw, root)) for k, raw in grid_keys]
        random_keys = [(k, _resolved_files(k, raw, root)) for k, raw in random_keys]
    _check_files(
        base, [("grid", k, raw) for k, raw in grid_keys] + [("random", k, raw) for k, raw in random_keys]
    )
    grid = tuple(_axis("grid", key, raw) for key, raw in grid_keys)
    random = tuple(_axis("random", key, raw) for key, raw in random_keys)
    parse_config(base)  # the base with the filled-in vectors
    sampling, joints = settings.random, _joints(config, grid + random)
    sweep = Sweep(
        name, base, grid, random, sampling.samples, sampling.seed, settings.sweep.chunk, joints, sources
    )
    if sweep.size > MAX_ROLLOUTS:
        raise ConfigError(f"the sweep has {sweep.size:,} rollouts; the limit is {MAX_ROLLOUTS:,}")
    return sweep


def _check_swept(
    grid_keys: list[tuple[str, Any]],
    random_keys: list[tuple[str, Any]],
    config: ExperimentConfig,
    base: dict[str, Any],
) -> None:
    """Each swept key once, whole or by component (a component's vector then filled into `base`),
    and a task key only where the base's path has it."""
    keys = [key for key, _ in grid_keys + random_keys]
    table_of = {key: "random" for key, _ in random_keys} | {key: "grid" for key, _ in grid_keys}
    for key in keys:
        where = table_of[key]
        if keys.count(key) > 1:
            raise ConfigError(f"[{where}] {key}: swept twice (a key is in [grid] or in [random], once)")
        parent = key.rsplit(".", 1)[0]
        if key.count(".") == 2 and parent in keys:
            raise ConfigError(f"[{where}] {key}: {parent} is swept whole too; sweep it whole or by component")
    for key in keys:
        if key.count(".") == 2:
            section, field, index = key.split(".")
            vector = _base_vector(config, section, field)
            if vector is None:
                raise ConfigError(
                    f"[{table_of[key]}] {key}: sweeping a component needs {section}.{field} "
                    "as a list in the base experiment"
                )
            if int(index) > len(vector):
                raise ConfigError(
                    f"[{table_of[key]}] {key}: {section}.{field} has {len(vector)} components in the base"
                )
            base.setdefault(section, {})[field] = vector
    task_path = config.task.path or ("long" if config.robot.model == "planar" else "line")
    if "task.path" not in keys:
        for key in keys:
            section, field = key.split(".")[:2]
            if section == "task" and field != "path" and field not in TASK_KEYS[task_path]:
                owners = " or ".join(repr(p) for p, known in TASK_KEYS.items() if field in known)
                base_path = f"the base's path is {task_path!r}"
                raise ConfigError(f"[{table_of[key]}] {key}: only for task.path = {owners}; {base_path}")


def _base(
    data: dict[str, Any], base_file: str | None, root: Path | None
) -> tuple[dict[str, Any], tuple[str, ...]]:
    """The base experiment: the `[sweep] base` file's tables (URDF paths relative to it) with the
    sweep file's own tables over them; and the files it was read from."""
    base: dict[str, dict[str, Any]] = {}
    sources: tuple[str, ...] = ()
    if base_file is not None:
        path = resolve(base_file, root)
        base = {k: dict(v) if isinstance(v, dict) else v for k, v in read_toml(path).items()}
        _resolve_urdf(base, path.parent)
        sources = (str(path),)
    for section in SECTIONS:
        if section in data:
            own = {k: dict(v) if isinstance(v, dict) else v for k, v in data.items() if k == section}
            _resolve_urdf(own, root)
            base[section] = {**base.get(section, {}), **own[section]}
    return base, sources


def _joints(config: ExperimentConfig, axes: tuple[Axis, ...]) -> int:
    """The most joints of any rollout that can run: the length of its start configuration."""
    swept = {axis.key: axis for axis in axes}
    if "robot.q0_deg" in swept:
        axis = swept["robot.q0_deg"]
        return len(axis.low) if axis.is_range else max(len(v) for v in axis.values)
    models = swept["robot.model"].values if "robot.model" in swept else (config.robot.model,)
    return max(len(config.robot.q0_deg or default_q0_deg(model) or ()) for model in models)


def load_sweep(path: str | Path) -> Sweep:
    """Read and check the sweep file at `path`; errors name the file."""
    path = Path(path)
    data = read_toml(path)
    try:
        return parse_sweep(data, name=path.stem, root=path.parent)
    except ConfigError as error:
        raise ConfigError(f"{path}: {error}") from None
