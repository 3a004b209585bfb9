"""The arm's motion as an animated GIF: one panel per run, side by side, each with the arm, the
desired path and the path its end effector has traced so far.

A GIF plays in any browser from a plain file, with no server and no codec. It is kept small:
some 60–80 frames, each panel 640 pixels wide (large enough to see the arm, a few hundred kB a
run), each frame a whole number of centiseconds (what a GIF can say), so that a run of a few
seconds plays in its real duration.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter
from PIL import Image

from mintorque.plots.figures import (
    damping_suffix,
    desired_label,
    frame_axes,
    motion_axes,
    motion_box,
    nothing_to_draw,
)
from mintorque.plots.style import color
from mintorque.simulation.run import Run

#: the most frames of one animation
FRAMES = 80
#: the size of one panel [in] and the resolution [dots per inch]: 640 pixels wide
PANEL = (5.0, 4.5)
DPI = 128
#: the shortest and longest time a frame is shown [s]: browsers slow down shorter delays than
#: 20 ms, and at 5 frames per second a long run plays faster than in real time
SHORTEST, LONGEST = 0.02, 0.2


class _GifWriter(PillowWriter):
    """PillowWriter that takes each frame from the canvas FuncAnimation has just drawn (Agg
    draws at once) instead of drawing the figure a second time, gives each frame a delay of
    whole milliseconds (PillowWriter truncates 1000 / fps) and says in the GIF's comment that
    mintorque wrote it."""

    def __init__(self, delay: float) -> None:
        super().__init__(fps=max(1, round(1 / delay)))
        self.delay = delay

    def grab_frame(self, **savefig_kwargs: Any) -> None:
        canvas: Any = self.fig.canvas  # Agg's (plots.style), which has the buffer
        width, height = canvas.get_width_height()
        image = Image.frombuffer("RGBA", (width, height), canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
        self._frames.append(image.convert("RGB"))  # type: ignore[attr-defined]  # PillowWriter's frames

    def finish(self) -> None:
        """Write the GIF, unless the save was cut short: matplotlib calls this on the way out of
        `saving` whatever happened, and a Ctrl-C before the first frame left none to write."""
        from mintorque.files import PNG_SOFTWARE

        if sys.exc_info()[0] is not None or not self._frames:  # type: ignore[attr-defined]
            return  # the interruption (or error) goes on; the half-made file is not written
        frames = _one_palette(self._frames)  # type: ignore[attr-defined]
        frames[0].save(
            self.outfile,
            save_all=True,
            append_images=frames[1:],
            duration=round(1000 * self.delay),
            loop=0,
            comment=PNG_SOFTWARE,
        )


def _one_palette(frames: Sequence[Image.Image]) -> list[Image.Image]:
    """The frames in the 256 colours of the first and the last one (the last has the whole
    traced path): one palette for the GIF instead of one per frame, a quarter of the time to
    write and half the size; the few colours of a plot are all among them."""
    first, last = frames[0], frames[-1]
    both = Image.new("RGB", (first.width, first.height + last.height))
    both.paste(first, (0, 0))
    both.paste(last, (0, first.height))
    palette = both.quantize(256, method=Image.Quantize.FASTOCTREE)
    return [frame.quantize(palette=palette, dither=Image.Dither.NONE) for frame in frames]


def frame_times(
    runs: Sequence[Run], frames: int = FRAMES, fps: float | None = None
) -> tuple[np.ndarray, float]:
    """The times shown, and how long each frame is shown [s].

    Without `fps`, the frames are spaced by the shortest whole number of centiseconds (at least
    `SHORTEST`) that keeps them to `frames`, and played at that spacing: the run plays in its
    real duration; a run too long for that (`frames` × `LONGEST`) gets `frames` times spread over
    it, played at `LONGEST`. With `fps`, `frames` times spread over the run play at `fps`.
    Never more frames than the longest run has samples; the last frame is the last sample.
    """
    drawn = [r for r in runs if r.samples]
    if not drawn:
        return np.zeros(1), 1.0
    start = min(float(r.t[0]) for r in drawn)
    end = max(float(r.t[-1]) for r in drawn)
    samples = max(r.samples for r in drawn)
    if fps is not None:
        count = max(1, min(frames, samples))
        return np.linspace(start, end, count), 1 / fps
    step = math.ceil(100 * (end - start) / max(1, frames - 1) - 1e-9) / 100
    if step > LONGEST:  # a long run: the frames spread over it, played faster than it ran
        return np.linspace(start, end, min(frames, samples)), LONGEST
    step = max(step, SHORTEST)
    count = max(1, min(frames, samples, math.floor((end - start) / step + 1e-9) + 1))
    times = start + step * np.arange(count)
    times[-1] = end
    return times, step


def _sample(run: Run, time: float) -> int:
    """The last sample of the run at or before `time` (its last one after it ended)."""
    return int(np.clip(np.searchsorted(run.t, time + 1e-12, side="right") - 1, 0, run.samples - 1))


def animate(
    runs: Sequence[Run],
    title: str,
    path: Path,
    frames: int = FRAMES,
    fps: float | None = None,
    dpi: int = DPI,
) -> None:
    """Write the motion of `runs` as an animated GIF at `path`, one panel per run side by side.

    Each panel shows the arm at the frame's time (links as a line through the joints, the joints
    as dots; 3-D arms in a 3-D view with a fixed camera), the desired path dashed and the
    end-effector path traced so far, in one box for all panels. The frames are `frame_times`.
    A run that diverged stops where its samples stop; one with none says so.
    """
    runs = list(runs)
    spatial = runs[0].robot.position_rows == 3
    times, delay = frame_times(runs, frames, fps)
    shown = [[_sample(r, t) for t in times] if r.samples else [] for r in runs]
    lo, hi = motion_box(runs, shown)
    width, height = PANEL
    if not spatial:  # as tall as the box needs at equal scales, with room for the titles
        dx, dy = hi - lo
        height = min(PANEL[1], max(2.5, 1.5 + (width - 0.8) * dy / dx))
    fig = plt.figure(figsize=(width * len(runs), height), dpi=dpi, constrained_layout=True)
    try:
        axes = motion_axes(fig, runs, 1, len(runs))
        update = [
            _panel(ax, run, ks, times, lo, hi, f"({letter}) {run.origin.label}")
            for ax, run, ks, letter in zip(axes, runs, shown, "abcdefghijkl", strict=False)
        ]
        labelled = [ax for ax in axes if ax.get_legend_handles_labels()[0]]
        if labelled:  # below the panels, where it hides nothing
            handles, labels = labelled[0].get_legend_handles_labels()
            fig.legend(handles, labels, loc="outside lower center", ncol=3, fontsize=8, frameon=False)
        fig.suptitle(f"{title}: motion{damping_suffix(runs)}", fontsize=11)

        def frame(i: int) -> list[Any]:
            return [artist for draw in update for artist in draw(i)]

        frame(0)
        fig.canvas.draw()
        fig.set_layout_engine("none")  # the layout of the first frame for all: no jitter, faster
        animation = FuncAnimation(fig, frame, frames=len(times), blit=False, repeat=False)
        animation.save(str(path), writer=_GifWriter(delay), dpi=dpi)
    finally:
        plt.close(fig)


def _arm(run: Run, q: np.ndarray) -> np.ndarray:
    """The points the arm is drawn through: the base (the origin) when the first joint is not
    there (a URDF arm's first joint sits on a pedestal), every joint, the end effector."""
    points = run.robot.joint_positions(q)
    if np.any(points[0] != 0):
        points = np.vstack((np.zeros((1, points.shape[1])), points))
    return points


def _panel(
    ax: Any, run: Run, shown: list[int], times: np.ndarray, lo: np.ndarray, hi: np.ndarray, title: str
) -> Any:
    """Draw the still parts of one run's panel; return the function that draws frame i."""
    if not run.samples:
        ax.set_title(f"{title} (diverged)", fontsize=9)
        nothing_to_draw(ax, fontsize=8)
        return lambda i: []
    dims = 3 if run.robot.position_rows == 3 else 2

    def line(points: np.ndarray, *args: object, **kwargs: object) -> Any:
        (drawn,) = ax.plot(*(points[:, j] for j in range(dims)), *args, **kwargs)
        return drawn

    def put(artist: Any, points: np.ndarray) -> None:
        if dims == 3:
            artist.set_data_3d(points[:, 0], points[:, 1], points[:, 2])
        else:
            artist.set_data(points[:, 0], points[:, 1])

    c = color(run.origin.method)
    traced = line(run.x[:1], color="gold", lw=2.4, label="traced path")
    line(run.x_d, "k--", lw=1.0, label=desired_label(run.task))
    arm = line(_arm(run, run.q[0]), "o-", color=c, lw=2.2, ms=4, label="arm")
    line(np.zeros((1, dims)), "ks", ms=6)
    frame_axes(ax, lo, hi, zoom=0.8)  # the legend below: the labels kept off it
    if dims == 3:
        ax.view_init(elev=20, azim=-35)  # a fixed camera
        ax.tick_params(labelsize=7)
        clock = ax.text2D(0.02, 0.98, "", transform=ax.transAxes, va="top", fontsize=9)
    else:
        clock = ax.text(0.02, 0.98, "", transform=ax.transAxes, va="top", fontsize=9)
    ax.set_title(f"{title}{' (diverged)' if run.diverged else ''}", fontsize=9)
    arms = [_arm(run, run.q[k]) for k in shown]
    end = float(run.t[-1])

    def draw(i: int) -> list[Any]:
        k = shown[i]
        put(arm, arms[i])
        put(traced, run.x[: k + 1])
        after = run.diverged and times[i] > end + 1e-12
        clock.set_text(f"t = {run.t[k]:.2f} s" + (" (diverged: stopped)" if after else ""))
        return [arm, traced, clock]

    return draw
