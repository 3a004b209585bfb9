"""The command line of sweeps: `mintorque sweep` and `mintorque plot-sweep`."""

from __future__ import annotations

from pathlib import Path

import click

from mintorque.exceptions import ConfigError
from mintorque.files import check_new_folder, check_output_file, is_own_png
from mintorque.options import integer


@click.command()
@click.argument("sweep_file", metavar="SWEEP.toml", type=click.Path(path_type=Path))
@click.option(
    "--out",
    type=click.Path(path_type=Path),
    default=None,
    help="Folder of the Parquet dataset (default: sweeps/<file name>); run again with it to resume.",
)
@click.option(
    "--cluster",
    metavar="tcp://HOST:PORT",
    default=None,
    help="Submit to this Dask scheduler instead of running on local processes.",
)
@integer("--workers", 1, 4096, None, "Local worker processes (default: all cores); not with --cluster.")
@click.pass_context
def sweep(
    ctx: click.Context, sweep_file: Path, out: Path | None, cluster: str | None, workers: int | None
) -> None:
    """Many rollouts: a base experiment with keys on a grid and/or sampled at random (see
    examples/sweeps/), one Parquet row per rollout, resumable."""
    from mintorque.sweeps.chunks import LARGE_SWEEP, estimate
    from mintorque.sweeps.executors import default_workers
    from mintorque.sweeps.run import run_sweep
    from mintorque.sweeps.spec import load_sweep

    if cluster is not None and workers is not None:
        raise click.UsageError("--workers is for the local cluster; a cluster runs on its own workers")
    spec = load_sweep(sweep_file)
    out = out or Path("sweeps") / spec.name
    check_new_folder(out, [sweep_file, *spec.inputs])
    if spec.size >= LARGE_SWEEP:
        click.echo(estimate(spec, None if cluster else workers or default_workers()), err=True)
    try:
        summary = run_sweep(spec, out, workers=workers, cluster=cluster)
    except KeyboardInterrupt:
        click.echo(
            f"mintorque: interrupted; the chunks written are kept in {out}: run the same command to resume",
            err=True,
        )
        ctx.exit(130)
    click.echo(summary.line(), err=True)


def _where(values: tuple[str, ...]) -> dict[str, str]:
    out = {}
    for item in values:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"--where {item}: needs KEY=VALUE")
        out[key.strip()] = value.strip()
    return out


@click.command()
@click.argument("folder", metavar="DIR", type=click.Path(path_type=Path))
@click.option("--x", "x", metavar="KEY", required=True, help="Swept key along x, e.g. robot.q0_deg.2.")
@click.option(
    "--y", "y", metavar="KEY", default=None, help="Swept key along y: a heat map (else a line plot)."
)
@click.option("--metric", metavar="NAME", required=True, help="Metric column, e.g. final_joint_speed.")
@click.option("--log", is_flag=True, help="Logarithmic colour scale (the y axis of a line plot).")
@click.option(
    "--where", multiple=True, metavar="KEY=VALUE", help="Keep only rows with this value (repeatable)."
)
@click.option(
    "--out",
    type=click.Path(path_type=Path),
    default=None,
    help="PNG file (default: DIR/_plots/METRIC_X[_Y].png).",
)
def plot_sweep(
    folder: Path, x: str, y: str | None, metric: str, log: bool, where: tuple[str, ...], out: Path | None
) -> None:
    """A metric of a sweep's results over one or two swept keys, a panel per value of the others."""
    from mintorque.sweeps.plot import plot_sweep as draw
    from mintorque.sweeps.plot import save_figure

    out = out or folder / "_plots" / f"{metric}_{x}{'_' + y if y else ''}.png"
    check_output_file(out, is_own_png)
    fig = draw(folder, x, metric, y, log=log, where=_where(where))
    save_figure(fig, out)
    click.echo(f"wrote {out}", err=True)
