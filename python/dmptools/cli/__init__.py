"""The ``dmptools`` command line (Typer). Each subcommand lives in its own module and only parses
arguments and calls library functions."""

from __future__ import annotations

import os
import sys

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
    """Show the C++ kernels' instruction-set level, the default DMP and normalized AL-DMP specs and
    the shipped writing model."""
    from dmptools import _core
    from dmptools.primitives import ALDMP, DMP
    from dmptools.training.pretrained import PRETRAINED, pretrained_path

    typer.echo(f"C++ kernels: {_core.kernel_level} (this CPU runs {', '.join(_core.runnable())}; "
               f"{_core.ENV}=<level> picks a lower one)")
    for spec in (DMP(), ALDMP()):
        d = spec.to_dict()
        typer.echo(f"{d['kind']}: {spec.n_params} parameters (n_dims={spec.n_dims}, n_basis={spec.n_basis}, "
                   f"alpha_z={spec.alpha_z}, beta_z={spec.beta_z}, alpha_x={spec.alpha_x})")
    try:
        typer.echo(f"shipped model: {PRETRAINED} in {pretrained_path()} (eval predict and export use it without "
                   "a run; docs/model-card.md)")
    except ValueError as e:
        typer.echo(f"shipped model: none ({e})")


from dmptools.cli import evaluate, gen_data, throw_rl  # noqa: E402
from dmptools.cli.export import export  # noqa: E402
from dmptools.cli.reproduce import reproduce  # noqa: E402
from dmptools.cli.train import train  # noqa: E402

app.add_typer(gen_data.app, name="gen-data")
app.command("train")(train)
app.add_typer(evaluate.app, name="eval")
app.add_typer(throw_rl.app, name="throw-rl")
app.command("reproduce")(reproduce)
app.command("export")(export)


DEBUG_ENV = "DMPTOOLS_DEBUG"  # set (to anything but 0) for the traceback of an unexpected error


def main() -> None:
    """The command line. The commands report the errors they expect (bad values, bad files) in
    their own words; anything else still ends in one line naming the error, not a traceback
    (DMPTOOLS_DEBUG=1 shows it), and exit code 1."""
    from dmptools.fileio import clean_exit_on_signals

    clean_exit_on_signals()  # a terminated command leaves no temporary files
    try:
        app()
    except Exception as e:
        if os.environ.get(DEBUG_ENV, "0") not in ("", "0"):
            raise
        message = " ".join(str(e).split()) or "no message"
        print(f"error: {type(e).__name__}: {message} (an unexpected error; {DEBUG_ENV}=1 shows its traceback)",
              file=sys.stderr)
        sys.exit(1)
