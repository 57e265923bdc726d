"""The dissertation's experiments, defined in one place: for each, the steps it needs at a scale
(datasets, runs, evaluations), the dissertation's numbers, and its section of the report.

Steps of the same name are shared between experiments (one s-MNIST dataset, one throwing
dataset), so their definitions must agree; ``runner.order`` checks that they do.
"""

from __future__ import annotations

import statistics
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from dmptools.evaluation.realwriting import HEADER, benchmark_cells
from dmptools.evaluation.stats import format_p, paired_t_test, two_way_anova
from dmptools.reproduce.runner import Step
from dmptools.training.config import TrainConfig

# Per scale: digits per class (s-MNIST, the noisy test sets, s-MNIST(0,6,8,9), the background sets),
# training epochs (physical losses pretrained with the parameter loss first, 2.5.2), the sizes of
# Tables 2.4 / 2.5, the throwing grid, autoencoder epochs, GPR grids, (RL sessions, rollouts) and
# (augmentation repetitions, additions).
SIZES = (60, 80, 120, 200, 360, 680)  # Tables 2.4 / 2.5
_CH3 = {"per_metre": 48, "ae_epochs": 500, "gpr": (10, 7), "rl": (15, 100), "augment": (20, 50)}
SCALES: dict[str, dict] = {
    "test": {"per_digit": 12, "epochs": 2, "pretrain": 1, "patience": 60, "nets": ("cimednet",), "legible": False,
             "noise_per_digit": 3, "per_digit_0689": 10, "bg_per_digit": 6, "bg_per_digit_0689": 10, "bg_epochs": 2,
             "cimednet_sizes": (60,), "eval_sizes": (60, 120), "transfer_per_digit": 20, "transfer_seeds": (0,),
             "per_metre": 4, "ae_epochs": 5, "gpr": (4, 3), "rl": (1, 3), "augment": (1, 3)},
    "demo": {"per_digit": 500, "epochs": 100, "pretrain": 50, "patience": 60, "nets": ("cimednet",), "legible": True,
             **_CH3},
    "reduced": {"per_digit": 1000, "epochs": 100, "pretrain": 50, "patience": 60, "nets": ("imednet", "cimednet"),
                "legible": True, "amnist_column": True, "noise_per_digit": 300, "per_digit_0689": 1000,
                "bg_per_digit": 500, "bg_per_digit_0689": 1000, "bg_epochs": 40, "cimednet_sizes": (60, 80),
                "eval_sizes": SIZES, "transfer_per_digit": 2000, "transfer_seeds": (0, 1, 2, 3, 4),
                "seeds_2_2": (0, 1, 2), **_CH3},
    "full": {"per_digit": 2000, "epochs": 1000, "pretrain": 100, "patience": 60, "nets": ("imednet", "cimednet"),
             "legible": True, "amnist_column": True, "noise_per_digit": 300, "per_digit_0689": 5000,
             "bg_per_digit": 2000, "bg_per_digit_0689": 5000, "bg_epochs": 1000, "cimednet_sizes": (60, 80, 120),
             "eval_sizes": SIZES, "transfer_per_digit": 2000, "transfer_seeds": (0, 1, 2, 3, 4),
             "seeds_2_2": (0, 1, 2), **_CH3},
}
PUBLIC_SCALES = ("demo", "reduced", "full")  # "test" is for the test suite only

NET_TITLES = {"imednet": "IMEDNet", "cimednet": "CIMEDNet"}
TABLE_2_2 = {  # per dataset: (parameter loss), (trajectory loss), t(5998)
    "smnist": {"imednet": ((0.215, 0.084), (0.134, 0.045), 46.83), "cimednet": ((0.194, 0.076), (0.131, 0.063), 35.37)},
    "amnist35": {"imednet": ((0.322, 0.137), (0.231, 0.104), 29.12),
                 "cimednet": ((0.389, 0.183), (0.319, 0.142), 17.82)},
}
DATASETS_2_2 = {"smnist": "s-MNIST", "amnist35": "a-MNIST (3, 5)"}


@dataclass(frozen=True)
class Section:
    """An experiment's part of the report: Markdown, and whether the dissertation's ordering held
    (None where it states none to check)."""

    markdown: str
    held: bool | None
    claim: str


@dataclass(frozen=True)
class Experiment:
    name: str
    title: str
    scales: tuple[str, ...]
    steps: Callable[[dict, dict], list[Step]]          # (scale settings, context) -> steps
    report: Callable[[dict, dict, dict], Section]      # (results, scale settings, context) -> section
    needs: str | None = None                           # a context entry without which it is skipped


def _pm(m: float, s: float, digits: int = 3) -> str:
    return f"{m:.{digits}f} ± {s:.{digits}f}"


def _share(legibility: dict | None) -> str:
    """The share of predicted paths read as their digit, or n/a where legibility was not measured."""
    return f"{100 * legibility['predicted']:.1f} %" if legibility else "n/a"


# ---------------------------------------------------------------- chapter 2: networks that write


def _digits(name: str, variant: str, **settings) -> Step:
    n = settings.get("n_per_digit", 2000) * len(settings.get("digits", range(10)))
    size = settings.get("background") or 40
    return Step(name, "digits", {"variant": variant, "settings": settings}, cost=n / 10000 * (size / 40) ** 2)


def _smnist(sc: dict) -> Step:
    return _digits("smnist", "s-mnist", n_per_digit=sc["per_digit"])


COST = {"imednet": 1.4, "cimednet-fc": 0.75, "cimednet": 1.0, "cimednet-plus": 0.75, "vimednet": 1.25}


def _train(name: str, data: str, sc: dict, model: str, loss: str, head: str = "dmp", samples: int | None = None,
           image: int = 40, epochs: str = "epochs", background: bool = False, **options) -> Step:
    """A training run of ``model`` on the dataset of step ``data``; physical losses are pretrained
    with the parameter loss for the scale's ``pretrain`` epochs (2.5.2), at most half of the run:
    the rest trains on the loss the table is about."""
    n_epochs = sc[epochs]
    pretrain = min(sc["pretrain"], n_epochs // 2) if loss in ("trajectory", "path") else 0
    cfg = TrainConfig(data=f"@{data}/data.npz", model=model, head=head, loss=loss, epochs=n_epochs,
                      pretrain_epochs=pretrain, patience=sc["patience"], threads=1, **options).to_dict()
    if not background:
        del cfg["target_frame"]  # no effect without a background: the step keeps its key (and its result)
    n = samples if samples is not None else 7 * sc["per_digit"]
    return Step(name, "train", cfg, cost=COST[model] * n * n_epochs / 2e5 * (image / 40) ** 2)


def _judge() -> Step:
    from dmptools.evaluation.legibility import judge_settings

    return Step("legibility-judge", "judge", {"settings": judge_settings()}, cost=1.7)


def _evaluate(name: str, run: str, data: str, sc: dict, legible: bool | None = None, sizes=()) -> Step:
    legible = sc["legible"] if legible is None else legible
    # "rollout": each DMP over its own tau (the scoring rule: a change of it must redo every evaluation)
    cfg = {"run": f"@{run}/run", "data": data, "split": "test", "legible": legible, "sizes": list(sizes),
           "rollout": "whole"}
    if legible:
        cfg["judge"] = "@legibility-judge/judge.pt"
    return Step(name, "evaluate", cfg, cost=0.5 + 0.1 * len(sizes))


def _datasets_2_2(sc: dict, ctx: dict) -> list[str]:
    """s-MNIST, and the dissertation's a-MNIST (digits 3 and 5) where the scale has it and the data is there."""
    return ["smnist", *(["amnist35"] if sc.get("amnist_column") and ctx.get("amnist") else [])]


def _suffix(data: str) -> str:
    return "" if data == "smnist" else f"-{data}"


def table_2_2_steps(sc: dict, ctx: dict) -> list[Step]:
    steps = [_smnist(sc), *([_judge()] if sc["legible"] else [])]
    for data in _datasets_2_2(sc, ctx):
        if data == "amnist35":
            steps.append(_amnist35(ctx, "source", "human"))
        n = 7 * sc["per_digit"] if data == "smnist" else 7300
        for net in sc["nets"]:
            runs = []
            for loss in ("parameter", "trajectory"):
                run = f"train-{net}-{loss}{_suffix(data)}"
                runs.append(f"@{run}/run")
                steps += [_train(run, data, sc, net, loss, samples=n),
                          _evaluate(f"eval-{net}-{loss}{_suffix(data)}", run, f"@{data}/data.npz", sc,
                                    legible=sc["legible"] and data == "smnist")]
            steps.append(Step(f"compare-{net}{_suffix(data)}", "compare", {
                "runs": runs, "data": f"@{data}/data.npz",
                "names": ["parameter loss (2.35)", "trajectory loss (2.36)"]}, cost=0.5))
    return steps


def table_2_2_report(res: dict, sc: dict, ctx: dict) -> Section:
    lines = ["| data | network | loss | DTW error, px (dmptools) | dissertation | legible (predicted) |",
             "|---|---|---|---|---|---|"]
    held = True
    for data in _datasets_2_2(sc, ctx):
        for net in sc["nets"]:
            pub = TABLE_2_2[data][net]
            for i, loss in enumerate(("parameter", "trajectory")):
                e = res[f"eval-{net}-{loss}{_suffix(data)}"]
                o = e["errors"]["overall"]
                lines.append(f"| {DATASETS_2_2[data]} | {NET_TITLES[net]} | {loss} loss "
                             f"({'2.35' if i == 0 else '2.36'}) | {_pm(o['mean'], o['std'])} | {_pm(*pub[i])} "
                             f"| {_share(e.get('legibility'))} |")
            c = res[f"compare-{net}{_suffix(data)}"]
            t = c["test"]
            lines.append(f"| {DATASETS_2_2[data]} | {NET_TITLES[net]} | t-test | t({t['df']}) = {t['t']:.2f}, "
                         f"{format_p(t['p'])} | t(5998) = {pub[2]:.2f}, p < 0.001 | |")
            a, b = (v["mean"] for v in c["errors"].values())
            held &= bool(b < a and t["p"] < 1e-3)
    fig = f"steps/eval-{sc['nets'][-1]}-trajectory/overlay.png"
    md = "\n".join([*lines, "", f"s-MNIST test trajectories blue, {NET_TITLES[sc['nets'][-1]]} with the trajectory "
                    "loss red:", "", f"![overlay]({fig})"])
    return Section(md, held, "the trajectory loss (2.36) beats the parameter loss (2.35), p < 0.001")


# Table 2.2's a-MNIST column, 2 x 2: split by source image (dmptools) or by copy (the dissertation's
# samples), the people's timing or one common timing; CIMEDNet with both losses, a training seed each.
SPLITS_2_2 = {"source": "by source image", "copy": "by copy"}
TIMINGS_2_2 = {"human": "the people's timing", "common": "one common timing"}


def _amnist35(ctx: dict, split_by: str, timing: str) -> Step:
    """The dissertation's a-MNIST (digits 3 and 5, every split augmented to 10 copies); the cell by
    source image with the people's timing is Table 2.2's own dataset."""
    cfg = {"source": str(ctx["amnist"]), "image_size": 40, "copies": 10, "split_fractions": [0.7, 0.15, 0.15],
           "train_digits_only": True}
    if (split_by, timing) == ("source", "human"):
        return Step("amnist35", "amnist", cfg, cost=1.0)
    return Step(f"amnist35-{split_by}-{timing}", "amnist", {**cfg, "split_by": split_by, "timing": timing}, cost=1.0)


def _cell_runs(sc: dict, data: str, loss: str) -> list[str]:
    """The evaluation steps of one cell and loss, a training seed each (seed 0 is Table 2.2's run)."""
    net = sc["nets"][-1]
    return [f"eval-{net}-{loss}-{data}" + (f"-seed{s}" if s else "") for s in sc["seeds_2_2"]]


def amnist_2x2_steps(sc: dict, ctx: dict) -> list[Step]:
    net = sc["nets"][-1]
    steps = []
    for split_by in SPLITS_2_2:
        for timing in TIMINGS_2_2:
            d = _amnist35(ctx, split_by, timing)
            steps.append(d)
            for loss in ("parameter", "trajectory"):
                for seed, ev in zip(sc["seeds_2_2"], _cell_runs(sc, d.name, loss)):
                    run = ev.replace("eval-", "train-", 1)
                    steps += [_train(run, d.name, sc, net, loss, samples=7300, **({"seed": seed} if seed else {})),
                              _evaluate(ev, run, f"@{d.name}/data.npz", sc, legible=False)]
    return steps


def amnist_2x2_report(res: dict, sc: dict, ctx: dict) -> Section:
    net = NET_TITLES[sc["nets"][-1]]
    seeds = sc["seeds_2_2"]
    lines = [f"{net} on the dissertation's a-MNIST (digits 3 and 5, 10 copies of each image), the same "
             f"data for both losses and training seeds {', '.join(map(str, seeds))} per cell. DTW error on each "
             "cell's own test split, mean ± standard deviation over the seeds' means; the difference is trajectory "
             "minus parameter loss (negative: the trajectory loss wins), tested paired by seed:", "",
             "| split | timing | parameter loss (2.35) | trajectory loss (2.36) | difference | paired t-test |",
             "|---|---|---|---|---|---|"]
    diffs, fa, fb, cells = [], [], [], {}
    for split_by, split_name in SPLITS_2_2.items():
        for timing, timing_name in TIMINGS_2_2.items():
            data = _amnist35(ctx, split_by, timing).name
            m = {loss: [res[k]["errors"]["overall"]["mean"] for k in _cell_runs(sc, data, loss)]
                 for loss in ("parameter", "trajectory")}
            d = [t - p for p, t in zip(m["parameter"], m["trajectory"])]
            test = paired_t_test(m["trajectory"], m["parameter"]) if len(seeds) > 1 else None
            cells[split_by, timing] = (statistics.fmean(d), test)
            diffs += d
            fa += [split_by] * len(d)
            fb += [timing] * len(d)
            sd = lambda v: statistics.stdev(v) if len(v) > 1 else 0.0
            lines.append(f"| {split_name} | {timing_name} | " + " | ".join(
                _pm(statistics.fmean(v), sd(v)) for v in (m["parameter"], m["trajectory"], d)) + " | " +
                (f"t({test['df']}) = {test['t']:.2f}, {format_p(test['p'])}" if test else "n/a") + " |")
    if len(seeds) > 1:
        a = two_way_anova(diffs, fa, fb)
        lines += ["", f"Two-way ANOVA of the difference (df error {a['df_error']}): split F({a['a']['df']}, "
                  f"{a['df_error']}) = {a['a']['F']:.2f}, {format_p(a['a']['p'])}; timing F({a['b']['df']}, "
                  f"{a['df_error']}) = {a['b']['F']:.2f}, {format_p(a['b']['p'])}; interaction "
                  f"F = {a['interaction']['F']:.2f}, {format_p(a['interaction']['p'])}.", "", _verdict_2x2(cells, a)]
    return Section("\n".join(lines), None, "which factor reverses Table 2.2's a-MNIST ordering (an explanation; "
                   "the dissertation states no claim to check)")


def _verdict_2x2(cells: dict, anova: dict) -> str:
    """Which cells the trajectory loss wins or loses with p < 0.05, and which factor moves the difference."""
    def side(c):
        mean, t = cells[c]
        if t["p"] >= 0.05:
            return "no significant difference (a tendency at most)"
        return "the trajectory loss wins" if mean < 0 else "the parameter loss wins"

    out = ["; ".join(f"{SPLITS_2_2[c[0]]}, {TIMINGS_2_2[c[1]]}: {side(c)}" for c in cells) + "."]
    moved = [name for key, name in (("a", "the split"), ("b", "the timing")) if anova[key]["p"] < 0.05]
    out.append(("Factors that change the difference (p < 0.05): " + " and ".join(moved) + ".") if moved else
               "Neither factor changes the difference at p < 0.05.")
    return " ".join(out)


AMNIST_TEST = {"image_size": 40, "copies": 1, "split_fractions": [0.7, 0.15, 0.15]}  # originals in test
# The project's targets for real handwriting (issue 19), judged on the held-out digits
REAL_TARGETS = {"mean_px": 1.2, "digit_px": 2.0, "of_ceiling": 0.9, "over_template": 2.0}


def _natural_run(sc: dict) -> list[Step]:
    """The project's recipe for real handwriting: the network trained on the natural family, one
    writing direction per look (docs/results.md: the rounds that led to it, and their seeds)."""
    net = sc["nets"][-1]
    return [_digits("natural-one-way", "s-mnist", style="natural", one_way=True, n_per_digit=sc["per_digit"]),
            _train(f"train-{net}-trajectory-natural", "natural-one-way", sc, net, "trajectory")]


def amnist_steps(sc: dict, ctx: dict) -> list[Step]:
    net = sc["nets"][-1]
    return [*table_2_2_steps(sc, ctx), *_natural_run(sc),
            Step("amnist", "amnist", {"source": str(ctx["amnist"]), **AMNIST_TEST}, cost=1.0),
            _evaluate("eval-amnist-natural", f"train-{net}-trajectory-natural", "@amnist/data.npz", sc),
            _evaluate("eval-amnist", f"train-{net}-trajectory", "@amnist/data.npz", sc)]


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


def amnist_report(res: dict, sc: dict, ctx: dict) -> Section:
    net = NET_TITLES[sc["nets"][-1]]
    runs = {"natural": res["eval-amnist-natural"], "s-MNIST": res["eval-amnist"]}
    lines = [f"{net} trained with the trajectory loss on generated digits only (the natural family, the project's "
             "recipe for real handwriting, and s-MNIST), writing real a-MNIST digits that no model was trained or "
             "tuned on: the held-out digits (0, 1, 2, 4, 6, 7, 8, 9) and the test share of the 3s and 5s, each "
             "against the person's own pen trajectory. The class template is the mean generated trajectory of the "
             "true digit placed on the image's ink box (it reads no shape); the human ceiling is the share of the "
             "people's own trajectories the legibility judge reads as their digit.", "",
             "| trained on | digits | " + " | ".join(HEADER) + " |", "|---" * (len(HEADER) + 2) + "|"]
    for name, e in runs.items():
        lines += ["| " + " | ".join([name, *row]) + " |" for row in benchmark_cells(e["real_handwriting"])]
    by = {k: e["errors"]["by_label"] for k, e in runs.items()}
    base = runs["natural"]["real_handwriting"]["baseline_by_label"]
    leg = {k: (e.get("legibility") or {}).get("by_label", {}) for k, e in runs.items()}
    lines += ["", "Per digit, DTW error in px (legible share, where measured):", "",
              "| digit | n | natural | s-MNIST | class template | human ceiling |", "|---|---|---|---|---|---|"]
    for k, v in by["natural"].items():
        cells = [f"{_pm(by[r][k]['mean'], by[r][k]['std'])}" + (f" ({100 * leg[r][k]['predicted']:.0f} %)"
                                                                 if k in leg[r] else "") for r in runs]
        ceiling = f"{100 * leg['natural'][k]['test']:.0f} %" if k in leg["natural"] else "n/a"
        lines.append(f"| {k} | {v['n']} | {' | '.join(cells)} | {base[k]:.3f} | {ceiling} |")
    met = real_targets(runs["natural"])
    lines += ["", "Targets on the held-out digits (natural-trained): " + ", ".join(
        f"{k} {'met' if ok else 'not met'}" for k, ok in met.items()) + f" ({_targets_text()}).", "",
              "Real images with the person's trajectory (blue) and the natural-trained prediction (red):", "",
              "![a-MNIST overlay](steps/eval-amnist-natural/overlay.png)"]
    return Section("\n".join(lines), all(met.values()), "natural-trained network on the held-out real digits: "
                   + _targets_text() + " (the project's targets; not in the dissertation)")


def _targets_text() -> str:
    t = REAL_TARGETS
    return (f"mean DTW <= {t['mean_px']} px, no digit above {t['digit_px']} px, >= {t['over_template']:.0f}x better "
            f"than the class template, legible >= {100 * t['of_ceiling']:.0f} % of the human ceiling")


def natural_steps(sc: dict, ctx: dict) -> list[Step]:
    """Issue 10's experiment: the natural family against the s-MNIST family on real handwriting."""
    steps = amnist_steps(sc, ctx)
    for style in ("s-mnist", "natural"):
        steps += [Step(f"classifier-transfer-{style}-{seed}", "classifier-transfer", {
            "style": style, "amnist": str(ctx["amnist"]), "n_per_digit": sc["transfer_per_digit"], "seed": seed},
            cost=0.5 * sc["transfer_per_digit"] / 200) for seed in sc["transfer_seeds"]]
    return steps


def _percent(values: list[float]) -> str:
    """Mean ± standard deviation in percent (the mean alone for one value)."""
    m = 100 * statistics.fmean(values)
    return f"{m:.1f} %" if len(values) == 1 else f"{_pm(m, 100 * statistics.stdev(values), 1)} %"


def natural_report(res: dict, sc: dict, ctx: dict) -> Section:
    seeds = sc["transfer_seeds"]
    c = {s: [res[f"classifier-transfer-{s}-{k}"] for k in seeds] for s in ("s-mnist", "natural")}
    lines = ["The digit classifier (2.4.2; 5 epochs, SGD lr 0.05, momentum 0.9) trained on "
             f"{c['natural'][0]['train_images']:,} generated digits of each family, read on the real a-MNIST 3s and "
             "5s (the digits a generator may be tuned on) and on generated s-MNIST test digits; "
             + (f"mean ± standard deviation over seeds {', '.join(map(str, seeds))} (data and classifier):"
                if len(seeds) > 1 else f"seed {seeds[0]}:"), "",
             "| trained on | a-MNIST 3 | a-MNIST 5 | a-MNIST 3 and 5 | s-MNIST test |", "|---|---|---|---|---|"]
    for style, runs in c.items():
        lines.append(f"| {style} | " + " | ".join(_percent([v[k] for v in runs]) for k in
                                                 ("amnist_3", "amnist_5", "amnist_3_5", "smnist_test")) + " |")
    if len(seeds) > 1:
        lines += ["", "a-MNIST 3 and 5 per seed: " + "; ".join(
            f"{style} " + ", ".join(f"{100 * v['amnist_3_5']:.1f}" for v in runs) + " %" for style, runs in c.items())]
    natural_35 = statistics.fmean(v["amnist_3_5"] for v in c["natural"])
    e = {"s-mnist": res["eval-amnist"], "natural": res["eval-amnist-natural"]}
    net = NET_TITLES[sc["nets"][-1]]
    lines += ["", f"{net} trained with the trajectory loss on each family, writing the held-out real a-MNIST digits "
              "(0, 1, 2, 4, 6, 7, 8, 9; never used for training or tuning; the amnist-transfer section has the "
              "whole benchmark):", "", "| trained on | DTW error, px |", "|---|---|"]
    for style, v in e.items():
        o = _held_out(v)
        lines.append(f"| {style} | {_pm(o['mean'], o['std'])} |")
    lines += ["", "Real images, the person's trajectory (blue) and the natural-trained prediction (red):", "",
              "![natural-trained on a-MNIST](steps/eval-amnist-natural/overlay.png)"]
    natural_smnist = statistics.fmean(v["smnist_test"] for v in c["natural"])  # it contains the old shapes
    held = (natural_35 >= 0.95 and natural_smnist >= 0.95 and
            _held_out(e["natural"])["mean"] < _held_out(e["s-mnist"])["mean"])
    return Section("\n".join(lines), held, "natural-trained: >= 95 % of real 3s and 5s and of generated s-MNIST "
                   "digits read correctly (means over seeds), and real digits written closer than s-MNIST-trained "
                   "(issue 10's targets)")


# Table 2.1: networks trained on noiseless s-MNIST with the parameter loss (2.35), tested on five
# datasets (2.5.4); "end-to-end" starts from random weights, "frozen" from a digit classifier's
# convolutions kept fixed.
NETS_2_1 = {  # key: (title, model, options)
    "imednet": ("IMEDNet (End-to-End)", "imednet", {}),
    "cimednet-fc-frozen": ("CIMEDNet - fully conv. enc. (Frozen Conv.)", "cimednet-fc",
                           {"conv_init": "classifier", "freeze_conv": True}),
    "cimednet-fc": ("CIMEDNet - fully conv. enc. (End-to-End)", "cimednet-fc", {}),
    "cimednet-frozen": ("CIMEDNet (Frozen Conv.)", "cimednet", {"conv_init": "classifier", "freeze_conv": True}),
    "cimednet": ("CIMEDNet (End-to-End)", "cimednet", {}),
}
NOISE_2_1 = {"s-mnist": "s-MNIST", "awgn-19.0": "AWGN 19.0-SNR", "awgn-9.5": "AWGN 9.5-SNR", "mb": "MB",
             "rc-awgn": "RC-AWGN"}
TABLE_2_1 = {
    "imednet": ((0.215, 0.083), (0.559, 0.198), (1.660, 0.597), (0.354, 0.146), (2.323, 0.765)),
    "cimednet-fc-frozen": ((0.354, 0.201), (0.605, 0.332), (1.789, 0.921), (0.465, 0.281), (2.320, 0.947)),
    "cimednet-fc": ((0.554, 0.420), (0.861, 0.532), (2.046, 0.937), (0.668, 0.488), (2.956, 1.072)),
    "cimednet-frozen": ((0.262, 0.103), (0.541, 0.200), (1.476, 0.546), (0.473, 0.245), (2.185, 0.756)),
    "cimednet": ((0.194, 0.076), (0.358, 0.139), (1.017, 0.447), (0.357, 0.124), (1.935, 0.657)),
}


def _run_2_1(key: str) -> str:
    """Runs shared with Table 2.2 where they are the same run."""
    return f"train-{key}-parameter" if key in ("imednet", "cimednet") else f"train21-{key}"


def table_2_1_steps(sc: dict, ctx: dict) -> list[Step]:
    steps = [_smnist(sc)]
    for v in NOISE_2_1:
        steps.append(_digits(f"noise-{v}", v, n_per_digit=sc["noise_per_digit"], split_fractions=[0.0, 0.0, 1.0],
                             seed=1))
    for key, (_, model, options) in NETS_2_1.items():
        steps.append(_train(_run_2_1(key), "smnist", sc, model, "parameter", **options))
        steps += [_evaluate(f"eval21-{key}-{v}", _run_2_1(key), f"@noise-{v}/data.npz", sc, legible=False)
                  for v in NOISE_2_1]
    return steps


def _cells(res: dict, keys: list[str]) -> list[str]:
    return [_pm(res[k]["errors"]["overall"]["mean"], res[k]["errors"]["overall"]["std"]) for k in keys]


def table_2_1_report(res: dict, sc: dict, ctx: dict) -> Section:
    head = "| network | " + " | ".join(NOISE_2_1.values()) + " |"
    sep = "|---|" + "---|" * len(NOISE_2_1)
    ours, pub = [head, sep], [head, sep]
    means = {}
    for key, (title, _, _) in NETS_2_1.items():
        ours.append(f"| {title} | " + " | ".join(_cells(res, [f"eval21-{key}-{v}" for v in NOISE_2_1])) + " |")
        pub.append(f"| {title} | " + " | ".join(_pm(*c) for c in TABLE_2_1[key]) + " |")
        means[key] = [res[f"eval21-{key}-{v}"]["errors"]["overall"]["mean"] for v in NOISE_2_1]
    best = {v: min(means, key=lambda k: means[k][i]) for i, v in enumerate(NOISE_2_1)}
    held = all(best[v] == "cimednet" for v in ("s-mnist", "awgn-19.0", "awgn-9.5", "rc-awgn"))
    md = "\n".join(["Trained on noiseless s-MNIST with the parameter loss (2.35), tested on "
                    f"{sc['noise_per_digit'] * 10} digits of each dataset; DTW error, px.", "", "dmptools:", "", *ours,
                    "", "Dissertation:", "", *pub, "", "Best per dataset here: " +
                    ", ".join(f"{NOISE_2_1[v]}: {NETS_2_1[k][0]}" for v, k in best.items()) + "."])
    return Section(md, held, "CIMEDNet (End-to-End) is the best on s-MNIST, AWGN 19.0, AWGN 9.5 and RC-AWGN")


# Table 2.3: DMP and normalized AL-DMP losses on s-MNIST(0,6,8,9) and on its time-scaled VTS variant.
LOSSES_2_3 = [("dmp", "parameter", "DMP parameters loss function (2.35)"),
              ("dmp", "trajectory", "DMP trajectory loss function (2.36)"),
              ("aldmp", "parameter", "Normalized AL-DMP parameters loss function (2.59)"),
              ("aldmp", "path", "Normalized AL-DMP path loss function (2.60)")]
TABLE_2_3 = {  # (s-MNIST(0,6,8,9), VTS or None) per loss, in LOSSES_2_3 order
    "imednet": [((0.116, 0.028), None), ((0.088, 0.016), (2.279, 0.486)), ((0.264, 0.074), None),
                ((0.059, 0.014), (0.059, 0.014))],
    "cimednet": [((0.116, 0.029), None), ((0.091, 0.020), (2.220, 0.516)), ((0.182, 0.087), None),
                 ((0.066, 0.017), (0.066, 0.017))],
}
DIGITS_0689 = [0, 6, 8, 9]


def _name_2_3(net: str, head: str, loss: str, vts: bool) -> str:
    return f"train23-{net}-{head}-{loss}" + ("-vts" if vts else "")


def table_2_3_steps(sc: dict, ctx: dict) -> list[Step]:
    n = sc["per_digit_0689"]
    steps = [_digits("s0689", "s-mnist", digits=DIGITS_0689, n_per_digit=n),
             _digits("s0689-vts", "vts", digits=DIGITS_0689, n_per_digit=n)]
    for net in sc["nets"]:
        for head, loss, _ in LOSSES_2_3:
            for vts in (False, True):
                if vts and loss == "parameter":
                    continue  # "/" in the dissertation: the parameters of time-scaled demos are not compared
                name, data = _name_2_3(net, head, loss, vts), "s0689-vts" if vts else "s0689"
                steps += [_train(name, data, sc, net, loss, head=head, samples=int(0.7 * 4 * n)),
                          _evaluate(f"eval-{name[6:]}", name, f"@{data}/data.npz", sc, legible=False)]
        steps.append(Step(f"compare23-{net}", "compare", {
            "runs": [f"@{_name_2_3(net, h, loss, False)}/run" for h, loss, _ in LOSSES_2_3], "data": "@s0689/data.npz",
            "names": [t for _, _, t in LOSSES_2_3]}, cost=1.0))
    return steps


def table_2_3_report(res: dict, sc: dict, ctx: dict) -> Section:
    lines = ["| network | loss | s-MNIST(0,6,8,9), px | VTS, px | dissertation | dissertation, VTS |",
             "|---|---|---|---|---|---|"]
    held = True
    tests = []
    for net in sc["nets"]:
        m = {}
        for i, (head, loss, title) in enumerate(LOSSES_2_3):
            cells = []
            for vts in (False, True):
                key = f"eval-{_name_2_3(net, head, loss, vts)[6:]}"
                if key in res:
                    o = res[key]["errors"]["overall"]
                    m[(loss, vts)] = o["mean"]
                    cells.append(_pm(o["mean"], o["std"]))
                else:
                    cells.append("/")
            pub = [_pm(*p) if p else "/" for p in TABLE_2_3[net][i]]
            lines.append(f"| {NET_TITLES[net]} | {title} | {cells[0]} | {cells[1]} | {pub[0]} | {pub[1]} |")
        held &= m[("path", False)] < min(v for (lo, vts), v in m.items() if not vts and lo != "path")
        held &= m[("path", True)] < m[("trajectory", True)]
        t = res[f"compare23-{net}"]["test"]
        tests.append(f"{NET_TITLES[net]}: F({t['df_between']}, {t['df_within']}) = {t['F']:.2f}, {format_p(t['p'])}")
    md = "\n".join([*lines, "", "One-way ANOVA over the four losses on s-MNIST(0,6,8,9) (Tukey's HSD per pair in "
                    "the compare23 steps' compare.md): " + "; ".join(tests) + "."])
    return Section(md, bool(held), "the AL-DMP path loss (2.60) is the best, and it alone survives time scaling (VTS)")


# Tables 2.4 and 2.5: digits on 80 x 80 backgrounds, CIMEDNet+ and VIMEDNet trained at 80 x 80 and
# tested at every size; CIMEDNet trained and tested at each size of its own.
BLOCKS = {  # key: (title, digits, variant, head, loss, published {size: (CIMEDNet+, VIMEDNet, CIMEDNet)})
    "t24": ("DMP trajectory loss (2.36), s-MNIST with background", None, "s-mnist", "dmp", "trajectory", {
        60: ((2.530, 1.414), (0.319, 0.109), (0.494, 0.189)), 80: ((2.528, 1.410), (0.287, 0.092), (4.004, 1.996)),
        120: ((2.529, 1.408), (0.277, 0.079), (4.930, 1.119)), 200: ((2.540, 1.414), (0.277, 0.087), None),
        360: ((2.533, 1.412), (0.280, 0.112), None), 680: ((2.535, 1.409), (0.281, 0.108), None)}),
    "t25-al": ("Normalized AL-DMP path loss (2.60), s-MNIST(0,6,8,9)-VTS with background", DIGITS_0689, "vts",
               "aldmp", "path", {
        60: ((0.223, 0.086), (0.146, 0.049), (0.247, 0.093)), 80: ((0.222, 0.086), (0.138, 0.043), (0.419, 0.164)),
        120: ((0.223, 0.087), (0.135, 0.041), (2.919, 2.239)), 200: ((0.225, 0.100), (0.136, 0.043), None),
        360: ((0.223, 0.084), (0.138, 0.050), None), 680: ((0.225, 0.088), (0.139, 0.049), None)}),
    "t25-dmp": ("DMP trajectory loss (2.36), s-MNIST(0,6,8,9) with background", DIGITS_0689, "s-mnist", "dmp",
                "trajectory", {
        60: ((1.561, 0.720), (0.149, 0.077), (0.477, 0.198)), 80: ((1.559, 0.718), (0.136, 0.074), (0.709, 0.261)),
        120: ((1.556, 0.720), (0.134, 0.061), (5.640, 1.042)), 200: ((1.568, 0.736), (0.139, 0.089), None),
        360: ((1.556, 0.717), (0.166, 0.162), None), 680: ((1.553, 0.714), (0.199, 0.215), None)}),
    "t25-vts": ("DMP trajectory loss (2.36), s-MNIST(0,6,8,9)-VTS with background", DIGITS_0689, "vts", "dmp",
                "trajectory", {
        60: ((3.086, 1.005), (2.398, 0.554), (2.223, 0.472)), 80: ((3.140, 1.027), (2.347, 0.496), (4.613, 1.761)),
        120: ((3.189, 1.046), (2.326, 0.483), (5.271, 1.018)), 200: ((3.260, 1.067), (2.325, 0.481), None),
        360: ((3.233, 1.041), (2.324, 0.475), None), 680: ((3.159, 1.044), (2.317, 0.474), None)}),
}


def _bg_data(digits, variant: str, size: int, sc: dict) -> Step:
    tag = ("all" if digits is None else "0689") + ("-vts" if variant == "vts" else "")
    n = sc["bg_per_digit"] if digits is None else sc["bg_per_digit_0689"]
    settings = {"n_per_digit": n, "background": size, **({"digits": digits} if digits else {})}
    return _digits(f"bg{size}-{tag}", variant, **settings)


def _block_steps(key: str, sc: dict) -> list[Step]:
    _, digits, variant, head, loss, _ = BLOCKS[key]
    n_train = int(0.7 * (sc["bg_per_digit"] * 10 if digits is None else sc["bg_per_digit_0689"] * 4))
    steps = []
    for model in ("cimednet-plus", "vimednet"):
        data = _bg_data(digits, variant, 80, sc)
        run = f"train-{key}-{model}"
        steps += [data, _train(run, data.name, sc, model, loss, head=head, samples=n_train, image=80,
                               epochs="bg_epochs", background=True),
                  _evaluate(f"eval-{key}-{model}", run, f"@{data.name}/data.npz", sc, legible=False,
                            sizes=sc["eval_sizes"])]
    for size in sc["cimednet_sizes"]:
        data = _bg_data(digits, variant, size, sc)
        run = f"train-{key}-cimednet-{size}"
        steps += [data, _train(run, data.name, sc, "cimednet", loss, head=head, samples=n_train, image=size,
                               epochs="bg_epochs", background=True),
                  _evaluate(f"eval-{key}-cimednet-{size}", run, f"@{data.name}/data.npz", sc, legible=False)]
    return steps


def _block_report(key: str, res: dict, sc: dict) -> tuple[list[str], bool]:
    title, _, _, _, _, pub = BLOCKS[key]
    lines = [f"**{title}**", "",
             "| size | CIMEDNet+ | VIMEDNet | CIMEDNet | dissertation: CIMEDNet+ | VIMEDNet | CIMEDNet |",
             "|---|---|---|---|---|---|---|"]
    held = True
    for size in sc["eval_sizes"]:
        cells = []
        for model in ("cimednet-plus", "vimednet"):
            s = res[f"eval-{key}-{model}"]["sizes"][str(size)]
            cells.append((s["mean"], s["std"]))
        c = res.get(f"eval-{key}-cimednet-{size}")
        cells.append((c["errors"]["overall"]["mean"], c["errors"]["overall"]["std"]) if c else None)
        held &= cells[1][0] < cells[0][0] and (cells[2] is None or cells[1][0] < cells[2][0])
        p = pub[size]
        lines.append(f"| {size} x {size} | " + " | ".join(_pm(*x) if x else "/" for x in cells) + " | "
                     + " | ".join(_pm(*x) if x else "/" for x in p) + " |")
    return lines, bool(held)


def table_2_4_steps(sc: dict, ctx: dict) -> list[Step]:
    return _block_steps("t24", sc)


def table_2_4_report(res: dict, sc: dict, ctx: dict) -> Section:
    lines, held = _block_report("t24", res, sc)
    md = "\n".join(["CIMEDNet+ and VIMEDNet trained on 40 x 40 digits pasted onto 80 x 80 backgrounds and tested "
                    "on test backgrounds of every size; CIMEDNet trained and tested at each size. DTW error, px.", "",
                    *lines, "", "![VIMEDNet at every size](steps/eval-t24-vimednet/sizes.png)"])
    return Section(md, held, "VIMEDNet is the best at every size")


def table_2_5_steps(sc: dict, ctx: dict) -> list[Step]:
    return [s for key in ("t25-al", "t25-dmp", "t25-vts") for s in _block_steps(key, sc)]


def table_2_5_report(res: dict, sc: dict, ctx: dict) -> Section:
    out, held = [], True
    for key in ("t25-al", "t25-dmp", "t25-vts"):
        lines, h = _block_report(key, res, sc)
        out += [*lines, ""]
        held &= h
    al = res["eval-t25-al-vimednet"]["sizes"]
    vts = res["eval-t25-vts-vimednet"]["sizes"]
    held &= all(al[str(s)]["mean"] < vts[str(s)]["mean"] for s in sc["eval_sizes"])
    md = "\n".join([*out, "![VIMEDNet, AL-DMP path loss, every size](steps/eval-t25-al-vimednet/sizes.png)"])
    return Section(md, bool(held), "VIMEDNet is the best at every size, and with time scaling (VTS) the AL-DMP "
                   "path loss beats the DMP trajectory loss")


# ---------------------------------------------------------------- chapter 3: throwing


def _throwing(sc: dict) -> list[Step]:
    return [Step("throwing", "throwing-data", {"per_metre": sc["per_metre"], "seed": 0}, cost=sc["per_metre"] / 64),
            Step("throwing-latent", "throwing-latent", {"data": "@throwing/data.npz", "epochs": sc["ae_epochs"],
                                                        "seed": 0}, cost=0.6)]


def table_3_1_steps(sc: dict, ctx: dict) -> list[Step]:
    return _throwing(sc)


def table_3_1_report(res: dict, sc: dict, ctx: dict) -> Section:
    from dmptools.throwing.experiments import NAMES

    t = res["throwing-latent"]["table_3_1"]
    lines = [f"{res['throwing']['throws']} executable throws of {res['throwing']['targets']} targets; "
             f"{t['ae-tanh']['n_test']} test throws.", "",
             "| latent space (3 dimensions) | joint error, rad (dmptools) | dissertation |", "|---|---|---|"]
    lines += [f"| {NAMES[k]} | {_pm(v['mean_rad'], v['std_rad'], 4)} | {_pm(*v['published'], 4)} |"
              for k, v in t.items()]
    lines += ["", "![latent space](steps/throwing-latent/latent.png)"]
    m = {k: v["mean_rad"] for k, v in t.items()}
    return Section("\n".join(lines), m["ae-tanh"] < m["ae-linear"] < m["pca"], "AE < linear AE < PCA")


def table_3_2_steps(sc: dict, ctx: dict) -> list[Step]:
    n_train, n_test = sc["gpr"]
    return [*_throwing(sc), Step("throwing-gpr", "throwing-gpr", {"latent": "@throwing-latent", "n_train": n_train,
                                                                  "n_test": n_test, "seed": 0}, cost=0.4)]


def table_3_2_report(res: dict, sc: dict, ctx: dict) -> Section:
    from dmptools.throwing.experiments import GPR_NAMES

    t = res["throwing-gpr"]["table_3_2"]
    n = sc["gpr"]
    lines = [f"GPR trained on {n[0]} x {n[0]} targets, tested on the {n[1]} x {n[1]} in between, every prediction "
             "thrown in MuJoCo.", "", "| space | throwing error, m (dmptools) | dissertation |", "|---|---|---|"]
    lines += [f"| {GPR_NAMES[k]} | {_pm(v['mean_m'], v['std_m'])} | {_pm(*v['published'])} |" for k, v in t.items()]
    lines += ["", "![GPR errors](steps/throwing-gpr/gpr.png)"]
    m = {k: v["mean_m"] for k, v in t.items()}
    return Section("\n".join(lines), m["ae-tanh"] < m["pca"] < m["dmp"], "AE < PCA < DMP")


def fig_3_10_steps(sc: dict, ctx: dict) -> list[Step]:
    runs, rollouts = sc["rl"]
    return [*_throwing(sc), Step("throwing-rl", "throwing-rl", {"data": "@throwing/data.npz",
                                                                "latent": "@throwing-latent", "runs": runs,
                                                                "max_rollouts": rollouts}, cost=0.25 * runs)]


def fig_3_10_report(res: dict, sc: dict, ctx: dict) -> Section:
    from dmptools.throwing.experiments import RL_NAMES

    s = res["throwing-rl"]["summary"]
    lines = [f"3 targets x {sc['rl'][0]} sessions per space, at most {sc['rl'][1]} rollouts each.", "",
             "| space | rollouts to the first hit | sessions that hit |", "|---|---|---|"]
    lines += [f"| {RL_NAMES[k]} | {_pm(v['rollouts_to_first_hit_mean'], v['std'], 1)} | {100 * v['hit_share']:.0f} % |"
              for k, v in s.items()]
    lines += ["", "![RL](steps/throwing-rl/rl.png)"]
    m = {k: v["rollouts_to_first_hit_mean"] for k, v in s.items()}
    return Section("\n".join(lines), m["ae-tanh"] < m["pca"] < m["dmp"], "AE < PCA < DMP (fewest rollouts)")


def fig_3_14_steps(sc: dict, ctx: dict) -> list[Step]:
    reps, additions = sc["augment"]
    return [*_throwing(sc), Step("throwing-augment", "throwing-augment", {
        "data": "@throwing/data.npz", "latent": "@throwing-latent", "repetitions": reps, "additions": additions},
        cost=reps * additions / 300)]


def fig_3_14_report(res: dict, sc: dict, ctx: dict) -> Section:
    from dmptools.throwing.experiments import RL_NAMES

    s = res["throwing-augment"]["summary"]
    tail = next(iter(s.values()))["last_n"]
    lines = [f"{sc['augment'][0]} repetitions per space, 4 initial throws, {sc['augment'][1]} added targets.", "",
             f"| space | mean miss, first 10 added, m | mean miss, last {tail}, m |", "|---|---|---|"]
    lines += [f"| {RL_NAMES[k]} | {v['first_10_mean_m']:.3f} | {v['last_mean_m']:.3f} |" for k, v in s.items()]
    lines += ["", "![augmentation](steps/throwing-augment/aug.png)"]
    m = {k: v["last_mean_m"] for k, v in s.items()}
    return Section("\n".join(lines), m["ae-tanh"] <= min(m.values()), "the AE space converges lowest")


ALL = ("demo", "reduced", "full", "test")
CH2 = ("reduced", "full", "test")
EXPERIMENTS: dict[str, Experiment] = {e.name: e for e in [
    Experiment("table-2.1", "Table 2.1: robustness of the architectures to noise", CH2, table_2_1_steps,
               table_2_1_report),
    Experiment("table-2.2", "Table 2.2: parameter loss vs trajectory loss on s-MNIST", ALL, table_2_2_steps,
               table_2_2_report),
    Experiment("table-2.3", "Table 2.3: DMP and normalized AL-DMP losses, with and without time scaling", CH2,
               table_2_3_steps, table_2_3_report),
    Experiment("table-2.4", "Table 2.4: input images of every size, DMP trajectory loss", CH2, table_2_4_steps,
               table_2_4_report),
    Experiment("table-2.5", "Table 2.5: input images of every size, normalized AL-DMPs and time scaling", CH2,
               table_2_5_steps, table_2_5_report),
    Experiment("table-2.2-amnist", "Table 2.2 on a-MNIST, 2 x 2: split by source image or by copy, the people's "
               "timing or one common timing", ("reduced", "full"), amnist_2x2_steps, amnist_2x2_report, needs="amnist"),
    Experiment("amnist-transfer", "Real handwriting: networks trained on generated digits write held-out a-MNIST "
               "digits", ALL, amnist_steps, amnist_report, needs="amnist"),
    Experiment("natural-transfer", "Natural-handwriting digits: training that transfers to real handwriting",
               ("reduced", "full", "test"), natural_steps, natural_report, needs="amnist"),
    Experiment("table-3.1", "Table 3.1: reproduction errors of the latent spaces", ALL, table_3_1_steps,
               table_3_1_report),
    Experiment("table-3.2", "Table 3.2: GPR throwing errors in the three spaces", ALL, table_3_2_steps,
               table_3_2_report),
    Experiment("fig-3.10", "Fig. 3.10: rollouts to the first hit in reinforcement learning",
               ("reduced", "full", "test"), fig_3_10_steps, fig_3_10_report),
    Experiment("fig-3.14", "Fig. 3.14: incremental dataset augmentation for GPR", ("reduced", "full", "test"),
               fig_3_14_steps, fig_3_14_report),
]}


def default_amnist() -> Path | None:
    """``../shared/data/amnist`` when it exists (where this project keeps the real digits)."""
    p = Path("..") / "shared" / "data" / "amnist"
    return p.resolve() if (p / "images.npz").is_file() else None
