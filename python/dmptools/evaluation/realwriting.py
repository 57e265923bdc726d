"""The real-handwriting benchmark: a run on the test split of an a-MNIST dataset (``gen-data
amnist``), the held-out digits and the test 3s and 5s apart (all originals), each against the
class-template baseline on the same digits and beside the human ceiling of the legibility judge
(the share of the people's own trajectories it reads), and split by writing direction: a person
who wrote the digit the other way round from the network's movement (a 0 turned the other way, an
8 begun at its other end) drew the same ink, which the image cannot tell apart, so the benchmark says
how many did and how close the movement is to the others. docs/evaluation.md describes it.
"""

from __future__ import annotations

import numpy as np
from scipy import stats

from dmptools.digits.amnist import TRAIN_DIGITS
from dmptools.evaluation.baseline import TEMPLATE, class_templates, template_paths
from dmptools.evaluation.evaluate import Evaluation, dtw_errors
from dmptools.evaluation.stats import format_p, summarize

GROUPS = {"held-out": "held-out digits (0, 1, 2, 4, 6, 7, 8, 9)", "3-and-5": "test 3s and 5s"}


def is_benchmark(manifest: dict) -> bool:
    """Whether a dataset is the benchmark's: ``gen-data amnist`` with its test split of originals
    (not the dissertation's a-MNIST of Table 2.2, ``train_digits_only``, whose test split holds
    affine copies) and with the people's own timing."""
    settings = manifest.get("settings", {})
    return (manifest.get("variant") == "a-mnist" and not settings.get("train_digits_only")
            and settings.get("timing", "human") == "human")


def group_masks(labels: np.ndarray) -> dict[str, np.ndarray]:
    train = np.isin(labels, TRAIN_DIGITS)
    return {"held-out": ~train, "3-and-5": train}


def baseline_errors(ev: Evaluation, threads: int = 0) -> tuple[np.ndarray, float]:
    """DTW error of the class template of each sample's true digit on its image (px), and the pen
    margin the templates were placed with (px)."""
    templates = class_templates(int(ev.images.shape[1]))
    paths = template_paths(templates, ev.images, ev.labels)
    return dtw_errors(paths, ev.targets, threads=threads), templates.margin


def reversed_errors(ev: Evaluation, threads: int = 0) -> np.ndarray:
    """DTW error (B,) of each predicted movement run backwards against the person's trajectory
    (px). Where it is below the forward error, the person wrote the digit the other way round."""
    return dtw_errors([p[::-1] for p in ev.predicted], ev.targets, threads=threads)


def _direction(errors: np.ndarray, other_way: np.ndarray) -> dict:
    """The share written the other way round and the mean errors of both parts (None where empty)."""
    def mean(m):
        return float(errors[m].mean()) if m.any() else None

    return {"n": int(len(errors)), "other_way": float(other_way.mean()), "same_way_mean": mean(~other_way),
            "other_way_mean": mean(other_way)}


def benchmark(ev: Evaluation, baseline: np.ndarray, margin: float,
              reads: dict[str, np.ndarray] | None = None, backwards: np.ndarray | None = None) -> dict:
    """Per group: the run's and the baseline's DTW errors, their ratio, the paired Wilcoxon
    signed-rank test between them (the same digits), and with ``reads`` (what the judge read in
    each ``"predicted"`` and ``"test"`` path) the legible share, the human ceiling and their ratio.
    With ``backwards`` (:func:`reversed_errors`), per group and per digit the share written the
    other way round and the run's mean error on each part (``direction``, ``direction_by_label``)."""
    out = {"baseline": {"kind": "class template", **TEMPLATE, "margin_px": margin}, "groups": {},
           "baseline_by_label": {k: v["mean"] for k, v in summarize(baseline, ev.labels)["by_label"].items()}}
    if backwards is not None:
        other = backwards < ev.errors
        out["direction_by_label"] = {str(int(d)): _direction(ev.errors[ev.labels == d], other[ev.labels == d])
                                     for d in np.unique(ev.labels)}
    for name, mask in group_masks(ev.labels).items():
        if not mask.any():
            continue
        net, base = ev.errors[mask], baseline[mask]
        g = {"title": GROUPS[name], "n": int(mask.sum()), "network": summarize(net)["overall"],
             "baseline": summarize(base)["overall"],
             "baseline_over_network": float(base.mean() / max(net.mean(), 1e-12))}
        if mask.sum() >= 2 and np.any(net != base):
            w = stats.wilcoxon(net, base)
            g["wilcoxon"] = {"statistic": float(w.statistic), "p": float(w.pvalue)}
        if reads is not None:
            legible = float((reads["predicted"][mask] == ev.labels[mask]).mean())
            ceiling = float((reads["test"][mask] == ev.labels[mask]).mean())
            g.update(legible=legible, ceiling=ceiling, legible_over_ceiling=legible / ceiling if ceiling else None)
        if backwards is not None:
            g["direction"] = _direction(net, other[mask])
        out["groups"][name] = g
    return out


HEADER = ["n", "DTW, px (network)", "DTW, px (class template)", "template / network", "paired Wilcoxon", "legible",
          "human ceiling", "legible / ceiling"]


def benchmark_cells(b: dict) -> list[list[str]]:
    """One row of table cells per group: its title, then the columns of ``HEADER``."""
    rows = []
    for g in b["groups"].values():
        n, t, p = g["network"], g["baseline"], g.get("wilcoxon")
        rows.append([g["title"], str(g["n"]), f"{n['mean']:.3f} ± {n['std']:.3f}", f"{t['mean']:.3f} ± {t['std']:.3f}",
                     f"{g['baseline_over_network']:.2f}x", format_p(p["p"]) if p else "n/a",
                     *(_percent(g.get(k)) for k in ("legible", "ceiling", "legible_over_ceiling"))])
    return rows


def benchmark_md(b: dict) -> list[str]:
    """The benchmark's section of report.md."""
    return ["## Real handwriting (a-MNIST)", "",
            "Each person's own pen trajectory against the network's movement, and against the class template "
            "(the mean generated trajectory of the true digit placed on the image's ink box: no shape read). "
            "Legibility: the share of predicted paths the judge reads as their digit; ceiling: the share of the "
            "people's own trajectories it reads.", "", *benchmark_table({"": b}),
            *(["", DIRECTION_NOTE, "", *direction_table(b)] if "direction_by_label" in b else [])]


DIRECTION_NOTE = ("Writing direction: a person wrote the digit the other way round when the movement run "
                  "backwards is the closer one (a 0 turned the other way, an 8 begun at its other end); the image "
                  "shows the same ink either way. DTW error, px, to the people who wrote it the movement's way and "
                  "to the others:")


def direction_table(b: dict) -> list[str]:
    """The benchmark's split by writing direction, per group and per digit: the share of people who
    wrote it the other way round from the movement, and the movement's DTW error to those who did
    not and to those who did."""
    lines = ["| digits | n | written the other way | DTW, same way | DTW, other way |", "|---|---|---|---|---|"]
    parts = [(g["title"], g["direction"]) for g in b["groups"].values() if "direction" in g]
    for title, d in parts + list(b["direction_by_label"].items()):
        lines.append(f"| {title} | {d['n']} | {_percent(d['other_way'])} | {_px(d['same_way_mean'])} | "
                     f"{_px(d['other_way_mean'])} |")
    return lines


def _px(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.3f}"


def benchmark_table(benchmarks: dict[str, dict], label: str = "") -> list[str]:
    """The Markdown table of one or more benchmarks (``real_handwriting`` of an evaluation summary),
    a row per group; with ``label``, a first column names each benchmark by its key."""
    first = [label] if label else []
    lines = ["| " + " | ".join([*first, "digits", *HEADER]) + " |", "|---" * (len(HEADER) + 1 + len(first)) + "|"]
    for name, b in benchmarks.items():
        lines += ["| " + " | ".join([*([name] if label else []), *row]) + " |" for row in benchmark_cells(b)]
    return lines


def _percent(share: float | None) -> str:
    return "n/a" if share is None else f"{100 * share:.1f} %"
