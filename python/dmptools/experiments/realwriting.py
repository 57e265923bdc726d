"""The real-handwriting experiments (the project's, not the dissertation's): networks trained on
generated digits writing the held-out a-MNIST digits (``amnist-transfer``), and the natural
family's transfer of a digit classifier (``natural-transfer``)."""

from __future__ import annotations

import statistics

from dmptools.evaluation.realwriting import DIRECTION_NOTE, benchmark_table, direction_table
from dmptools.evaluation.refine import RefineSettings
from dmptools.experiments.chapter2 import (NET_TITLES, digits_step, evaluate_step, judge_step, smnist_step,
                                           table_2_2_run, train_step)
from dmptools.experiments.configs import Scale
from dmptools.experiments.runner import Step
from dmptools.experiments.sections import Section, pm

AMNIST_TEST = {"image_size": 40, "copies": 1, "split_fractions": [0.7, 0.15, 0.15]}  # originals in test
# The project's targets for real handwriting (issue 19), judged on the held-out digits
REAL_TARGETS = {"mean_px": 1.2, "digit_px": 2.0, "of_ceiling": 0.9, "over_template": 2.0}
# Issue 10's targets for the natural family's classifier (means over seeds)
TRANSFER_TARGET = 0.95


def natural_run(sc: Scale) -> list[Step]:
    """The project's recipe for real handwriting: the network trained on the natural family, one
    writing direction per look (docs/results.md: the rounds that led to it, and their seeds)."""
    net = sc.training.nets[-1]
    return [digits_step("natural-one-way", "s-mnist", style="natural", one_way=True, n_per_digit=sc.per_digit),
            train_step(f"train-{net}-trajectory-natural", "natural-one-way", sc, net, "trajectory")]


def amnist_test_step(ctx: dict) -> Step:
    """The benchmark's a-MNIST dataset: the held-out digits and the test 3s and 5s as originals."""
    return Step("amnist", "amnist", {"source": str(ctx["amnist"]), **AMNIST_TEST}, cost=1.0)


def natural_eval_step(sc: Scale) -> Step:
    """The natural-trained network on the real-handwriting benchmark."""
    return evaluate_step("eval-amnist-natural", natural_run(sc)[1].name, "@amnist/data.npz", sc)


def natural_refined_step(sc: Scale) -> Step:
    """The same with every movement refined on its image's ink (``eval --refine``), as ``eval predict``
    writes it."""
    return evaluate_step("eval-amnist-natural-refined", natural_run(sc)[1].name, "@amnist/data.npz", sc,
                         refine=RefineSettings())


def amnist_steps(sc: Scale, ctx: dict, refined: bool = True) -> list[Step]:
    """The two networks on the benchmark: the s-MNIST one is Table 2.2's run (seed 0), shared;
    ``refined``: the natural one refined on the ink as well."""
    net = sc.training.nets[-1]
    return [smnist_step(sc), *([judge_step()] if sc.legible else []), table_2_2_run(sc, net, "trajectory"),
            *natural_run(sc),
            amnist_test_step(ctx), natural_eval_step(sc), *([natural_refined_step(sc)] if refined else []),
            evaluate_step("eval-amnist", f"train-{net}-trajectory", "@amnist/data.npz", sc)]


def _held_out(e: dict) -> dict:
    """The network's errors on the held-out digits of a benchmark evaluation."""
    return e["real_handwriting"]["groups"]["held-out"]["network"]


def real_targets(e: dict) -> dict[str, bool]:
    """Which of REAL_TARGETS an a-MNIST evaluation meets on the held-out digits (legibility against
    the human ceiling only where it was measured)."""
    g = e["real_handwriting"]["groups"]["held-out"]
    digits = {k: v["mean"] for k, v in e["errors"]["by_label"].items() if int(k) not in (3, 5)}
    out = {"mean": g["network"]["mean"] <= REAL_TARGETS["mean_px"],
           "every digit": max(digits.values()) <= REAL_TARGETS["digit_px"],
           "over template": g["baseline_over_network"] >= REAL_TARGETS["over_template"]}
    if g.get("legible_over_ceiling") is not None:
        out["of ceiling"] = g["legible_over_ceiling"] >= REAL_TARGETS["of_ceiling"]
    return out


def amnist_report(res: dict, sc: Scale, ctx: dict) -> Section:
    net = NET_TITLES[sc.training.nets[-1]]
    runs = {"natural": res["eval-amnist-natural"], "natural, refined on the ink": res["eval-amnist-natural-refined"],
            "s-MNIST": res["eval-amnist"]}
    lines = [f"{net} trained with the trajectory loss on generated digits only (the natural family, the project's "
             "recipe for real handwriting, and s-MNIST), writing real a-MNIST digits that no model was trained or "
             "tuned on: the held-out digits (0, 1, 2, 4, 6, 7, 8, 9) and the test share of the 3s and 5s, each "
             "against the person's own pen trajectory. The class template is the mean generated trajectory of the "
             "true digit placed on the image's ink box (it reads no shape); the human ceiling is the share of the "
             "people's own trajectories the legibility judge reads as their digit. \"Refined on the ink\" is the "
             "natural-trained network's movement fitted to its image's ink, keeping its start, direction and tau "
             "(`dmptools eval --refine`, what `dmptools eval predict` writes; docs/evaluation.md).", "",
             *benchmark_table({k: e["real_handwriting"] for k, e in runs.items()}, "network")]
    by = {k: e["errors"]["by_label"] for k, e in runs.items()}
    base = runs["natural"]["real_handwriting"]["baseline_by_label"]
    leg = {k: (e.get("legibility") or {}).get("by_label", {}) for k, e in runs.items()}
    lines += ["", "Per digit, DTW error in px (legible share, where measured):", "",
              "| digit | n | natural | natural, refined | s-MNIST | class template | human ceiling |",
              "|---|---|---|---|---|---|---|"]
    for k, x in by["natural"].items():
        cells = [f"{pm(by[r][k]['mean'], by[r][k]['std'])}" + (f" ({100 * leg[r][k]['predicted']:.0f} %)"
                                                                if k in leg[r] else "") for r in runs]
        ceiling = f"{100 * leg['natural'][k]['test']:.0f} %" if k in leg["natural"] else "n/a"
        lines.append(f"| {k} | {x['n']} | {' | '.join(cells)} | {base[k]:.3f} | {ceiling} |")
    met = {k: real_targets(runs[k]) for k in ("natural", "natural, refined on the ink")}
    lines += [""] + [f"Targets on the held-out digits ({k}): " + ", ".join(
        f"{t} {'met' if ok else 'not met'}" for t, ok in m.items()) + "." for k, m in met.items()]
    lines += [f"(The targets: {_targets_text()}.)"]
    refined = runs["natural, refined on the ink"]["real_handwriting"]
    if "direction_by_label" in refined:
        lines += ["", f"The refined movements by writing direction. {DIRECTION_NOTE}", "", *direction_table(refined)]
    lines += ["",
              "Real images with the person's trajectory (blue) and the natural-trained prediction (red):", "",
              "![a-MNIST overlay](steps/eval-amnist-natural/overlay.png)", "",
              "The same images, the prediction refined on the ink (red):", "",
              "![a-MNIST overlay, refined](steps/eval-amnist-natural-refined/overlay.png)"]
    return Section("\n".join(lines), all(met["natural, refined on the ink"].values()),
                   "natural-trained network, refined on the ink as `eval predict` writes, on the held-out real digits: "
                   + _targets_text() + " (the project's targets; not in the dissertation)")


def _targets_text() -> str:
    t = REAL_TARGETS
    return (f"mean DTW <= {t['mean_px']} px, no digit above {t['digit_px']} px, >= {t['over_template']:.0f}x better "
            f"than the class template, legible >= {100 * t['of_ceiling']:.0f} % of the human ceiling")


def natural_steps(sc: Scale, ctx: dict) -> list[Step]:
    """Issue 10's experiment: the natural family against the s-MNIST family on real handwriting."""
    steps = amnist_steps(sc, ctx, refined=False)  # its report reads the networks alone
    t = sc.transfer
    for style in ("s-mnist", "natural"):
        steps += [Step(f"classifier-transfer-{style}-{seed}", "classifier-transfer", {
            "style": style, "amnist": str(ctx["amnist"]), "n_per_digit": t.per_digit, "seed": seed},
            cost=0.5 * t.per_digit / 200) for seed in t.seeds]
    return steps


def _percent(values: list[float]) -> str:
    """Mean ± standard deviation in percent (the mean alone for one value)."""
    m = 100 * statistics.fmean(values)
    return f"{m:.1f} %" if len(values) == 1 else f"{pm(m, 100 * statistics.stdev(values), 1)} %"


def natural_report(res: dict, sc: Scale, ctx: dict) -> Section:
    seeds = sc.transfer.seeds
    c = {s: [res[f"classifier-transfer-{s}-{k}"] for k in seeds] for s in ("s-mnist", "natural")}
    lines = ["The digit classifier (2.4.2; 5 epochs, SGD lr 0.05, momentum 0.9) trained on "
             f"{c['natural'][0]['train_images']:,} generated digits of each family, read on the real a-MNIST 3s and "
             "5s (the digits a generator may be tuned on) and on generated s-MNIST test digits; "
             + (f"mean ± standard deviation over seeds {', '.join(map(str, seeds))} (data and classifier):"
                if len(seeds) > 1 else f"seed {seeds[0]}:"), "",
             "| trained on | a-MNIST 3 | a-MNIST 5 | a-MNIST 3 and 5 | s-MNIST test |", "|---|---|---|---|---|"]
    for style, runs in c.items():
        lines.append(f"| {style} | " + " | ".join(_percent([x[k] for x in runs]) for k in
                                                 ("amnist_3", "amnist_5", "amnist_3_5", "smnist_test")) + " |")
    if len(seeds) > 1:
        lines += ["", "a-MNIST 3 and 5 per seed: " + "; ".join(
            f"{style} " + ", ".join(f"{100 * x['amnist_3_5']:.1f}" for x in runs) + " %" for style, runs in c.items())]
    natural_35 = statistics.fmean(x["amnist_3_5"] for x in c["natural"])
    e = {"s-mnist": res["eval-amnist"], "natural": res["eval-amnist-natural"]}
    net = NET_TITLES[sc.training.nets[-1]]
    lines += ["", f"{net} trained with the trajectory loss on each family, writing the held-out real a-MNIST digits "
              "(0, 1, 2, 4, 6, 7, 8, 9; never used for training or tuning; the amnist-transfer section has the "
              "whole benchmark):", "", "| trained on | DTW error, px |", "|---|---|"]
    for style, x in e.items():
        o = _held_out(x)
        lines.append(f"| {style} | {pm(o['mean'], o['std'])} |")
    lines += ["", "Real images, the person's trajectory (blue) and the natural-trained prediction (red):", "",
              "![natural-trained on a-MNIST](steps/eval-amnist-natural/overlay.png)"]
    natural_smnist = statistics.fmean(x["smnist_test"] for x in c["natural"])  # it contains the old shapes
    held = (natural_35 >= TRANSFER_TARGET and natural_smnist >= TRANSFER_TARGET and
            _held_out(e["natural"])["mean"] < _held_out(e["s-mnist"])["mean"])
    return Section("\n".join(lines), held, "natural-trained: >= 95 % of real 3s and 5s and of generated s-MNIST "
                   "digits read correctly (means over seeds), and real digits written closer than s-MNIST-trained "
                   "(issue 10's targets)")
