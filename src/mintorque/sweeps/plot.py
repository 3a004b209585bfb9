"""A metric over the swept keys: a heat map over two keys, a line over one, a panel per value of the rest.

Panels: one per combination of the values of the other grid keys (e.g. control.method: MTN and
MBP side by side), all on one colour scale. Keys sampled at random are not panelled: over random
keys the points are drawn as they fell (a scatter), and the rows that share a cell of a grid (or an
x of a line) give their median. Failed rollouts (not run: a singular start, a line out of reach)
are grey cells, diverged ones black. The colour scale spans the 0.5th to the 99.5th percentile
of the rollouts that ran (the few beyond take the end colours, arrows on the colour bar). A metric
is shown in the unit of the tables (the tracking error in mm, `mintorque.report.table.DISPLAY_UNITS`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap, LogNorm, Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from mintorque.metrics import metric_label
from mintorque.plots.style import color
from mintorque.report.table import shown, shown_unit
from mintorque.sweeps.chunks import metric_columns
from mintorque.sweeps.store import SweepError, read_document, read_results

#: most panels in one figure; fix other keys with --where to see more
MAX_PANELS = 12
FAILED_COLOR, DIVERGED_COLOR = "#c8c8c8", "#000000"
#: percentiles the colour scale spans: a few extreme rollouts do not wash out the map
CLIP = (0.5, 99.5)
BASE_MARK: dict[str, Any] = {"marker": "*", "ms": 13, "mfc": "white", "mec": "black", "mew": 0.8}

KEY_LABELS = {
    "robot.q0_deg": "q{i}(0) [deg]",
    "robot.mass": "m{i} [kg]",
    "robot.length": "l{i} [m]",
    "task.direction": "u{i}",
    "task.length": "line length [m]",
    "task.accel": "peak acceleration [m/s²]",
    "control.method": "scheme",
    "control.preview": "preview p [samples]",
    "control.damping": "damping d",
    "control.kp": "K_P",
    "control.kd": "K_D",
    "control.ts": "Ts [s]",
    "control.hold": "hold [s]",
}


def key_label(key: str) -> str:
    """The key as written in the sweep file, and what it is."""
    field, _, index = key.rpartition(".") if key.count(".") == 2 else (key, "", "")
    label = KEY_LABELS.get(field)
    if label is None:
        return key
    return f"{key}: {label.format(i=index) if index else label.replace('{i}', '')}"


def _parse_where(where: dict[str, str], kinds: dict[str, str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, text in where.items():
        kind = kinds.get(key)
        if kind is None:
            raise SweepError(f"--where {key}: not a swept key (swept: {', '.join(kinds)})")
        try:
            if kind == "float":
                out[key] = float(text)
            elif kind == "int":
                out[key] = int(text)
            elif kind == "bool":
                out[key] = {"true": True, "false": False}[text.lower()]
            elif kind == "str":
                out[key] = text
            else:
                raise SweepError(
                    f"--where {key}: a list-valued key cannot be fixed here; sweep its components"
                )
        except (ValueError, KeyError):
            raise SweepError(f"--where {key}={text}: not a {kind}") from None
    return out


def _base_value(base: dict[str, Any], key: str) -> float | None:
    """The base experiment's value of a numeric key (or component), if the sweep file gave it."""
    section, field, *component = key.split(".")
    value = base.get(section, {}).get(field)
    if component and isinstance(value, list):
        value = value[int(component[0]) - 1]
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else None


def _edges(values: np.ndarray) -> np.ndarray:
    """Cell edges around sorted centres: midpoints, and half a step beyond the ends."""
    if len(values) == 1:
        return np.array([values[0] - 0.5, values[0] + 0.5])
    mid = 0.5 * (values[1:] + values[:-1])
    return np.concatenate([[2 * values[0] - mid[0]], mid, [2 * values[-1] - mid[-1]]])


def _positions(column: list[Any]) -> tuple[np.ndarray, list[Any] | None]:
    """Numeric positions of a key's values, and the category labels when they are not numbers."""
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in column):
        return np.asarray(column, dtype=float), None
    labels = list(dict.fromkeys(column))
    return np.asarray([labels.index(v) for v in column], dtype=float), labels


def plot_sweep(
    out: Path,
    x: str,
    metric: str,
    y: str | None = None,
    log: bool = False,
    where: dict[str, str] | None = None,
) -> Figure:
    """The figure of `metric` over swept key `x` (and `y`) of the sweep whose results are in `out`."""
    doc = read_document(out)
    spec = doc["sweep"]
    grid, kinds = _swept_keys(spec, x, y)
    metrics = metric_columns(int(doc["joints"]))
    if metric not in metrics:
        raise SweepError(f"--metric {metric}: unknown (known: {', '.join(metrics)})")
    fixed = _parse_where(where or {}, kinds)
    panel_keys = [k for k in grid if k not in (x, y) and k not in fixed]
    rows, panels = _panels(out, [metric, x, *([y] if y else [])], panel_keys, fixed)

    value = np.array([np.nan if v is None else shown(metric, float(v)) for v in rows[metric]])
    label = metric_label(metric, shown_unit(metric))
    status = np.asarray(rows["status"])
    norm, extend = _colour_scale(value[np.isfinite(value) & (status == "ok")], log, metric)

    columns_n = min(len(panels), 3 if y else 1)
    rows_n = -(-len(panels) // columns_n)
    size = (5.4 * columns_n + 1.2, 4.6 * rows_n + 0.6) if y else (8.0, 3.8 * rows_n + 0.8)
    fig, axes = plt.subplots(rows_n, columns_n, figsize=size, squeeze=False, constrained_layout=True)
    xs, x_labels = _positions(rows[x])
    ys, y_labels = _positions(rows[y]) if y else (None, None)
    mappable = None
    for n, panel in enumerate(panels):
        ax = axes.flat[n]
        members = np.array(
            [i for i in range(len(rows["run"])) if tuple(rows[k][i] for k in panel_keys) == panel]
        )
        title = ", ".join(f"{k} = {v}" for k, v in zip(panel_keys, panel, strict=True))
        failed = int(np.sum(status[members] == "failed"))
        diverged = int(np.sum(status[members] == "diverged"))
        counts = [f"{c} {what}" for c, what in ((failed, "failed"), (diverged, "diverged")) if c]
        ax.set_title(title + (f" ({', '.join(counts)})" if counts else ""), fontsize=10)
        if y is None:
            _line(ax, xs[members], value[members], status[members], x in grid, panel, panel_keys)
            if log:
                ax.set_yscale("log")
            ax.set_ylabel(label)
        elif x in grid and y in grid:
            assert ys is not None
            mappable = _heat(ax, xs[members], ys[members], value[members], status[members], norm)
        else:
            assert ys is not None
            mappable = _scatter(ax, xs[members], ys[members], value[members], status[members], norm)
        ax.set_xlabel(key_label(x))
        if y is not None:
            ax.set_ylabel(key_label(y))
        if x_labels is not None:
            ax.set_xticks(range(len(x_labels)), [str(v) for v in x_labels])
        if y_labels is not None:
            ax.set_yticks(range(len(y_labels)), [str(v) for v in y_labels])
    for ax in axes.flat[len(panels) :]:
        ax.set_visible(False)
    if mappable is not None:
        assert y is not None
        fig.colorbar(mappable, ax=axes[:, -1].tolist(), label=label, shrink=0.9, extend=extend)
        base = (_base_value(spec["base"], x), _base_value(spec["base"], y))
        numeric = x_labels is None and y_labels is None
        _map_legend(fig, axes.flat[: len(panels)], base if numeric else (None, None))
    over = f"{x} and {y}" if y else x
    fig.suptitle(f"{doc.get('name', 'sweep')}: {label} over {over}")
    return fig


def _swept_keys(spec: dict[str, Any], x: str, y: str | None) -> tuple[dict[str, str], dict[str, str]]:
    """The grid's keys and all swept keys with their kinds, once --x and --y are checked against them."""
    grid = {a["key"]: a["kind"] for a in spec["grid"]}
    random = {a["key"]: a["kind"] for a in (spec["random"] or {}).get("keys", [])}
    kinds = grid | random
    for option, key in (("--x", x), ("--y", y)):
        if key is None:
            continue
        if key not in kinds:
            raise SweepError(f"{option} {key}: not a swept key (swept: {', '.join(kinds)})")
        if kinds[key] in ("floats", "strs"):
            raise SweepError(
                f"{option} {key}: a list-valued key; sweep its components (e.g. {key}.1) to plot them"
            )
    if y == x:
        raise SweepError("--x and --y: need two different keys")
    return grid, kinds


def _panels(
    out: Path, plotted: list[str], panel_keys: list[str], fixed: dict[str, Any]
) -> tuple[dict[str, list[Any]], list[tuple[Any, ...]]]:
    """The rows (those with the --where values) of the plotted columns, and the panels: one per
    combination of the other grid keys' values, at most MAX_PANELS."""
    columns = list(dict.fromkeys(["run", "status", *plotted, *panel_keys, *fixed]))
    rows = read_results(out, columns).to_pydict()
    keep = [i for i in range(len(rows["run"])) if all(rows[k][i] == v for k, v in fixed.items())]
    if not keep:
        raise SweepError(f"{out}: no rows with {', '.join(f'{k} = {v}' for k, v in fixed.items())}")
    rows = {k: [v[i] for i in keep] for k, v in rows.items()}
    panels = list(dict.fromkeys(tuple(rows[k][i] for k in panel_keys) for i in range(len(keep))))
    if len(panels) > MAX_PANELS:
        raise SweepError(
            f"{len(panels)} panels (one per value of {', '.join(panel_keys)}); "
            "fix some keys with --where KEY=VALUE"
        )
    return rows, panels


def _map_legend(fig: Figure, axes: Any, base: tuple[Any, Any]) -> None:
    """The legend of a map (failed, diverged) and, when both its values are known, the base
    experiment's mark on every panel."""
    legend: list[Any] = [
        Patch(color=FAILED_COLOR, label="failed (not run)"),
        Patch(color=DIVERGED_COLOR, label="diverged"),
    ]
    bx, by = base
    if bx is not None and by is not None:
        for ax in axes:
            ax.plot(bx, by, **BASE_MARK)
        legend.append(Line2D([], [], ls="", **BASE_MARK, label="the base experiment"))
    fig.legend(handles=legend, loc="outside lower center", ncol=len(legend), fontsize=8, frameon=False)


def _colour_scale(values: np.ndarray, log: bool, metric: str) -> tuple[Normalize, str]:
    """The colour scale over the CLIP percentiles of the rollouts that ran, and which ends it clips."""
    if log:
        values = values[values > 0]
        if not len(values):
            raise SweepError(f"--log: {metric} has no positive values")
    if not len(values):
        return Normalize(0, 1), "neither"
    low, high = np.percentile(values, CLIP)
    if high <= low:
        low, high = values.min(), values.max()
    clipped = (values.min() < low, values.max() > high)
    extend = {(True, True): "both", (True, False): "min", (False, True): "max"}.get(clipped, "neither")
    return (LogNorm(low, high) if log else Normalize(low, high)), extend


def _cells(xs: np.ndarray, ys: np.ndarray, v: np.ndarray, status: np.ndarray) -> tuple[np.ndarray, ...]:
    """Grid centres, and per cell the median metric (NaN if none ran) and what failed or diverged."""
    cx, cy = np.unique(xs), np.unique(ys)
    cell = np.searchsorted(cy, ys) * len(cx) + np.searchsorted(cx, xs)
    median = np.full(len(cy) * len(cx), np.nan)
    failed = np.zeros(len(median), dtype=bool)
    diverged = np.zeros_like(failed)
    failed[cell] = True
    ran = status != "failed"
    order = np.argsort(cell[ran], kind="stable")
    cells, values, gone = cell[ran][order], v[ran][order], (status[ran] == "diverged")[order]
    if len(cells):
        present, starts = np.unique(cells, return_index=True)
        median[present] = [np.median(group) for group in np.split(values, starts[1:])]
        diverged[present] = np.logical_and.reduceat(gone, starts)
        failed[present] = False
    shape = (len(cy), len(cx))
    return cx, cy, median.reshape(shape), failed.reshape(shape), diverged.reshape(shape)


def _heat(ax: Any, xs: np.ndarray, ys: np.ndarray, v: np.ndarray, status: np.ndarray, norm: Normalize) -> Any:
    cx, cy, median, failed, diverged = _cells(xs, ys, v, status)
    ex, ey = _edges(cx), _edges(cy)
    mappable = ax.pcolormesh(
        ex, ey, np.ma.masked_invalid(np.where(diverged, np.nan, median)), norm=norm, cmap="viridis"
    )
    marks = np.ma.masked_equal(np.where(failed, 1, np.where(diverged, 2, 0)), 0)
    ax.pcolormesh(ex, ey, marks, cmap=ListedColormap([FAILED_COLOR, DIVERGED_COLOR]), vmin=1, vmax=2)
    ax.set_xlim(ex[0], ex[-1])
    ax.set_ylim(ey[0], ey[-1])
    return mappable


def _scatter(
    ax: Any, xs: np.ndarray, ys: np.ndarray, v: np.ndarray, status: np.ndarray, norm: Normalize
) -> Any:
    ran = status == "ok"
    mappable = ax.scatter(xs[ran], ys[ran], c=v[ran], norm=norm, cmap="viridis", s=12)
    for what, colour in (("failed", FAILED_COLOR), ("diverged", DIVERGED_COLOR)):
        mask = status == what
        ax.scatter(xs[mask], ys[mask], color=colour, marker="x", s=12)
    return mappable


def _line(
    ax: Any,
    xs: np.ndarray,
    v: np.ndarray,
    status: np.ndarray,
    on_grid: bool,
    panel: tuple[Any, ...],
    panel_keys: list[str],
) -> None:
    method = dict(zip(panel_keys, panel, strict=True)).get("control.method")
    colour = color(method) if isinstance(method, str) else "#1f77b4"
    ran = status != "failed"
    if on_grid:
        centres = np.unique(xs)
        median = np.array(
            [np.median(v[ran & (xs == c)]) if (ran & (xs == c)).any() else np.nan for c in centres]
        )
        ax.plot(centres, median, "-o", color=colour, ms=3, lw=1.4)
        if len(xs) > len(centres):  # several rows per x (random keys): show them too
            ax.scatter(xs[ran], v[ran], color=colour, s=6, alpha=0.3)
    else:
        ax.scatter(xs[ran], v[ran], color=colour, s=8)
    bad = status == "diverged"
    ax.scatter(xs[bad], v[bad], color=DIVERGED_COLOR, marker="x", s=14)
    ax.grid(alpha=0.3)


def save_figure(fig: Figure, path: Path) -> None:
    """Write the figure as PNG, never over a file mintorque did not write (`mintorque.files`)."""
    from mintorque.files import is_own_png, write_file
    from mintorque.plots import save

    write_file(path, lambda tmp: save(fig, tmp), is_own_png)
