"""``dmptools eval``: evaluate runs (arguments only; the work is in dmptools.evaluation)."""

from __future__ import annotations

from pathlib import Path

import typer
from typer.core import TyperGroup

from dmptools.cli.paths import out_path
from dmptools.limits import check_side


class _DefaultRun(TyperGroup):
    """``dmptools eval RUN ...`` means ``dmptools eval run RUN ...``: RUN is not a subcommand."""

    def parse_args(self, ctx, args):
        if args and args[0] not in self.commands and args[0] not in ("--help", "-h"):
            args = ["run", *args]
        return super().parse_args(ctx, args)


app = typer.Typer(cls=_DefaultRun, no_args_is_help=True,
                  help="Evaluate trained runs: DTW errors, statistics, figures, comparisons, predictions.")


def _sizes(text: str | None) -> tuple[int, ...]:
    if not text:
        return ()
    try:
        sizes = tuple(int(s) for s in text.replace(" ", "").split(",") if s)
    except ValueError:
        raise typer.BadParameter(f"expected sizes like 60,120,200, got {text!r}") from None
    for s in sizes:
        check_side("sizes", s, typer.BadParameter, low=16)
    return sizes


def _fail(e: Exception):
    typer.echo(f"error: {e}", err=True)
    raise typer.Exit(1) from e


@app.command("run")
def run(
    run_dir: Path = typer.Argument(..., metavar="RUN", help="Run directory from `dmptools train`."),
    data: Path = typer.Option(..., "--data", help="Dataset file (.npz) to evaluate on."),
    split: str = typer.Option("test", "--split", help="train, val or test."),
    sizes: str = typer.Option(None, "--sizes", help="Also on test backgrounds of these sizes, e.g. "
                              "60,120,200,360,680 (cimednet-plus, vimednet)."),
    no_legibility: bool = typer.Option(False, "--no-legibility", help="Skip the legibility check."),
    threads: int = typer.Option(0, "--threads", min=0, help="Threads for DTW (0: all cores)."),
) -> None:
    """Evaluate RUN on a dataset split: errors.csv, summary.json, report.md, overlay.png in RUN/eval/<dataset>/."""
    from rich.progress import Progress

    from dmptools.evaluation.report import evaluate_run

    size_list = _sizes(sizes)
    try:
        with Progress(transient=True) as bar:
            task = bar.add_task("evaluating", total=None)
            summary = evaluate_run(run_dir, data, split, size_list, legible=not no_legibility, threads=threads,
                                   progress=lambda n: bar.advance(task, n),
                                   total=lambda n: bar.update(task, total=n))
    except (ValueError, OSError) as e:
        _fail(e)
    o = summary["errors"]["overall"]
    typer.echo(f"{o['n']} {split} samples: DTW error {o['mean']:.3f} ± {o['std']:.3f} px")
    if "legibility" in summary:
        leg = summary["legibility"]
        typer.echo(f"legible: {100 * leg['predicted']:.1f} % of predictions, {100 * leg['test']:.1f} % of test paths")
    for size, s in summary.get("sizes", {}).items():
        typer.echo(f"  {size} x {size}: {s['mean']:.3f} ± {s['std']:.3f} px")
    for g in summary.get("real_handwriting", {}).get("groups", {}).values():
        leg = (f"; legible {100 * g['legible']:.1f} % against a human ceiling of {100 * g['ceiling']:.1f} %"
               if "legible" in g else "")
        typer.echo(f"{g['title']}: {g['network']['mean']:.3f} px, class template {g['baseline']['mean']:.3f} px "
                   f"({g['baseline_over_network']:.2f}x){leg}")
    typer.echo(f"wrote {summary['out']}")


@app.command("compare")
def compare(
    runs: list[Path] = typer.Argument(..., metavar="RUN...", help="Two or more run directories."),
    data: Path = typer.Option(..., "--data", help="Dataset file (.npz): every run is evaluated on its samples."),
    split: str = typer.Option("test", "--split", help="train, val or test."),
    out: Path = typer.Option(None, "--out", parser=out_path,
                             help="Folder for compare.md and compare.json "
                             "(default: comparison-<dataset>)."),
    threads: int = typer.Option(0, "--threads", min=0, help="Threads for DTW (0: all cores)."),
    unpaired: bool = typer.Option(False, "--unpaired", help="The dissertation's tests for independent samples "
                                  "(two-sample t-test, one-way ANOVA with Tukey's HSD) instead of paired ones."),
) -> None:
    """Compare runs on the same samples: paired t-test for two runs, repeated-measures ANOVA with
    Holm-corrected paired t-tests for more."""
    from dmptools.evaluation.report import compare_md, compare_runs

    try:
        result = compare_runs(runs, data, split, out, threads=threads, paired=not unpaired)
    except (ValueError, OSError) as e:
        _fail(e)
    typer.echo(compare_md(result))
    typer.echo(f"wrote {result['out']}")


@app.command("predict")
def predict(
    images: list[Path] = typer.Argument(..., metavar="IMAGE...", help="PNG / JPEG files of any size."),
    run_dir: Path = typer.Option(..., "--run", help="Run directory from `dmptools train`."),
    out: Path = typer.Option(Path("predictions"), "--out", parser=out_path,
                             help="Folder for the CSV, JSON and PNG files."),
    sheet: bool = typer.Option(False, "--sheet", help="First find a sheet of paper (photos, 2.5.8)."),
    duration: float = typer.Option(3.0, "--duration", help="Seconds for AL-DMP runs (quintic schedule)."),
) -> None:
    """Predict a movement for image files: trajectory CSV (t, x, y), primitive JSON, overlay PNG."""
    from dmptools.evaluation.predict import predict_images

    try:
        results = predict_images(run_dir, images, out, sheet=sheet, duration=duration)
    except (ValueError, OSError) as e:
        _fail(e)
    for r in results:
        typer.echo(f"{r['image']}: {r['n_points']} points over {r['duration_s']:.2f} s -> {r['csv']}")
