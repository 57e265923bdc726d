"""``dmptools reproduce``: the dissertation's experiments in one command (arguments only; the work
is in dmptools.experiments)."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from dmptools.cli.paths import out_path


def reproduce(
    out: Path = typer.Option(..., "--out", parser=out_path,
                             help="Folder for report.md, its figures and every step's files; "
                             "re-running with it reuses the finished steps."),
    scale: str = typer.Option("demo", "--scale", help="demo (minutes on 2 CPU cores), reduced (4 hours or more "
                                                      "with its seeds) or full (the dissertation's counts: a GPU or "
                                                      "a cluster)."),
    only: list[str] = typer.Option([], "--only", help="Run only this experiment (repeatable): table-2.1 ... "
                                                      "table-2.5, table-2.2-amnist, amnist-transfer, natural-transfer, "
                                                      "pretrained-model, table-3.1, table-3.2, fig-3.10, fig-3.14 "
                                                      "(docs/reproduce.md)."),
    jobs: int = typer.Option(2, "--jobs", min=1, help="Steps run side by side, each in its own process (with "
                             "--executor ray: steps in flight on the cluster)."),
    threads: int = typer.Option(1, "--threads", min=1, help="Torch threads per job (one beats two per job here)."),
    seeds: int = typer.Option(None, "--seeds", min=1, help="Training seeds per cell (default: the scale's; reduced "
                                                           "has 3 for Tables 2.2 / 2.3 and 10 for chapter 3)."),
    force: bool = typer.Option(False, "--force", help="Redo every step, finished or not."),
    amnist: Path = typer.Option(None, "--amnist", help="The a-MNIST folder (default ../shared/data/amnist when "
                                                       "present); without it the real-handwriting experiments are "
                                                       "skipped."),
    executor: str = typer.Option("local", "--executor", help="local: worker processes on this machine; ray: tasks "
                                 "on a Ray cluster (pip install \"dmptools[cluster]\"; --out on storage every node "
                                 "sees at the same path; docs/reproduce.md)."),
    address: str = typer.Option(None, "--address", help="The Ray cluster to join (e.g. auto, or HOST:6379); default: "
                                "a Ray instance on this machine of --jobs x --threads CPUs."),
    gpus: float = typer.Option(0.0, "--gpus-per-training", help="GPUs each training step asks Ray for (0: CPU)."),
) -> None:
    """Run the dissertation's experiments and write OUT/report.md beside the published numbers."""
    from dmptools.cli.progress import plan_progress
    from dmptools.experiments import ReproduceError
    from dmptools.experiments import reproduce as run

    t0 = time.perf_counter()
    try:
        with plan_progress() as events:
            report = run(out, scale, only, jobs=jobs, threads=threads, force=force,
                         amnist=amnist if amnist is not None else "auto", events=events, seeds=seeds,
                         executor=executor, address=address, gpus=gpus)
    except (ReproduceError, OSError) as e:
        typer.echo(f"error: {e}", err=True)
        raise typer.Exit(1) from e
    typer.echo(f"report: {report} ({(time.perf_counter() - t0) / 60:.1f} min)")
