"""``dmptools gen-data``: write datasets (arguments only; the work is in dmptools.digits)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import typer

from dmptools.cli.paths import out_path
from dmptools.digits.amnist import COPIES
from dmptools.digits.generate import DigitSettings
from dmptools.throwing.throws import GRID, THROW_DT

app = typer.Typer(help="Generate datasets: synthetic digits (s-MNIST and variants), the a-MNIST import, "
                  "and robot ball throws.",
                  no_args_is_help=True)


def _outputs(out: Path, preview: Path | None) -> None:
    """The destinations, checked before the work: one-line errors instead of a traceback after it."""
    from dmptools.fileio import writable_file

    writable_file(out, typer.BadParameter)
    if preview is not None:
        if preview.suffix.lower() != ".png":
            raise typer.BadParameter(f"--preview {preview}: previews are PNG images, give a .png path")
        if preview.resolve() == out.resolve():
            raise typer.BadParameter(f"--preview {preview} is the --out file: the preview would replace the dataset")
        writable_file(preview, typer.BadParameter)


def _save(data, out: Path, progress) -> Path:
    """Writes the dataset as the last stage of the progress display."""
    progress("writing", 0, 1)
    try:
        path = data.save(out)
    except OSError as e:  # a full disk, a folder removed meanwhile: one line, the old file kept
        typer.echo(f"Error: cannot write {out}: {e.strerror or e}", err=True)
        raise typer.Exit(1) from None
    progress("writing", 1, 1)
    return path


def _preview(write, data, preview: Path) -> None:
    """Writes the preview after the dataset, with the same one-line error on a full disk."""
    try:
        typer.echo(f"preview: {write(data, preview)}")
    except OSError as e:
        typer.echo(f"Error: cannot write {preview}: {e.strerror or e} (the dataset was written)", err=True)
        raise typer.Exit(1) from None


def _digits(text: str) -> tuple[int, ...]:
    try:
        digits = tuple(sorted({int(d) for d in text.replace(" ", "").split(",") if d != ""}))
    except ValueError:
        raise typer.BadParameter(f"expected digits like 0,6,8,9, got {text!r}") from None
    if not digits or any(d not in range(10) for d in digits):
        raise typer.BadParameter(f"digits must be in 0..9, got {text!r}")
    return digits


@app.command("digits")
def digits(
    out: Path = typer.Option(..., "--out", parser=out_path,
                             help="Dataset file to write (.npz); written atomically."),
    variant: str = typer.Option("s-mnist", help="s-mnist, awgn-19.0, awgn-9.5, mb, rc-awgn, gray or vts (2.5.1.2)."),
    style: str = typer.Option("s-mnist", "--style", help="Shape and style family: s-mnist (the dissertation's) or "
                              "natural (writer traits, alternative forms, MNIST's pen and normalisation, "
                              "human timing)."),
    one_way: bool = typer.Option(False, "--one-way", help="natural: one writing direction per look (8s from the "
                                 "right, 9s counter-clockwise), for training networks that write."),
    digit_list: str = typer.Option("0,1,2,3,4,5,6,7,8,9", "--digits", help="Comma-separated digits, e.g. 0,6,8,9."),
    n_per_digit: int = typer.Option(DigitSettings.n_per_digit, "--n-per-digit", min=1, help="Samples per digit."),
    image_size: int = typer.Option(DigitSettings.image_size, "--image-size", min=16, help="Digit image size in px."),
    background: int = typer.Option(0, "--background", min=0,
                                   help="Paste onto SxS textured backgrounds (e.g. 80; 0 = none, 2.5.1.3)."),
    only_split: str = typer.Option(None, "--only-split", help="Keep only the train, val or test samples "
                                   "(e.g. test sets on 360 or 680 px backgrounds)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Random seed: the same seed gives the same file."),
    preview: Path = typer.Option(None, "--preview", parser=out_path,
                                 help="Also write a PNG grid of samples with trajectories."),
) -> None:
    """Synthetic digits with pen trajectories and fitted DMPs / normalized AL-DMPs."""
    from dmptools.cli.progress import stage_progress
    from dmptools.digits import DigitSettings, generate_digits
    from dmptools.digits.preview import write_preview

    try:
        settings = DigitSettings.for_variant(variant, style=style, one_way=one_way, digits=_digits(digit_list),
                                             n_per_digit=n_per_digit,
                                             image_size=image_size, background=background or None,
                                             only_split=only_split, seed=seed)
    except ValueError as e:
        raise typer.BadParameter(str(e)) from e
    _outputs(out, preview)
    with stage_progress() as progress:
        data = generate_digits(settings, progress=progress)
        path = _save(data, out, progress)
    typer.echo(_summary(data, path))
    if preview:
        _preview(write_preview, data, preview)


@app.command("amnist")
def amnist(
    out: Path = typer.Option(..., "--out", parser=out_path,
                             help="Dataset file to write (.npz)."),
    source: Path = typer.Option(Path("../shared/data/amnist"), "--source", help="The a-MNIST folder (read only)."),
    image_size: int = typer.Option(40, "--image-size", min=16, help="Image size in px."),
    copies: int = typer.Option(COPIES, "--copies", min=1, help="Samples per training image (original + affine "
                               "copies)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Random seed of the augmentation and splits."),
    train_digits_only: bool = typer.Option(False, "--train-digits-only", help=(
        "Only digits 3 and 5, every split augmented: the dissertation's a-MNIST of Table 2.2.")),
    split_by: str = typer.Option("source", "--split-by", help=(
        "source: the copies of an image share its split; copy: each sample is split on its own, as the "
        "dissertation did (only with --train-digits-only).")),
    timing: str = typer.Option("human", "--timing", help=(
        "human: the person's pen timing; common: every path redrawn in 101 samples (1 s) with the quintic "
        "schedule of s-MNIST.")),
    preview: Path = typer.Option(None, "--preview", parser=out_path,
                                 help="Also write a PNG grid of samples with trajectories."),
) -> None:
    """Import a-MNIST: digits 3 and 5 split 70 / 15 / 15 % by image (train and validation augmented), the
    other digits and the test 3s and 5s (originals) as the held-out test split."""
    from dmptools.cli.progress import stage_progress
    from dmptools.digits.amnist import import_amnist
    from dmptools.digits.preview import write_preview

    _outputs(out, preview)
    with stage_progress() as progress:
        try:
            data = import_amnist(source, image_size=image_size, copies=copies, seed=seed, progress=progress,
                                 train_digits_only=train_digits_only, split_by=split_by, timing=timing)
        except (FileNotFoundError, ValueError) as e:
            raise typer.BadParameter(str(e)) from e
        path = _save(data, out, progress)
    typer.echo(_summary(data, path))
    if preview:
        _preview(write_preview, data, preview)


@app.command("throwing")
def throwing(
    out: Path = typer.Option(..., "--out", parser=out_path,
                             help="Dataset file to write (.npz); written atomically."),
    per_metre: int = typer.Option(GRID["per_metre"], "--per-metre", min=1,
                                  help="Targets per metre in distance and height (3.4.1)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the train / validation / test split."),
    dt: float = typer.Option(THROW_DT, "--dt", min=0.001, max=0.02,
                             help="Sampling of the throws and Euler step of their DMPs, s (the fit error "
                                  "falls linearly with it)."),
    release: str = typer.Option("continued", "--release",
                                help="continued: one branch of release solutions over the grid (smooth in the "
                                     "target); best: each target's best minimum (jumps between branches)."),
    preview: Path = typer.Option(None, "--preview", parser=out_path, help="Also write a PNG like Fig. 3.4 / 3.5."),
) -> None:
    """Kinematic ball throws at a grid of targets (3.4.1), each encoded as a 67-parameter DMP."""
    from dmptools.cli.progress import stage_progress
    from dmptools.throwing.dataset import generate_dataset
    from dmptools.throwing.figures import write_dataset_figure

    _outputs(out, preview)
    with stage_progress() as progress:
        progress("throwing", 0, 1)  # releases, timing and fits of the whole grid in one go
        try:
            data = generate_dataset(per_metre=per_metre, seed=seed, dt=dt, release=release)
        except ValueError as e:  # a grid too large for this machine's memory among them
            raise typer.BadParameter(str(e)) from e
        progress("throwing", 1, 1)
        path = _save(data, out, progress)
    typer.echo(f"wrote {path}: {len(data)} executable throws of {data.manifest['targets_asked']} targets "
               f"(rejected: {data.manifest['rejected']}); DMP fit error max {data.dmp_error.max():.2e} rad, "
               f"median {float(np.median(data.dmp_error)):.2e} rad")
    sm = data.manifest["smoothness"]
    typer.echo(f"release over the grid: largest change between neighbouring throws {sm['largest_jump_rad']:.3f} rad "
               f"(median {sm['median_change_rad']:.4f}); {sm['pairs_over_0.2_rad']} of {sm['pairs']} neighbouring "
               "pairs change by more than 0.2 rad")
    if preview:
        _preview(write_dataset_figure, data, preview)


def _summary(data, path: Path) -> str:
    counts = {name: int((data.split == code).sum()) for name, code in (("train", 0), ("val", 1), ("test", 2))}
    return (f"wrote {path}: {len(data)} samples, images {data.images.shape[1]}x{data.images.shape[2]}, "
            f"splits {counts}; fit error max (median) px: "
            f"DMP {data.dmp_error.max():.2f} ({np.median(data.dmp_error):.2f}), "
            f"AL-DMP {data.aldmp_error.max():.2f} ({np.median(data.aldmp_error):.2f})")
