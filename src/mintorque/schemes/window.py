"""Window policies: the preview window p_k chosen from the state and the task.

One general policy, a small network y = W_L σ(… σ(W_1 φ_k + b_1) …) + b_L (σ = tanh), read by
one of two heads:

    value head    p_k = clip(round(y), p_min, p_max)            (one output)
    choice head   p_k = c_{argmax y}, c the candidate windows    (one output per candidate)

held for `every` samples (p_k is chosen at k = 0, every, 2 every, …). The features are

    φ_k = (1, ‖q̇_k‖ T̄, ‖M(q_k + q̇_k T̄) − M(q_k)‖_F / ‖M(q_k)‖_F, min(T_f − t_k, T̄)⁺ / T̄, A,
           ‖(I − J⁺J) q̇_k‖ T̄, min(t_k / T_f, 1)),

with T̄ = p_max T_s the longest window, T_f the end of the path, A its peak acceleration and
J⁺J q̇ = Jᵀ (J Jᵀ + λ² I)⁻¹ J q̇ (λ² = `NULL_DAMPING`) the part of q̇ that moves the task: the
sixth feature is the self-motion's joint travel over the longest window.

Substitutions give every policy of the package:

    fixed p          no hidden layer, θ = (p, 0, …), p_min = p_max = p
    linear θ         no hidden layer, one output: p_k = clip(round(θ · φ_k), p_min, p_max)
                     (the adaptive rule `ADAPTIVE`, and `learned()`, trained by CMA-ES)
    network          tanh hidden layers and a choice head (the RL agent's policy network, `rl()`)

The compiled rollouts evaluate the same function inside their loop
(`mintorque.fast.windows.window_policy` computes φ_k and calls `network_window`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from mintorque.compiled import kernel
from mintorque.exceptions import ConfigError
from mintorque.files import read_text
from mintorque.input_limits import MAX_MAGNITUDE, MAX_PREVIEW, check_lookahead, samples_of
from mintorque.robots.base import Array, Robot

FEATURES = (
    "bias",
    "joint_travel",
    "inertia_change",
    "time_left",
    "task_accel",
    "self_motion",
    "progress",
)
#: λ² of the damped pseudo-inverse in the self-motion feature (J Jᵀ + λ² I stays invertible)
NULL_DAMPING = 1e-10
#: the most layers, and the widest layer, a policy file may hold (a policy costs what it computes)
MAX_LAYERS, MAX_WIDTH = 8, 256


@kernel(error_model="python", fastmath=False)
def network_window(
    params: Array, dims: np.ndarray, choices: np.ndarray, phi: Array, hidden: Array, p_min: int, p_max: int
) -> int:
    """p_k from the features φ: y = W_L σ(… σ(W_1 φ + b_1) …) + b_L, σ = tanh, each layer's W
    (row-major, dims[l+1] × dims[l]) then b in `params`; then p = choices[argmax y] (a choice
    head) or clip(round(y), p_min, p_max), rounding half up (a value head, `choices` empty).
    A non-finite output gives p_max (the longest choice). `hidden` holds 2 max(dims) floats.

    Compiled, and the one copy: `WindowPolicy.window` calls it from Python, the compiled
    rollouts from their loop.
    """
    width = hidden.shape[0] // 2
    layers = dims.shape[0] - 1
    offset = 0
    for layer in range(layers):
        d_in, d_out = dims[layer], dims[layer + 1]
        src = (layer - 1) % 2 * width
        dst = layer % 2 * width
        bias = offset + d_out * d_in
        for j in range(d_out):
            v = params[bias + j]
            row = offset + j * d_in
            if layer == 0:
                for i in range(d_in):
                    v += params[row + i] * phi[i]
            else:
                for i in range(d_in):
                    v += params[row + i] * hidden[src + i]
            hidden[dst + j] = math.tanh(v) if layer < layers - 1 else v
        offset = bias + d_out
    out = (layers - 1) % 2 * width
    if choices.shape[0] > 0:
        best, pick = -math.inf, -1
        for j in range(choices.shape[0]):
            v = hidden[out + j]
            if not math.isfinite(v):
                return p_max
            if v > best:
                best, pick = v, j
        return choices[pick]
    v = hidden[out] + 0.5  # rounding half up: p = floor(v), compared as a float (no overflow)
    if not math.isfinite(v) or v >= p_max:
        return p_max
    if v < p_min:
        return p_min
    return math.floor(v)


def _list(value: object, what: str) -> list:
    if not isinstance(value, list):
        raise TypeError(f"{what} must be a list, got {type(value).__name__}")
    return value


def _numbers(value: object, what: str) -> tuple[float, ...]:
    """A JSON list of numbers (not booleans) as floats."""
    items = _list(value, what)
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in items):
        raise TypeError(f"{what} must be a list of numbers")
    return tuple(float(v) for v in items)


@dataclass(frozen=True)
class Layer:
    """One layer of a policy network: y = W x + b (W as rows)."""

    weight: tuple[tuple[float, ...], ...]
    bias: tuple[float, ...]


def _finite(name: str, values: Array) -> None:
    if not (np.all(np.isfinite(values)) and np.all(np.abs(values) <= MAX_MAGNITUDE)):
        raise ConfigError(f"preview policy {name!r}: its numbers must be finite, within ±{MAX_MAGNITUDE:g}")


@dataclass(frozen=True)
class WindowPolicy:
    """p_k from φ_k (see the module docstring): a linear policy θ (`theta`, one number per
    feature, shorter is padded with zeros) or a network (`layers`, tanh between them), read by a
    value head on [p_min, p_max] or, with `choices`, a choice head; p_k held for `every` samples."""

    name: str
    theta: tuple[float, ...] = ()
    p_min: int = 1
    p_max: int = 200
    layers: tuple[Layer, ...] = ()
    choices: tuple[int, ...] = ()
    every: int = 1

    def __post_init__(self) -> None:
        name = self.name
        F = len(FEATURES)
        if bool(self.theta) == bool(self.layers):
            raise ConfigError(f"preview policy {name!r}: give either θ or the layers of a network")
        try:
            theta = tuple(float(v) for v in self.theta)
            layers = tuple(
                Layer(
                    tuple(tuple(float(v) for v in row) for row in layer.weight),
                    tuple(float(v) for v in layer.bias),
                )
                for layer in self.layers
            )
            choices = tuple(int(c) for c in self.choices)
        except (TypeError, ValueError, OverflowError) as error:
            raise ConfigError(f"preview policy {name!r}: {error}") from None
        if theta and len(theta) > F:
            raise ConfigError(
                f"preview policy {name!r}: θ has {len(theta)} numbers, one per feature at most ({F})"
            )
        _finite(name, np.array(theta, dtype=float))
        if len(layers) > MAX_LAYERS:
            raise ConfigError(f"preview policy {name!r}: at most {MAX_LAYERS} layers")
        d_in = None
        for i, layer in enumerate(layers):
            rows = len(layer.weight)
            cols = {len(row) for row in layer.weight}
            if (
                rows < 1
                or len(cols) != 1
                or len(layer.bias) != rows
                or not 1 <= max(rows, *cols) <= MAX_WIDTH
            ):
                raise ConfigError(
                    f"preview policy {name!r}: layer {i + 1} needs an r × c weight (r, c ≤ {MAX_WIDTH}) "
                    "and r biases"
                )
            (c,) = cols
            if c < 1:
                raise ConfigError(f"preview policy {name!r}: layer {i + 1} takes no input")
            if d_in is not None and c != d_in:
                raise ConfigError(
                    f"preview policy {name!r}: layer {i + 1} takes {c} inputs, layer {i} gives {d_in}"
                )
            if i == 0 and c > F:
                raise ConfigError(
                    f"preview policy {name!r}: layer 1 takes {c} inputs, there are {F} features"
                )
            d_in = rows
            _finite(name, np.array(layer.weight, dtype=float))
            _finite(name, np.array(layer.bias, dtype=float))
        outputs = 1 if theta else d_in
        for label, value in (("p_min", self.p_min), ("p_max", self.p_max), ("every", self.every)):
            if not isinstance(value, int) or isinstance(value, bool):
                raise ConfigError(f"preview policy {name!r}: {label} must be an integer, got {value!r}")
        if choices:
            if outputs != len(choices):
                raise ConfigError(
                    f"preview policy {name!r}: {len(choices)} choices need as many outputs, not {outputs}"
                )
            if not all(1 <= c <= MAX_PREVIEW for c in choices):
                raise ConfigError(f"preview policy {name!r}: the choices must be windows 1 … {MAX_PREVIEW:,}")
            object.__setattr__(self, "p_min", min(choices))
            object.__setattr__(self, "p_max", max(choices))
        elif outputs != 1:
            raise ConfigError(f"preview policy {name!r}: a network without choices needs one output")
        if not 1 <= self.p_min <= self.p_max <= MAX_PREVIEW:
            raise ConfigError(f"preview policy {name!r}: needs integers 1 ≤ p_min ≤ p_max ≤ {MAX_PREVIEW:,}")
        if not 1 <= self.every <= MAX_PREVIEW:
            raise ConfigError(f"preview policy {name!r}: every must be an integer 1 … {MAX_PREVIEW:,}")
        object.__setattr__(self, "theta", theta)
        object.__setattr__(self, "layers", layers)
        object.__setattr__(self, "choices", choices)

    @classmethod
    def fixed(cls, p: int) -> WindowPolicy:
        """The constant window p."""
        return cls(str(p), (float(p),), p, p)

    @property
    def dims(self) -> tuple[int, ...]:
        """(inputs, widths of the layers): the inputs are all features, a shorter first layer padded."""
        if self.theta:
            return (len(FEATURES), 1)
        return (len(FEATURES), *(len(layer.bias) for layer in self.layers))

    @property
    def params(self) -> Array:
        """Every layer's W (row-major, padded to all features in the first) then b, one array."""
        F = len(FEATURES)
        if self.theta:
            return np.array([*self.theta, *[0.0] * (F - len(self.theta)), 0.0])
        parts = []
        for i, layer in enumerate(self.layers):
            W = np.array(layer.weight, dtype=float)
            if i == 0:
                W = np.hstack((W, np.zeros((W.shape[0], F - W.shape[1]))))
            parts += [W.ravel(), np.array(layer.bias, dtype=float)]
        return np.concatenate(parts)

    @property
    def constant(self) -> bool:
        """Whether p_k never changes (then no feature needs computing)."""
        if self.p_min == self.p_max or len(self.choices) == 1:
            return True
        return bool(self.theta) and not any(self.theta[1:])

    @property
    def fixed_window(self) -> int:
        """p of a constant policy (its value at φ = (1, 0, …, 0))."""
        return self.window(np.eye(len(FEATURES))[0])

    def features(
        self, robot: Robot, q: Array, qd: Array, t_left: float, accel: float, ts: float, duration: float
    ) -> Array:
        """φ_k at the state (q_k, q̇_k), with t_left = T_f − t_k, T_f = duration and the task's
        peak acceleration."""
        T = self.p_max * ts
        M = robot.M(q)
        change = np.linalg.norm(robot.M(q + qd * T) - M) / np.linalg.norm(M)
        left = min(max(t_left, 0.0), T) / T
        J = robot.J(q)
        y = np.linalg.solve(J @ J.T + NULL_DAMPING * np.eye(J.shape[0]), J @ qd)
        null = float(np.linalg.norm(qd - J.T @ y)) * T
        progress = min(max(duration - t_left, 0.0) / duration, 1.0) if duration > 0 else 1.0
        return np.array([1.0, float(np.linalg.norm(qd)) * T, float(change), left, accel, null, progress])

    def window(self, phi: Array) -> int:
        """p_k from the features φ (`network_window`)."""
        dims = np.array(self.dims, dtype=np.int64)
        choices = np.array(self.choices, dtype=np.int64)
        hidden = np.empty(2 * int(dims.max()))
        phi = np.asarray(phi, dtype=float)
        return int(network_window(self.params, dims, choices, phi, hidden, self.p_min, self.p_max))

    def choose(
        self, robot: Robot, q: Array, qd: Array, t_left: float, accel: float, ts: float, duration: float
    ) -> int:
        """p_k for the state and the task."""
        if self.constant:
            return self.fixed_window
        return self.window(self.features(robot, q, qd, t_left, accel, ts, duration))

    def to_json(self) -> str:
        body: dict[str, object] = {"name": self.name}
        if self.theta:
            body |= {"features": list(FEATURES[: len(self.theta)]), "theta": list(self.theta)}
        else:
            body |= {
                "features": list(FEATURES[: len(self.layers[0].weight[0])]),
                "activation": "tanh",
                "layers": [
                    {"weight": [list(r) for r in L.weight], "bias": list(L.bias)} for L in self.layers
                ],
            }
        if self.choices:
            body["choices"] = list(self.choices)
        else:
            body |= {"p_min": self.p_min, "p_max": self.p_max}
        body["every"] = self.every
        return json.dumps(body, indent=2) + "\n"

    @classmethod
    def from_json(cls, text: str, source: str = "policy") -> WindowPolicy:
        """Parse a policy file; raise ConfigError with one line when it is not one."""
        if len(text) > 50_000_000:
            raise ConfigError(f"{source}: not a window policy (larger than 50 MB)")
        try:
            data = json.loads(text)
            features = list(data.get("features", FEATURES))
            if features != list(FEATURES[: len(features)]):
                raise ValueError(f"features must be the first of {list(FEATURES)}, got {features}")
            if data.get("activation", "tanh") != "tanh":
                raise ValueError("the only activation is tanh")
            layers = tuple(
                Layer(
                    tuple(_numbers(row, "weight") for row in _list(L["weight"], "weight")),
                    _numbers(L["bias"], "bias"),
                )
                for L in _list(data.get("layers", []), "layers")
            )
            theta = _numbers(data.get("theta", []), "theta")
            choices = tuple(data.get("choices", ()))
            for c in choices:
                if not isinstance(c, int) or isinstance(c, bool):
                    raise ValueError(f"a choice must be an integer, got {c!r}")
            if choices and theta:
                raise ValueError("choices need the layers of a network, not θ")
            p_min = data.get("p_min", min(choices) if choices else None)
            p_max = data.get("p_max", max(choices) if choices else None)
            if p_min is None or p_max is None:
                raise KeyError("p_min and p_max")
            if choices and (p_min, p_max) != (min(choices), max(choices)):
                raise ValueError("p_min and p_max of a choice head are its least and largest choice")
            policy = cls(
                str(data["name"]),
                theta,
                p_min,
                p_max,
                layers,
                choices,
                data.get("every", 1),
            )
        except ConfigError as error:
            raise ConfigError(f"{source}: {error}") from None
        except (ValueError, KeyError, TypeError, OverflowError, RecursionError, AttributeError) as error:
            raise ConfigError(f"{source}: not a window policy ({type(error).__name__}: {error})") from None
        inputs = len(policy.theta) if policy.theta else len(policy.layers[0].weight[0])
        if "features" in data and len(features) != inputs:
            raise ConfigError(
                f"{source}: not a window policy ({len(features)} features named, {inputs} inputs)"
            )
        return policy


@dataclass(frozen=True)
class Lookahead:
    """p_k by look-ahead, a planning window rather than a formula: every `every` samples, from
    the state (q_k, q̇_k), the closed loop is run on the scheme's own model with each candidate
    fixed window c ∈ {p_{k−1}} ∪ `choices` for `horizon` samples (0: to the end of the run),

        p_k = argmin_c Σ_{j=k}^{k+H−1} ‖τ_j(c) − γ g_j‖²_W T_s

    (the scheme's own measure: its W, and γ = 1 when it compensates gravity, else 0),

    a candidate that diverges costing inf; the current window is tried first, so that a tie
    keeps it. It costs what those rollouts cost (about len(choices) × the rest of the run at
    each decision), not a formula's few operations: to the end of the run, samples² × len(choices)
    / (2 every) in all, bounded by `mintorque.input_limits.MAX_LOOKAHEAD` (`check_run`; far lower
    in the NumPy loop, MAX_LOOKAHEAD_REFERENCE).
    """

    name: str = "lookahead"
    choices: tuple[int, ...] = (20, 50, 100, 150, 200)
    every: int = 50
    horizon: int = 0

    def __post_init__(self) -> None:
        ok = all(
            isinstance(c, int) and not isinstance(c, bool) and 1 <= c <= MAX_PREVIEW for c in self.choices
        )
        if not self.choices or not ok:
            raise ConfigError(
                f"preview policy {self.name!r}: the choices must be windows 1 … {MAX_PREVIEW:,}"
            )
        for label, value, low in (("every", self.every, 1), ("horizon", self.horizon, 0)):
            if not isinstance(value, int) or isinstance(value, bool) or not low <= value <= MAX_PREVIEW:
                raise ConfigError(
                    f"preview policy {self.name!r}: {label} must be an integer {low} … {MAX_PREVIEW:,}"
                )

    def check_run(
        self, duration: float, ts: float, hold: float, joints: int, reference: bool = False
    ) -> None:
        """Refuse a run (T_f = duration, T_s = ts, `hold` s at rest, an arm of `joints` joints) whose
        look-ahead would roll out more than `mintorque.input_limits.MAX_LOOKAHEAD` joint-samples
        (MAX_LOOKAHEAD_REFERENCE with `reference`: the NumPy loop); the error names control.hold
        when the hold is the longer part of the run, else control.preview."""
        samples = samples_of(duration, ts, hold)
        culprit = "control.hold" if hold > duration else "control.preview"
        check_lookahead(samples, joints, len(self.choices), self.every, self.horizon, culprit, reference)

    @property
    def p_min(self) -> int:
        return min(self.choices)

    @property
    def p_max(self) -> int:
        return max(self.choices)

    @property
    def constant(self) -> bool:
        return len(set(self.choices)) == 1

    @property
    def fixed_window(self) -> int:
        return self.choices[0]


#: the look-ahead window of `[control] preview = "lookahead"`: five candidates every 50 samples, to the
#: end of the run. Then its run costs no more than the best of its candidates held fixed: continuing
#: with the current window is a candidate at every decision, whose cost to the end is that run's.
LOOKAHEAD = Lookahead()

#: the adaptive rule, θ = (20, 150, 300, 40, 0) on [20, 200]: see `adaptive_rule` for the reasoning
ADAPTIVE = WindowPolicy("adaptive", (20.0, 150.0, 300.0, 40.0, 0.0), 20, 200)


def require_ideal_plant(what: str, bounded: bool, ideal: bool) -> None:
    """A window that changes from step to step is chosen on the model and the scheme's own step, so
    it runs on the ideal plant without torque bounds: ConfigError naming `what` otherwise."""
    if bounded or not ideal:
        raise ConfigError(f"control.preview: {what} runs on the ideal plant without torque bounds")


def adaptive_rule() -> WindowPolicy:
    """The adaptive window: p_k = clip(20 + 150 ‖q̇_k‖T̄ + 300 ΔM_k + 40 min(T_f − t_k, T̄)⁺/T̄, 20, 200).

    The preview approximates the next torque by freezing q̇ over T = p T_s (q_{k+} = q_k + q̇_k T,
    h_{k+} a finite difference over T): the longer the window, the more is approximated. A long
    window only pays when the arm is about to change a lot: fast joints (‖q̇‖ T̄, the joint travel
    over the longest window) or an inertia that changes over the window (ΔM_k, the previewed
    relative change of M), which is when the instantaneous scheme's myopia builds the self-motion
    that makes it diverge. When the joints are slow, M barely changes and the path is ending
    (min(T_f − t_k, T̄)⁺/T̄ → 0: past T_f there is nothing left to anticipate), the window shrinks.
    It never goes below the floor p_min = 20 (20 ms), so the scheme keeps a real preview and does
    not degenerate into the instantaneous one.
    """
    return ADAPTIVE


LEARNED_FILE = "learned.json"
RL_FILE = "rl.json"


def load_policy(path: str | Path) -> WindowPolicy:
    """A policy written by `mintorque train-preview`."""
    path = Path(path)
    return WindowPolicy.from_json(read_text(path, "a policy file"), str(path))


def is_policy_file(path: Path) -> bool:
    """Whether the file is a window policy (one that `train-preview` may replace)."""
    try:
        WindowPolicy.from_json(read_text(path, "a policy file"), str(path))
    except ConfigError:
        return False
    return True


def _shipped(file: str, name: str) -> WindowPolicy:
    text = resources.files("mintorque.schemes").joinpath(file).read_text()
    policy = WindowPolicy.from_json(text, f"mintorque/schemes/{file}")
    return WindowPolicy(
        name, policy.theta, policy.p_min, policy.p_max, policy.layers, policy.choices, policy.every
    )


def learned() -> WindowPolicy:
    """The linear policy trained by CMA-ES, shipped with the package."""
    return _shipped(LEARNED_FILE, "learned")


def rl() -> WindowPolicy:
    """The RL agent's policy network (PPO), shipped with the package as its weights."""
    return _shipped(RL_FILE, "rl")


NAMED = ("adaptive", "learned", "rl", "lookahead")


def named_policy(name: str | int) -> WindowPolicy | Lookahead:
    """The window of `[control] preview`: an integer p, "adaptive", "learned", "rl" or "lookahead"."""
    if isinstance(name, int) and not isinstance(name, bool):
        if name < 1:
            raise ConfigError(f"control.preview: must be an integer ≥ 1, got {name}")
        return WindowPolicy.fixed(name)
    if name == "adaptive":
        return ADAPTIVE
    if name == "learned":
        return learned()
    if name == "rl":
        return rl()
    if name == "lookahead":
        return LOOKAHEAD
    raise ConfigError(
        f'control.preview: an integer ≥ 1, "adaptive", "learned", "rl" or "lookahead", got {name!r}'
    )
