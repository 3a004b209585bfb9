"""The figures fit the page: readable panels for many joints, axes scaled to the data, 3-D motions
whose ticks stay clear of the legend, the page's figures linked at full size, and a sweep's map in
the tables' units."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.lines import Line2D
from PIL import Image

from mintorque import plots
from mintorque.experiment import build, parse_config
from mintorque.plots.figures import DPI, LIMIT_REACH, NOTE_ROOM, desired_label, joint_grid
from mintorque.report.html import write_index
from mintorque.robots.limits import joint_limits
from mintorque.runner import compiled_simulator
from mintorque.simulation import Run

#: the page's width at most (report.html: max-width), in CSS pixels
PAGE = 1300


@pytest.fixture(scope="module")
def panda() -> Run:
    """The Panda along a 5 cm line: seven joints, torques a few N·m against limits of 87 and 12."""
    config = {"robot": {"model": "panda"}, "task": {"path": "line", "length": 0.05}}
    return compiled_simulator(build(parse_config({**config, "control": {"method": "MBP"}})))


@pytest.fixture(scope="module")
def planar() -> Run:
    """The seed's 3R on the short path (torque limits ±54, ±24, ±6 N·m)."""
    return compiled_simulator(build(parse_config({"task": {"path": "short"}, "control": {"method": "MBP"}})))


def _visible(fig: Any) -> list[Any]:
    return [ax for ax in fig.axes if ax.get_visible()]


def _saved_width(fig: Any, tmp_path: Path) -> int:
    path = tmp_path / "figure.png"
    plots.save(fig, path)
    with Image.open(path) as image:
        return int(image.width)


@pytest.mark.parametrize(("n", "grid"), [(1, (1, 1)), (3, (1, 3)), (4, (1, 4)), (5, (2, 3)), (7, (2, 4))])
def test_joints_go_on_rows_of_at_most_four(n: int, grid: tuple[int, int]) -> None:
    assert joint_grid(n) == grid
    rows, cols = joint_grid(n)
    assert cols <= 4 and rows * cols >= n > (rows - 1) * cols


def test_seven_joints_keep_readable_ticks_on_the_page(panda: Run, tmp_path: Path) -> None:
    """The 7-joint figure is two rows of joints: shown on the page (at most 1300 px wide) its tick
    labels are at least 10 px high, at least 8 pt in the PNG."""
    fig = plots.joints([panda], "Panda")
    axes = _visible(fig)
    assert len(axes) == 3 * 7
    columns = {round(ax.get_position().x0, 3) for ax in axes}
    assert len(columns) == 4
    fig.canvas.draw()
    sizes = [label.get_fontsize() for ax in axes for label in ax.get_xticklabels() + ax.get_yticklabels()]
    assert min(sizes) >= 8
    width = _saved_width(fig, tmp_path)
    assert width <= 1.25 * PAGE
    on_page = min(sizes) * DPI / 72 * min(1.0, PAGE / width)
    assert on_page >= 10
    # every block's torque panels say the time under them
    assert sum(ax.get_xlabel() == "time t [s]" for ax in axes) == 7


def _torque_panels(fig: Any) -> list[Any]:
    return [ax for ax in _visible(fig) if ax.get_ylabel().startswith("τ")]


def _hlines(ax: Any) -> list[float]:
    """The y of the horizontal lines (axhline: x from 0 to 1 in axes coordinates) of a panel."""
    return [float(line.get_ydata()[0]) for line in ax.get_lines() if list(line.get_xdata()) == [0, 1]]


def _notes(ax: Any) -> list[str]:
    return [t.get_text() for t in ax.texts]


def test_a_light_arm_keeps_its_torques_scaled_to_the_data(panda: Run) -> None:
    """The Panda's torques are a few N·m of its 87: each panel fits its data, the limit is written
    in it as off the scale, and no dotted line drags the axis out to ±87."""
    fig = plots.joints([panda], "Panda")
    limits = joint_limits(panda.robot).torque
    for i, ax in enumerate(_torque_panels(fig)):
        data = panda.tau[:, i]
        span = float(data.max() - data.min())
        low, high = ax.get_ylim()
        # matplotlib's margins and the room for the note, nothing more
        assert high - low <= 1.1 * (1 + NOTE_ROOM) * span + 1e-9
        assert (high - data.max()) / (high - low) >= 0.15  # the note, at the top, hides no data
        assert _hlines(ax) == []
        assert _notes(ax) == [f"limit ±{limits[i]:g} N·m (off the scale)"]
    plt.close(fig)


@pytest.mark.parametrize("share", [0.8, 0.01])
def test_limits_are_drawn_when_within_reach(share: float, planar: Run) -> None:
    """Torques scaled to `share` of each limit: at 80 % the limits are dotted and in the panel, at
    1 % they are only written, and the panel is the data's."""
    limits = joint_limits(planar.robot).torque
    peaks = np.abs(planar.tau).max(axis=0)
    run = dataclasses.replace(planar, tau=planar.tau * (share * limits / peaks))
    fig = plots.joints([run], "scaled")
    for i, ax in enumerate(_torque_panels(fig)):
        data = run.tau[:, i]
        reach = max(data.max(), limits[i]) - min(data.min(), -limits[i]) <= LIMIT_REACH * np.ptp(data)
        low, high = ax.get_ylim()
        if reach:
            assert sorted(_hlines(ax)) == [-limits[i], limits[i]] and low <= -limits[i] < limits[i] <= high
            assert _notes(ax) == [f"limit ±{limits[i]:g} N·m"]
        else:
            assert _hlines(ax) == [] and high - low <= 1.1 * (1 + NOTE_ROOM) * np.ptp(data) + 1e-12
            assert _notes(ax)[0].endswith("(off the scale)")
        assert reach == (share == 0.8)
    plt.close(fig)


def _overlap(a: Any, b: Any) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_a_3d_motion_has_few_ticks_and_its_legend_below(panda: Run) -> None:
    fig = plots.motion([panda], "Panda")
    (ax,) = fig.axes
    assert ax.name == "3d" and ax.get_legend() is None and len(fig.legends) == 1
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    legend = fig.legends[0].get_window_extent(renderer)
    labels = [t for a in (ax.xaxis, ax.yaxis, ax.zaxis) for t in a.get_ticklabels() if t.get_text()]
    for axis, (low, high) in zip(
        (ax.xaxis, ax.yaxis, ax.zaxis), (ax.get_xlim(), ax.get_ylim(), ax.get_zlim()), strict=True
    ):
        ticks = [v for v in axis.get_majorticklocs() if low <= v <= high]
        assert 2 <= len(ticks) <= 5
    assert labels and not any(_overlap(legend, t.get_window_extent(renderer)) for t in labels)
    assert legend.y1 <= ax.get_window_extent(renderer).y0 + 1  # under the panel
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "desired line" in texts
    plt.close(fig)


def test_the_desired_path_is_named_by_its_kind(panda: Run) -> None:
    examples = Path(__file__).parent.parent / "examples"
    from mintorque.experiment import read_toml

    def task(name: str) -> Any:
        file = examples / name
        return build(parse_config(read_toml(file)), file.stem, file.parent).task

    assert desired_label(panda.task) == "desired line"
    assert desired_label(task("panda_circle.toml")) == "desired circle"  # once around
    assert desired_label(task("seed_circle.toml")) == "desired arc"  # half of it
    assert desired_label(task("seed_waypoints.toml")) == "desired path"
    circled = dataclasses.replace(panda, task=task("panda_circle.toml"))
    fig = plots.motion([circled], "Panda")
    assert "desired circle" in [t.get_text() for t in fig.legends[0].get_texts()]
    plt.close(fig)


def test_every_png_on_the_page_links_to_its_full_size(tmp_path: Path) -> None:
    page = tmp_path / "index.html"
    figures = [("joints.png", "the joints"), ("long/norms.png", "norms"), ("long/motion.gif", "the motion")]
    write_index(page, "t", "i", [], [("Figures", figures)])
    text = page.read_text()
    assert text.count("<img") == 3
    for src in ("joints.png", "long/norms.png"):
        assert re.search(rf"<a href='{src}'[^>]*><img src='{src}'[^>]*></a>", text)
    assert text.count("long/motion.gif") == 1  # the animation plays at its own size, not linked


@pytest.mark.slow  # a second or more: a small sweep run here
def test_a_sweep_map_shows_the_tracking_error_in_mm(tmp_path: Path) -> None:
    """The tables give the tracking error in mm; so do the colour bar and the values it colours."""
    from mintorque.sweeps import evaluate_chunk, load_sweep, read_results
    from mintorque.sweeps.plot import plot_sweep
    from mintorque.sweeps.store import init_folder, write_chunk

    (tmp_path / "sweep.toml").write_text(
        '[task]\npath = "short"\n[control]\nmethod = "MBP"\n[grid]\n'
        "robot.q0_deg.2 = { start = 100.0, stop = 140.0, num = 2 }\n"
        "robot.q0_deg.3 = { start = -140.0, stop = -100.0, num = 2 }\n"
    )
    sweep = load_sweep(tmp_path / "sweep.toml")
    out = tmp_path / "data"
    init_folder(out, sweep)
    for index in range(sweep.chunks):
        write_chunk(out, evaluate_chunk(sweep, index))
    metric = "peak_tracking_error"
    stored = read_results(out, ["robot.q0_deg.2", "robot.q0_deg.3", metric]).to_pydict()
    fig = plot_sweep(out, "robot.q0_deg.2", metric, y="robot.q0_deg.3")
    bar = fig.axes[-1]
    assert bar.get_ylabel() == "track err [mm]"
    shown = np.sort(np.ravel(fig.axes[0].collections[0].get_array()))
    assert np.allclose(shown, np.sort(1e3 * np.asarray(stored[metric])))
    plt.close(fig)
    line = plot_sweep(out, "robot.q0_deg.2", metric, where={"robot.q0_deg.3": "-140"})
    assert line.axes[0].get_ylabel() == "track err [mm]"
    plotted = next(a for a in line.axes[0].get_lines() if isinstance(a, Line2D)).get_ydata()
    kept = [v for v, y in zip(stored[metric], stored["robot.q0_deg.3"], strict=True) if y == -140.0]
    assert np.allclose(np.sort(plotted), np.sort(1e3 * np.asarray(kept)))
    plt.close(line)
