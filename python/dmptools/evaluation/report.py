"""``dmptools eval``: evaluate a run on a dataset and write errors.csv, summary.json, report.md and
overlay.png into ``RUN/eval/<dataset name>/``; compare several runs with a t-test or ANOVA."""

from __future__ import annotations

import csv
import io
import json
import os
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from dmptools.digits.dataset import load_dataset
from dmptools.evaluation import figures, legibility, realwriting
from dmptools.evaluation.evaluate import Evaluation, EvaluationError, evaluate
from dmptools.evaluation.refine import RefineSettings
from dmptools.evaluation.stats import anova_tukey, format_p, paired_t_test, repeated_anova, summarize, t_test
from dmptools.fileio import file_sha256, output_dir, write_atomic
from dmptools.parallel import check_parallel
from dmptools.training.run import load_run


def errors_csv(ev: Evaluation, size: int | None = None, baseline: np.ndarray | None = None,
               backwards: np.ndarray | None = None) -> str:
    """One row per sample; ``baseline``: the class template's error on it as well, ``backwards``:
    the error of the movement run backwards (a-MNIST)."""
    extra = [(name, v) for name, v in (("template_dtw_error_px", baseline), ("reversed_dtw_error_px", backwards))
             if v is not None]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow((["size"] if size is not None else []) + ["index", "label", "dtw_error_px"] + [n for n, _ in extra])
    for i, (j, label, e) in enumerate(zip(ev.index, ev.labels, ev.errors)):
        w.writerow(([size] if size is not None else []) + [int(j), int(label), f"{e:.6f}"]
                   + [f"{v[i]:.6f}" for _, v in extra])
    return buf.getvalue()


def _pm(s: dict) -> str:
    return f"{s['mean']:.3f} ± {s['std']:.3f}"


def overlay(ev: Evaluation, per_label: int = 4, tile: int = 160) -> np.ndarray:
    """A grid: one row per digit, the first ``per_label`` samples, test path blue, predicted red."""
    rows = [[figures.overlay_tile(ev.images[i], *ev.drawn(i), tile) for i in pos]
            for pos in figures.pick_per_label(ev.labels, per_label)]
    return figures.grid(rows)


def evaluate_run(run_dir: str | os.PathLike, data_path: str | os.PathLike, split: str = "test",
                 sizes: Sequence[int] = (), legible: bool = True, threads: int = 0,
                 progress: Callable[[int], None] | None = None, total: Callable[[int], None] | None = None,
                 out: str | os.PathLike | None = None, judge_cache: str | os.PathLike | None = None,
                 refined: RefineSettings | None = None) -> dict:
    """Evaluates the run on the dataset's ``split`` and writes ``out`` (default
    ``RUN/eval/<dataset stem>/``, ``RUN/eval/<dataset stem>-refined/`` with ``refined``).

    Returns the summary (also in summary.json). ``sizes``: the same test digits on test
    backgrounds of each size as well. ``total(n)`` announces the number of progress steps.
    ``judge_cache``: where the legibility judge is kept (default: beside ``out``). ``refined``:
    every movement fitted to its image's ink first (:mod:`dmptools.evaluation.refine`).
    """
    check_parallel("threads", threads, EvaluationError, zero_ok=True)
    if refined is not None and sizes:
        raise EvaluationError("refinement reads the ink of plain digit images; evaluate --sizes without it")
    run = load_run(run_dir)
    data_path = Path(data_path)
    data = load_dataset(data_path)
    name = data_path.stem + ("-refined" if refined is not None else "")
    out = Path(out) if out is not None else Path(run_dir) / "eval" / name
    files = ("errors.csv", "sizes.csv", "sizes.png", "overlay.png", "summary.json", "report.md")
    with output_dir(out, EvaluationError, files) as out:
        return _evaluate_into(out, run, run_dir, data, data_path, split, sizes, legible, threads, progress, total,
                              judge_cache, refined)


def _evaluate_into(out, run, run_dir, data, data_path, split, sizes, legible, threads, progress, total,
                   judge_cache, refined) -> dict:
    n = len(data.indices(split))
    real = realwriting.is_benchmark(data.manifest) and split == "test"
    if total:
        total(n * (1 + len(sizes)) + (n if legible else 0) + (n if real else 0) + (n if refined else 0))
    ev = evaluate(run, data, split, threads=threads, progress=progress, refined=refined)
    summary = {"run": str(Path(run_dir).resolve()), "dataset": str(data_path.resolve()),
               "dataset_sha256": file_sha256(data_path), "split": split, "step_px": 0.2,
               "normalize": "lengths", "model": run.config["model"], "epoch": run.epoch,
               "errors": summarize(ev.errors, ev.labels)}
    if refined is not None:
        summary["refined"] = refined.to_dict()
    reads = None
    if legible:
        reads = _reads(ev, out, progress, judge_cache)
        summary["legibility"] = _legibility(ev, reads)
    baseline = backwards = None
    if real:
        baseline, margin = realwriting.baseline_errors(ev, threads)
        backwards = realwriting.reversed_errors(ev, threads)
        summary["real_handwriting"] = realwriting.benchmark(ev, baseline, margin, reads, backwards)
        if progress:
            progress(n)
    by_size = {}
    for size in sizes:
        e = evaluate(run, data, split, size=int(size), threads=threads, progress=progress)
        by_size[int(size)] = e
    if by_size:
        summary["sizes"] = {str(s): summarize(e.errors)["overall"] for s, e in by_size.items()}
    write_atomic(out / "errors.csv", errors_csv(ev, baseline=baseline, backwards=backwards))
    if by_size:
        write_atomic(out / "sizes.csv", "".join(errors_csv(e, s) if i == 0 else errors_csv(e, s).split("\n", 1)[1]
                                               for i, (s, e) in enumerate(by_size.items())))
        figures.write_png(figures.grid([[figures.overlay_tile(e.images[i], *e.drawn(i))
                                         for i in range(min(6, len(e.index)))] for e in by_size.values()]),
                          out / "sizes.png")
    figures.write_png(overlay(ev), out / "overlay.png")
    write_atomic(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    write_atomic(out / "report.md", report_md(summary))
    summary["out"] = str(out)
    return summary


def _reads(ev: Evaluation, out: Path, progress, cache=None) -> dict[str, np.ndarray]:
    """What the legibility judge reads in each predicted and each test path."""
    judge = legibility.legibility_judge(cache=cache or out.parent / "legibility-judge.pt")
    reads = {"predicted": legibility.read_as(judge, ev.predicted), "test": legibility.read_as(judge, ev.targets)}
    if progress:
        progress(len(ev.index))
    return reads


def _legibility(ev: Evaluation, reads: dict[str, np.ndarray]) -> dict:
    """Shares of predicted and of test paths read as their true digit, overall and per digit."""
    pred, true = reads["predicted"], reads["test"]
    per = {str(int(k)): {"predicted": float((pred[ev.labels == k] == k).mean()),
                         "test": float((true[ev.labels == k] == k).mean())} for k in np.unique(ev.labels)}
    return {"predicted": float((pred == ev.labels).mean()), "test": float((true == ev.labels).mean()),
            "by_label": per, "judge": legibility.judge_settings()}


def _refined_md(r: dict) -> str:
    return (" Each movement was refined on its image's ink before it was scored (`--refine`: "
            f"{r['iterations']} Adam steps of {r['lr']} on a chamfer distance to the pixels of at least "
            f"{r['ink_level']}, change penalty {r['penalty']}; docs/evaluation.md).")


def report_md(s: dict) -> str:
    m = s["model"]
    e = s["errors"]
    lines = [f"# Evaluation of {m['model']} ({m['head']} head) on {Path(s['dataset']).name}, split {s['split']}", "",
             f"Run `{s['run']}` (best epoch {s['epoch']}); DTW between the predicted and the test paths, both "
             f"resampled every ~{s['step_px']} px of arc length, accumulated cost / (n + m), in pixels."
             + (_refined_md(s["refined"]) if "refined" in s else ""), "",
             "| digit | n | DTW error, px (mean ± std) | median | max |" + (" legible, predicted | legible, test |"
                                                                             if "legibility" in s else ""),
             "|---|---|---|---|---|" + ("---|---|" if "legibility" in s else "")]
    leg = s.get("legibility", {})
    for k, v in e.get("by_label", {}).items():
        extra = (f" {100 * leg['by_label'][k]['predicted']:.1f} % | {100 * leg['by_label'][k]['test']:.1f} % |"
                 if leg else "")
        lines.append(f"| {k} | {v['n']} | {_pm(v)} | {v['median']:.3f} | {v['max']:.3f} |{extra}")
    o = e["overall"]
    extra = f" **{100 * leg['predicted']:.1f} %** | {100 * leg['test']:.1f} % |" if leg else ""
    lines.append(f"| **all** | {o['n']} | **{_pm(o)}** | {o['median']:.3f} | {o['max']:.3f} |{extra}")
    if leg:
        lines += ["", "Legibility: each path drawn as a scanned digit looks (MNIST's framing and pen) and read by a "
                  "digit classifier trained on generated digits only; the share read as its true digit, for the "
                  "predicted paths and for the test trajectories themselves (the ceiling)."]
    if "real_handwriting" in s:
        lines += ["", *realwriting.benchmark_md(s["real_handwriting"])]
    if "sizes" in s:
        lines += ["", "## Input sizes (test digits on test backgrounds)", "", "| size | DTW error, px |", "|---|---|"]
        lines += [f"| {k} x {k} | {_pm(v)} |" for k, v in s["sizes"].items()]
        lines += ["", "![sizes](sizes.png)"]
    lines += ["", "![overlay: test trajectory blue, predicted red](overlay.png)", ""]
    return "\n".join(lines)


def compare_runs(run_dirs: Sequence[str | os.PathLike], data_path: str | os.PathLike, split: str = "test",
                 out: str | os.PathLike | None = None, names: Sequence[str] | None = None, threads: int = 0,
                 progress: Callable[[int], None] | None = None, paired: bool = True) -> dict:
    """Errors of every run on the same samples, then a test: paired (the default, as the samples
    are the same) a paired t-test of two runs, or for three or more a repeated-measures ANOVA with
    Holm-corrected paired t-tests; ``paired=False`` the dissertation's two-sample t-test or
    one-way ANOVA with Tukey's HSD. Written as compare.md and compare.json into ``out``."""
    if len(run_dirs) < 2:
        raise EvaluationError("compare needs at least two runs")
    resolved = [Path(r).resolve() for r in run_dirs]
    twice = sorted({str(r) for r, p in zip(run_dirs, resolved) if resolved.count(p) > 1})
    if twice:
        raise EvaluationError(f"compare: {', '.join(twice)} given more than once; compare different runs")
    check_parallel("threads", threads, EvaluationError, zero_ok=True)
    data_path = Path(data_path)
    data = load_dataset(data_path)
    names = list(names) if names else [Path(r).name for r in run_dirs]
    if len(set(names)) != len(names):
        names = [str(r) for r in run_dirs]
    with output_dir(Path(out) if out is not None else Path(f"comparison-{data_path.stem}"), EvaluationError,
                     ("compare.json", "compare.md")) as out:
        errors = {}
        for name, r in zip(names, run_dirs):
            errors[name] = evaluate(load_run(r), data, split, threads=threads, progress=progress).errors
        if len(errors) == 2:
            a, b = names
            test = {**paired_t_test(errors[a], errors[b]), "paired": True} if paired else t_test(errors[a], errors[b])
        else:
            test = repeated_anova(errors) if paired else anova_tukey(errors)
        result = {"dataset": str(data_path.resolve()), "split": split, "runs": dict(zip(names, map(str, run_dirs))),
                  "errors": {k: summarize(v)["overall"] for k, v in errors.items()}, "test": test}
        write_atomic(out / "compare.json", json.dumps(result, indent=2) + "\n")
        write_atomic(out / "compare.md", compare_md(result))
    result["out"] = str(out)
    return result


def _cell(text: str) -> str:
    """A name as one Markdown table cell: a '|' escaped, line breaks as spaces."""
    return " ".join(str(text).split()).replace("|", "\\|")


def compare_md(r: dict) -> str:
    lines = [f"# Comparison on {_cell(Path(r['dataset']).name)}, split {r['split']}", "",
             "| run | n | DTW error, px (mean ± std) |", "|---|---|---|"]
    lines += [f"| {_cell(k)} | {v['n']} | {_pm(v)} |" for k, v in r["errors"].items()]
    t = r["test"]
    lines.append("")
    if "t" in t:
        kind = "Paired t-test (the same samples)" if t.get("paired") else "Two-sample t-test"
        lines.append(f"{kind}: t({t['df']}) = {t['t']:.2f}, {format_p(t['p'])}")
    elif "ci95" in t["pairs"][0]:
        lines += [f"One-way ANOVA: F({t['df_between']}, {t['df_within']}) = {t['F']:.2f}, {format_p(t['p'])}", "",
                  "| a | b | mean difference (a - b), px | 95 % interval | Tukey HSD |", "|---|---|---|---|---|"]
        lines += [f"| {_cell(p['a'])} | {_cell(p['b'])} | {p['mean_difference']:.3f} | [{p['ci95'][0]:.3f}, "
                  f"{p['ci95'][1]:.3f}] | {format_p(p['p'])} |" for p in t["pairs"]]
    else:
        lines += [f"Repeated-measures ANOVA (the same samples): F({t['df_between']}, {t['df_within']}) = "
                  f"{t['F']:.2f}, {format_p(t['p'])}", "",
                  "| a | b | mean difference (a - b), px | paired t | Holm-corrected |", "|---|---|---|---|---|"]
        lines += [f"| {_cell(p['a'])} | {_cell(p['b'])} | {p['mean_difference']:.3f} | t({p['df']}) = {p['t']:.2f} | "
                  f"{format_p(p['p'])} |" for p in t["pairs"]]
    return "\n".join(lines) + "\n"
