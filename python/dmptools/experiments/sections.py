"""What the experiments share: the :class:`Experiment` record, its report :class:`Section`, the
cells of a table as the verdicts see them (:func:`run_sample`), and number formatting."""

from __future__ import annotations

import csv
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dmptools.experiments.configs import Scale
from dmptools.experiments.runner import Step
from dmptools.experiments.verdicts import Sample, Verdict, all_held
from dmptools.experiments.verdicts import table as verdict_table


@dataclass(frozen=True)
class Section:
    """An experiment's part of the report: Markdown, its checks, and whether all of them held
    (None where it states no claim to check)."""

    markdown: str
    held: bool | None
    claim: str
    checks: tuple[Verdict, ...] = ()


@dataclass(frozen=True)
class Experiment:
    name: str
    title: str
    scales: tuple[str, ...]
    steps: Callable[[Scale, dict], list[Step]]             # (scale, context) -> steps
    report: Callable[[dict, Scale, dict], Section]         # (results, scale, context) -> section
    needs: str | None = None                               # a context entry without which it is skipped


def section(lines: Sequence[str], checks: Sequence[Verdict], claim: str) -> Section:
    """A section of ``lines`` followed by the table of its checks."""
    md = "\n".join([*lines, "", "Checks of the dissertation's claims:", "", *verdict_table(checks)])
    return Section(md, all_held(checks), claim, tuple(checks))


def pm(m: float, s: float, digits: int = 3) -> str:
    return f"{m:.{digits}f} ± {s:.{digits}f}"


def seed_suffix(seed: int) -> str:
    """Step names of training seed ``seed``: seed 0 keeps the plain name (and its finished steps)."""
    return f"-seed{seed}" if seed else ""


def run_sample(res: dict, ctx: dict, evals: Sequence[str], items: str, size: int | None = None,
               copies: int = 1) -> Sample:
    """The cell of evaluation steps ``evals`` (one per training seed): over seeds, the seeds' mean
    errors; for one seed, its per-item errors (``items`` names the test items, so that two cells of
    the same items are paired), averaged per source image where the samples are ``copies`` copies
    of one image; where the per-item file is not at hand, the run's summary. ``size``: the errors
    at that input size (Tables 2.4 / 2.5)."""
    def overall(name: str) -> dict:
        r = res[name]
        return r["sizes"][str(size)] if size is not None else r["errors"]["overall"]

    if len(evals) > 1:
        seeds = ",".join(e.rsplit("-seed", 1)[1] if "-seed" in e else "0" for e in evals)
        return Sample.of([overall(e)["mean"] for e in evals], "seeds", pairs=f"seeds {seeds}")
    unit = "source images" if copies > 1 else "test digits"
    values = _item_errors(ctx.get("steps"), evals[0], size, copies)
    if values is None:  # the summary alone; over copies of one image it would count each image 10 times
        o = overall(evals[0])
        return Sample.summary(o["mean"], o["std"], o["n"] if copies == 1 else 1, unit)
    return Sample.of(values, unit, pairs=items + (f"@{size}" if size is not None else ""))


def _item_errors(root: Path | None, step: str, size: int | None, copies: int) -> np.ndarray | None:
    """Per test item DTW errors from a finished evaluation step's errors.csv (sizes.csv at a
    size), in the order of the dataset; means per source image for copies."""
    if root is None:
        return None
    path = Path(root) / step / ("sizes.csv" if size is not None else "errors.csv")
    try:
        with open(path, newline="") as f:
            rows = [r for r in csv.DictReader(f) if size is None or int(r["size"]) == size]
        index = np.array([int(r["index"]) for r in rows])
        errors = np.array([float(r["dtw_error_px"]) for r in rows])
    except (OSError, KeyError, ValueError, TypeError):
        return None
    if not rows:
        return None
    order = np.argsort(index, kind="stable")
    index, errors = index[order], errors[order]
    if copies > 1:
        groups, inverse = np.unique(index // copies, return_inverse=True)
        return np.bincount(inverse, weights=errors) / np.bincount(inverse)
    return errors
