"""``dmptools export``: a trained network in a standard format (arguments only; the work is in
dmptools.export)."""

from __future__ import annotations

from pathlib import Path

import typer

from dmptools.cli.paths import out_path


def export(
    run_dir: Path = typer.Argument(None, metavar="[RUN]", help="Run directory from `dmptools train` (default: the "
                                   "model shipped with dmptools)."),
    onnx: Path = typer.Option(..., "--onnx", parser=out_path, metavar="FILE",
                              help="Write the image-to-parameters network as ONNX, and FILE.json beside it (inputs, "
                              "outputs, how to roll the parameters out)."),
) -> None:
    """Export a trained network: ONNX for runtimes without PyTorch (pip install "dmptools[onnx]")."""
    from dmptools.export.onnx import export_onnx, sidecar
    from dmptools.training.pretrained import load_pretrained
    from dmptools.training.run import load_run

    try:
        run = load_pretrained() if run_dir is None else load_run(run_dir)
        doc = export_onnx(run, onnx)
    except (ValueError, OSError) as e:
        typer.echo(f"error: {e}", err=True)
        raise typer.Exit(1) from e
    typer.echo(f"wrote {onnx} ({doc['model']}, {doc['input']['size']} in, {doc['output']['shape'][1]} parameters out) "
               f"and {sidecar(onnx)}")
