"""A report's figures drawn on every core (`mintorque.plots.render`): the same files as drawn one
by one, every job done even when a forked copy fails, and no fork where it is not safe."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import pytest

from mintorque.plots import render

#: a script run in a process of its own: one thread, so that `render` forks (pytest's workers run
#: threads of their own, where it draws one figure at a time)
SCRIPT = textwrap.dedent(
    """
    import os, sys
    from pathlib import Path
    from matplotlib.figure import Figure
    from mintorque.plots import render

    out = Path(sys.argv[1])
    parent = os.getpid()

    def draw(k):
        fig = Figure(figsize=(3, 2))
        ax = fig.subplots()
        ax.plot(range(10), [v * k for v in range(10)])
        ax.set_title(f"figure {k}")
        return fig

    def only_here(path):
        def job():
            if os.getpid() != parent:
                raise RuntimeError("a forked copy fails")
            render.figure_job(path, draw, 99)()
        return job

    def always_fails():
        raise ValueError("this figure cannot be drawn")

    assert render.workers(6) == min(6, len(os.sched_getaffinity(0))), render.workers(6)
    (out / "serial").mkdir()
    (out / "parallel").mkdir()
    for k in range(6):
        render.figure_job(out / "serial" / f"{k}.png", draw, k)()
    jobs = [render.figure_job(out / "parallel" / f"{k}.png", draw, k) for k in range(6)]
    render.render(jobs + [only_here(out / "parallel" / "here.png")])
    mode = sys.argv[2]
    if mode == "fail":
        render.render([always_fails] + jobs)
    """
)


def _run(tmp_path: Path, mode: str) -> subprocess.CompletedProcess[str]:
    script = tmp_path / "script.py"
    script.write_text(SCRIPT)
    return subprocess.run(
        [sys.executable, str(script), str(tmp_path), mode], capture_output=True, text=True, timeout=120
    )


@pytest.mark.skipif(sys.platform != "linux", reason="figures are drawn in forked copies on Linux only")
def test_figures_drawn_on_every_core_are_the_ones_drawn_in_turn(tmp_path: Path) -> None:
    done = _run(tmp_path, "ok")
    assert done.returncode == 0, done.stderr
    for k in range(6):
        serial, parallel = tmp_path / "serial" / f"{k}.png", tmp_path / "parallel" / f"{k}.png"
        assert parallel.read_bytes() == serial.read_bytes()
    # a job its forked copy did not finish is done again by the process itself
    assert (tmp_path / "parallel" / "here.png").stat().st_size > 0


@pytest.mark.skipif(sys.platform != "linux", reason="figures are drawn in forked copies on Linux only")
def test_a_figure_that_fails_raises_its_own_error(tmp_path: Path) -> None:
    done = _run(tmp_path, "fail")
    assert done.returncode == 1
    assert "ValueError: this figure cannot be drawn" in done.stderr
    assert "a forked copy fails" not in done.stderr  # the copies' errors are not printed


def test_no_copies_while_another_thread_runs() -> None:
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait)
    thread.start()
    try:
        assert render.workers(8) == 1
    finally:
        stop.set()
        thread.join()
    assert render.workers(1) == 1


def test_figures_drawn_in_turn_in_a_threaded_process(tmp_path: Path) -> None:
    from matplotlib.figure import Figure

    order: list[int] = []

    def job(k: int) -> render.Job:
        def draw() -> None:
            order.append(k)
            Figure().savefig(tmp_path / f"{k}.png")

        return draw

    stop = threading.Event()
    thread = threading.Thread(target=stop.wait)
    thread.start()
    try:
        render.render([job(k) for k in range(3)])
    finally:
        stop.set()
        thread.join()
    assert order == [0, 1, 2]
    assert all((tmp_path / f"{k}.png").exists() for k in range(3))
