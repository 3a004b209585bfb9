"""The command line's options, each kind written once: a choice, a bounded integer, --out and the
options several commands share. Every option shows its default when it has one."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

import click

F = TypeVar("F", bound=Callable[..., Any])


def choice(
    flag: str, choices: Sequence[str], default: Any, help: str, *names: str, **more: Any
) -> Callable[[F], F]:
    """`flag` with one of `choices` (`multiple=True` among `more` repeats it)."""
    return click.option(
        flag,
        *names,
        type=click.Choice(list(choices)),
        default=default,
        show_default=default is not None,
        help=help,
        **more,
    )


def integer(flag: str, low: int, high: int, default: int | None, help: str, *names: str) -> Callable[[F], F]:
    """`flag` with an integer in [low, high]."""
    return click.option(
        flag,
        *names,
        type=click.IntRange(low, high),
        default=default,
        show_default=default is not None,
        help=help,
    )


def out_option(default: Path | None, help: str) -> Callable[[F], F]:
    """--out: where a command writes (never over what mintorque did not write, `mintorque.files`)."""
    return click.option(
        "--out", type=click.Path(path_type=Path), default=default, show_default=default is not None, help=help
    )


def tasks_option(default: int, maximum: int, help: str, dest: str = "tasks") -> Callable[[F], F]:
    """--tasks: how many random tasks, 1 … maximum."""
    return integer("--tasks", 1, maximum, default, help, dest)


def seed_option(help: str) -> Callable[[F], F]:
    """--seed: a seed 0 … 2³² − 1 (NumPy's and CMA-ES's range)."""
    return integer("--seed", 0, 2**32 - 1, 0, help)


def robot_option(help: str) -> Callable[[F], F]:
    """--robot planar | panda: the seed's 3R or the Franka Panda."""
    return choice("--robot", ["planar", "panda"], "planar", help)


ENGINE = choice(
    "--engine",
    ["compiled", "reference"],
    "compiled",
    "compiled: Numba kernels (planar and URDF arms); reference: the readable NumPy path.",
)

ANIMATION = click.option(
    "--animation/--no-animation",
    default=True,
    show_default=True,
    help="Write the motion as an animated GIF (motion.gif) and show it on the page.",
)
