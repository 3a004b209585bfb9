"""`mintorque frontier`: every scheme's cost against the optimum of its W, and its µs per step."""

from __future__ import annotations

import csv
from collections.abc import Iterator

import numpy as np
import pytest

from mintorque.cli import run
from mintorque.experiment import build, parse_config
from mintorque.frontier import COLUMNS, entries, seed_long_path
from mintorque.optimum import run_cost
from mintorque.schemes import SEED_ORDER
from mintorque.schemes.registry import MULTI_STEP


def test_the_entries_are_the_six_and_the_multi_step_previews() -> None:
    e = build(parse_config({"task": {"path": "short"}}), name="short")
    found = entries(e.scheme)
    assert [x.label for x in found] == [*SEED_ORDER, *(label for label, *_ in MULTI_STEP), "RH", "RH-long"]
    for entry, (_, method, p, N) in zip(found[len(SEED_ORDER) : -2], MULTI_STEP, strict=True):
        assert (entry.scheme.method, entry.scheme.preview, entry.scheme.previewed) == (method, p, N)
    assert all(x.scheme.damping == 0.0 for x in found)
    assert [x.receding.knots for x in found[-2:] if x.receding is not None] == [20, 40]


@pytest.fixture(scope="module")
def long_path(tmp_path_factory: pytest.TempPathFactory, monkeypatch_module: pytest.MonkeyPatch) -> tuple:
    """`mintorque frontier --repeat 1` once (the seed's long path, its six optima): its folder and
    the points it measured."""
    import mintorque.frontier as module

    measured: list = []
    measure = module.frontier

    def recording(*args: object, **kwargs: object) -> list:
        measured.extend(measure(*args, **kwargs))  # type: ignore[arg-type]
        return measured

    monkeypatch_module.setattr(module, "frontier", recording)
    out = tmp_path_factory.mktemp("frontier") / "frontier"
    assert run(["frontier", "--out", str(out), "--repeat", "1"]) == 0
    return out, measured


@pytest.fixture(scope="module")
def monkeypatch_module() -> Iterator[pytest.MonkeyPatch]:
    with pytest.MonkeyPatch.context() as patch:
        yield patch


@pytest.mark.slow  # six optima
def test_every_point_is_scored_against_the_optimum_of_its_own_weighting(long_path: tuple) -> None:
    _, points = long_path
    e = seed_long_path()
    assert len(points) == 2 * len(entries(e.scheme))
    for p in points:
        if p.entry.receding is None:  # a scheme ends at rest by damping, a receding horizon by its condition
            assert p.end == ("rest" if p.damping > 0 else "free")
        # every local run is a feasible point of the free-end problem, so no ratio is below 1;
        # the rest-to-rest optimum is the costlier bound, met by runs that end (nearly) at rest
        if p.end == "free":
            assert p.ratio >= 1.0 - 1e-6
        assert p.us_per_step > 0 and np.isfinite(p.cost) and not p.diverged
    same_w = {(p.entry.scheme.info.weighting, p.end): p.optimum for p in points}
    for p in points:
        assert p.optimum == same_w[p.entry.scheme.info.weighting, p.end]
    mbp = next(p for p in points if p.entry.label == "MBP" and p.end == "free")
    from mintorque.fast import simulate_fast

    again = simulate_fast(e.robot, e.task, mbp.entry.scheme, e.q0)
    assert mbp.cost == pytest.approx(run_cost(again, mbp.entry.scheme.info.weighting), rel=1e-12)


@pytest.mark.slow  # the seed's long path and its six optima
def test_the_command_writes_its_table_and_figure(long_path: tuple) -> None:
    out, points = long_path
    rows = list(csv.DictReader((out / "frontier.csv").open()))
    assert tuple(rows[0]) == COLUMNS and len(rows) == 22 == len(points)
    assert (out / "frontier.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    mbp = next(r for r in rows if r["scheme"] == "MBP" and r["end"] == "free")
    assert float(mbp["cost_ratio"]) == pytest.approx(1.330, abs=2e-3)  # the README's table


def test_a_users_file_is_never_the_output(tmp_path, capsys) -> None:
    mine = tmp_path / "notes.txt"
    mine.write_text("mine")
    assert run(["frontier", "--out", str(mine)]) == 2
    assert mine.read_text() == "mine"
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
