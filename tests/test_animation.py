"""The motion as an animated GIF: on the run's page and the seed's, small, and never in the way."""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from mintorque import plots
from mintorque.cli import run as cli
from mintorque.experiment import build, parse_config
from mintorque.plots.animation import frame_times
from mintorque.report.pages import write_seed_report
from mintorque.runner import compiled_simulator, run_experiments, seed_experiments
from mintorque.simulation import Run

EXAMPLE = Path(__file__).parent.parent / "examples" / "seed_long_mbp.toml"
PANDA = '[robot]\nmodel = "panda"\n[task]\npath = "line"\nlength = 0.05\n[control]\nmethod = "MBP"\n'


def short_example(folder: Path) -> Path:
    """The shipped example of the long path, on the short one."""
    text = EXAMPLE.read_text().replace('path = "long"', 'path = "short"')
    assert 'path = "short"' in text
    file = folder / "short.toml"
    file.write_text(text)
    return file


def frames_of(gif: Path) -> int:
    with Image.open(gif) as image:
        assert image.format == "GIF" and image.info.get("comment") == b"mintorque"
        return int(image.n_frames)


@pytest.fixture(scope="module")
def short_run() -> Run:
    return compiled_simulator(build(parse_config({"task": {"path": "short"}, "control": {"method": "MBP"}})))


@pytest.mark.slow  # a second or more
def test_simulate_shows_the_motion(tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert cli(["simulate", str(short_example(tmp_path)), "--out", str(out)]) == 0
    gif = out / "motion.gif"
    assert frames_of(gif) > 10
    assert gif.stat().st_size < 3 * 2**20
    with Image.open(gif) as image:
        assert image.width >= 640  # one panel, large enough to see the arm
    page = (out / "index.html").read_text()
    assert "<img src='motion.gif'" in page and page.count("<img") == 4
    assert "motion.gif" in (out / "mintorque.json").read_text()  # in the manifest's files


@pytest.mark.slow  # a second or more
def test_no_animation_writes_none_and_says_none(tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert cli(["simulate", str(short_example(tmp_path)), "--out", str(out), "--no-animation"]) == 0
    assert not (out / "motion.gif").exists() and (out / "motion.png").exists()
    page = (out / "index.html").read_text()
    assert "gif" not in page and "animated" not in page and page.count("<img") == 3


@pytest.mark.slow  # a second or more
def test_an_arm_in_space_moves_in_a_3d_view(tmp_path: Path) -> None:
    (tmp_path / "panda.toml").write_text(PANDA)
    out = tmp_path / "out"
    assert cli(["simulate", str(tmp_path / "panda.toml"), "--out", str(out)]) == 0
    gif = out / "motion.gif"
    assert frames_of(gif) > 10 and gif.stat().st_size < 3 * 2**20
    with Image.open(gif) as image:
        assert image.width >= 640 and image.height >= 480
    assert "<img src='motion.gif'" in (out / "index.html").read_text()


@pytest.mark.slow  # a second or more
def test_a_run_that_diverged_at_once_is_a_page_with_its_gif(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # an arm of 1e-300 kg has no first step: refused when built, unless that check is bypassed
    monkeypatch.setattr("mintorque.experiment.check_first_step", lambda *args: None)
    (tmp_path / "exp.toml").write_text('[robot]\nmass = 1e-300\n[task]\npath = "short"\n')
    out = tmp_path / "out"
    assert cli(["simulate", str(tmp_path / "exp.toml"), "--out", str(out)]) == 0
    (row,) = csv.DictReader((out / "metrics.csv").open())
    assert row["diverged"] == "True"
    assert frames_of(out / "motion.gif") >= 1  # one frame that says there is nothing to draw


@pytest.mark.slow  # a second or more
@pytest.mark.parametrize("kept", [0, 1, 5, 300])
def test_a_run_that_diverged_beside_one_that_did_not(kept: int, short_run: Run, tmp_path: Path) -> None:
    """A diverged run stops where its samples stop; its panel draws what there is."""
    cut = {name: getattr(short_run, name)[:kept] for name in ("t", "q", "qd", "qdd", "tau", "x", "x_d")}
    diverged = dataclasses.replace(short_run, diverged=True, **cut)
    gif = tmp_path / "motion.gif"
    plots.animate([short_run, diverged], "Short path", gif, frames=15)
    assert frames_of(gif) > 10
    plots.animate([diverged], "Short path", gif, frames=15)
    assert frames_of(gif) >= 1


def test_a_gif_is_large_enough_to_see_and_small_to_load(short_run: Run, tmp_path: Path) -> None:
    """A panel is 640 px wide or more, the file a few hundred kB at most."""
    gif = tmp_path / "motion.gif"
    plots.animate([short_run], "Short path", gif, frames=4)
    with Image.open(gif) as image:
        assert image.width >= 640 and image.height >= 400
    assert frames_of(gif) == 4 and gif.stat().st_size < 2**20


def test_frames_play_in_real_time(short_run: Run) -> None:
    duration = float(short_run.t[-1] - short_run.t[0])
    times, delay = frame_times([short_run])
    assert 40 <= len(times) <= 80 and times[0] == short_run.t[0] and times[-1] == short_run.t[-1]
    assert round(100 * delay) == pytest.approx(100 * delay)  # whole centiseconds, as a GIF says
    assert duration <= len(times) * delay <= 1.2 * duration + 0.1
    times, delay = frame_times([short_run], frames=20, fps=10)
    assert len(times) == 20 and delay == pytest.approx(0.1)
    slow = dataclasses.replace(short_run, t=20 * short_run.t)  # 28 s: played faster, every part of it
    times, delay = frame_times([slow])
    assert len(times) == 80 and delay == 0.2 and times[-1] == slow.t[-1]
    assert np.allclose(np.diff(times), np.diff(times)[0])
    few = dataclasses.replace(short_run, t=short_run.t[:7], q=short_run.q[:7], x=short_run.x[:7])
    assert len(frame_times([few])[0]) <= 7  # never more frames than samples
    assert np.all(np.diff(frame_times([few])[0]) > 0)


@pytest.mark.slow  # a second or more
@pytest.mark.parametrize("animation", [True, False])
def test_the_seed_page_shows_mtn_and_mbp_moving(animation: bool, tmp_path: Path) -> None:
    """On the seed's report the first path (the long one if there is one) gets one GIF with the
    undamped MTN and MBP side by side."""
    short = [e for e in seed_experiments() if e.task.name == "short" and e.scheme.method in ("MTN", "MBP")]
    runs = run_experiments(short, compiled_simulator)
    out = tmp_path / "seed"
    write_seed_report(out, runs, animation=animation)
    page = (out / "index.html").read_text()
    gif = out / "short" / "motion.gif"
    if animation:
        assert frames_of(gif) > 10 and gif.stat().st_size < 3 * 2**20
        assert page.count("<img src='short/motion.gif'") == 1 and "the motion of MTN and MBP" in page
        with Image.open(gif) as image:
            assert image.width > 1.5 * image.height  # two panels side by side
            assert image.width >= 2 * 640
    else:
        assert not gif.exists() and "gif" not in page


@pytest.mark.parametrize("frame", [1, 3])
def test_a_ctrl_c_while_the_frames_are_drawn_stays_a_ctrl_c(
    frame: int, short_run: Run, tmp_path: Path, monkeypatch
) -> None:  # type: ignore[no-untyped-def]
    """matplotlib finishes the writer on the way out of the save whatever happened: a Ctrl-C at the
    first frame (none grabbed yet) or a later one goes on as the KeyboardInterrupt it is, and no
    GIF is written."""
    from mintorque.plots import animation

    grab = animation._GifWriter.grab_frame
    grabbed: list[int] = []

    def interrupted(self, **kwargs):  # type: ignore[no-untyped-def]
        grabbed.append(1)
        if len(grabbed) == frame:
            raise KeyboardInterrupt
        grab(self, **kwargs)

    monkeypatch.setattr(animation._GifWriter, "grab_frame", interrupted)
    path = tmp_path / "motion.gif"
    with pytest.raises(KeyboardInterrupt):
        animation.animate([short_run], "short", path)
    assert not path.exists()
