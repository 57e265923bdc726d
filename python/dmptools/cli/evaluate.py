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
    refine: bool = typer.Option(False, "--refine", help="Fit each movement to its image's ink before scoring "
                                "(test-time refinement; plain digit images; docs/evaluation.md)."),
) -> None:
    """Evaluate RUN on a dataset split: errors.csv, summary.json, report.md, overlay.png in RUN/eval/<dataset>/."""
    from rich.progress import Progress

    from dmptools.evaluation.refine import RefineSettings
    from dmptools.evaluation.report import evaluate_run

    size_list = _sizes(sizes)
    try:
        with Progress(transient=True) as bar:
            task = bar.add_task("evaluating", total=None)
            summary = evaluate_run(run_dir, data, split, size_list, legible=not no_legibility, threads=threads,
                                   progress=lambda n: bar.advance(task, n),
                                   total=lambda n: bar.update(task, total=n),
                                   refined=RefineSettings() if refine else None)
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
    run_dir: Path = typer.Option(None, "--run", help="Run directory from `dmptools train` (default: the model "
                                 "shipped with dmptools, trained for real handwriting; docs/model-card.md)."),
    out: Path = typer.Option(Path("predictions"), "--out", parser=out_path,
                             help="Folder for the CSV, JSON and PNG files."),
    sheet: bool = typer.Option(False, "--sheet", help="First find a sheet of paper (photos, 2.5.8)."),
    duration: float = typer.Option(3.0, "--duration", help="Seconds for AL-DMP runs (quintic schedule)."),
    paper: str = typer.Option(None, "--paper", metavar="WxH", help="Write on a sheet of this size: metres "
                              "(0.1x0.1) or with a unit (210x297mm); positions in metres in the sheet frame "
                              "(origin bottom-left, y up)."),
    rate: float = typer.Option(None, "--rate", metavar="HZ", help="Samples per second of the written trajectory "
                               "(default: the primitive's own, 100)."),
    max_speed: float = typer.Option(None, "--max-speed", metavar="M/S", help="Pen speed limit (needs --paper)."),
    max_accel: float = typer.Option(None, "--max-accel", metavar="M/S^2", help="Pen acceleration limit (needs "
                                    "--paper)."),
    on_limit: str = typer.Option("slow", "--on-limit", help="slow: a movement faster than a limit is slowed "
                                 "(a longer tau); error: it is refused."),
    mcap: bool = typer.Option(False, "--mcap", help="Also a ROS 2 bag (MCAP) per image: one "
                              "trajectory_msgs/MultiDOFJointTrajectory (needs --paper; pip install "
                              "\"dmptools[robot]\")."),
    refine: bool = typer.Option(None, "--refine/--no-refine", help="Fit each movement to its image's ink before "
                                "writing it (docs/evaluation.md). Default: on, unless the network writes in a "
                                "digit's own frame (trained on backgrounds)."),
) -> None:
    """Predict a movement for image files: trajectory CSV (t, x, y, vx, vy, ax, ay), primitive JSON,
    overlay PNG; on a sheet in metres at a robot's rate with --paper / --rate."""
    from dmptools.evaluation.predict import predict_images
    from dmptools.export.sheet import Limits, parse_paper

    if on_limit not in ("slow", "error"):
        raise typer.BadParameter(f"expected slow or error, got {on_limit!r}", param_hint="--on-limit")
    try:
        results = predict_images(run_dir, images, out, sheet=sheet, duration=duration,
                                 paper=parse_paper(paper) if paper is not None else None, rate=rate,
                                 limits=Limits(max_speed, max_accel, slow=on_limit == "slow"), mcap=mcap,
                                 refine_on_ink=refine)
    except (ValueError, OSError) as e:
        _fail(e)
    for r in results:
        slowed = f", slowed {r['time_scale']:.2f}x to the limits" if r["time_scale"] > 1 else ""
        typer.echo(f"{r['image']}: {r['n_points']} points over {r['duration_s']:.2f} s (peak "
                   f"{r['peak_speed']:.3g} {r['unit']}/s{slowed}) -> {r['csv']}")
