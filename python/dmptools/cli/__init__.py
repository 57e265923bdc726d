"""The ``dmptools`` command line (Typer). Each subcommand lives in its own module and only parses
arguments and calls library functions."""

from __future__ import annotations

import typer

import dmptools

app = typer.Typer(
    name="dmptools",
    help="Learn robot movement primitives (DMPs, normalized AL-DMPs) with deep networks.",
    no_args_is_help=True,
    add_completion=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"dmptools {dmptools.__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="Print the version and exit."),
) -> None:
    """dmptools: differentiable DMP integrators, datasets, training and evaluation."""


@app.command("info")
def info() -> None:
    """Show the default DMP and normalized AL-DMP specs and their parameter counts."""
    from dmptools.primitives import ALDMP, DMP

    for spec in (DMP(), ALDMP()):
        d = spec.to_dict()
        typer.echo(f"{d['kind']}: {spec.n_params} parameters (n_dims={spec.n_dims}, n_basis={spec.n_basis}, "
                   f"alpha_z={spec.alpha_z}, beta_z={spec.beta_z}, alpha_x={spec.alpha_x})")


from dmptools.cli import evaluate, gen_data, throw_rl  # noqa: E402
from dmptools.cli.reproduce import reproduce  # noqa: E402
from dmptools.cli.train import train  # noqa: E402

app.add_typer(gen_data.app, name="gen-data")
app.command("train")(train)
app.add_typer(evaluate.app, name="eval")
app.add_typer(throw_rl.app, name="throw-rl")
app.command("reproduce")(reproduce)


def main() -> None:
    from dmptools.fileio import clean_exit_on_signals

    clean_exit_on_signals()  # a terminated command leaves no temporary files
    app()
