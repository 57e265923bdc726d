"""Chapter 2's experiments (Tables 2.1-2.5, and Table 2.2's a-MNIST column as a 2 x 2): for each,
the steps it needs at a scale (datasets, runs, evaluations), its cells, the checks of the
dissertation's claims on them, and its section of the report.

Steps of the same name are shared between experiments (one s-MNIST dataset, the runs of Table
2.2 that Table 2.1 reads), so their definitions must agree; ``runner.order`` checks that they do.
Each table's cells are built from this run (``*_cells``) or from the dissertation's numbers
(``published_*``), and the same ``*_checks`` judge both.
"""

from __future__ import annotations

import statistics
from typing import TYPE_CHECKING

from dmptools.digits.amnist import COPIES
from dmptools.evaluation.stats import format_p, paired_t_test, two_way_anova
from dmptools.experiments import published as pub
from dmptools.experiments import verdicts as v
from dmptools.experiments.configs import Scale
from dmptools.experiments.runner import Step
from dmptools.experiments.sections import Section, pm, run_sample, section, seed_suffix
from dmptools.experiments.verdicts import Sample, Verdict
from dmptools.training.config import TrainConfig

if TYPE_CHECKING:
    from dmptools.evaluation.refine import RefineSettings

NET_TITLES = {"imednet": "IMEDNet", "cimednet": "CIMEDNet"}
DATASETS_2_2 = {"smnist": "s-MNIST", "amnist35": "a-MNIST (3, 5)"}
COST = {"imednet": 1.4, "cimednet-fc": 0.75, "cimednet": 1.0, "cimednet-plus": 0.75, "vimednet": 1.25}


def _share(legibility: dict | None) -> str:
    """The share of predicted paths read as their digit, or n/a where legibility was not measured."""
    return f"{100 * legibility['predicted']:.1f} %" if legibility else "n/a"


def digits_step(name: str, variant: str, **settings) -> Step:
    n = settings.get("n_per_digit", 2000) * len(settings.get("digits", range(10)))
    size = settings.get("background") or 40
    return Step(name, "digits", {"variant": variant, "settings": settings}, cost=n / 10000 * (size / 40) ** 2)


def smnist_step(sc: Scale) -> Step:
    return digits_step("smnist", "s-mnist", n_per_digit=sc.per_digit)


def train_step(name: str, data: str, sc: Scale, model: str, loss: str, head: str = "dmp",
               samples: int | None = None, image: int = 40, epochs: int | None = None, background: bool = False,
               **options) -> Step:
    """A training run of ``model`` on the dataset of step ``data``; physical losses are pretrained
    with the parameter loss for the scale's ``pretrain`` epochs (2.5.2), at most half of the run:
    the rest trains on the loss the table is about."""
    t = sc.training
    n_epochs = t.epochs if epochs is None else epochs
    pretrain = min(t.pretrain, n_epochs // 2) if loss in ("trajectory", "path") else 0
    cfg = TrainConfig(data=f"@{data}/data.npz", model=model, head=head, loss=loss, epochs=n_epochs,
                      pretrain_epochs=pretrain, patience=t.patience, threads=1, **options).to_dict()
    if not background:
        del cfg["target_frame"]  # no effect without a background: the step keeps its key (and its result)
    n = samples if samples is not None else 7 * sc.per_digit
    return Step(name, "train", cfg, cost=COST[model] * n * n_epochs / 2e5 * (image / 40) ** 2)


def judge_step() -> Step:
    from dmptools.evaluation.legibility import judge_settings

    return Step("legibility-judge", "judge", {"settings": judge_settings()}, cost=1.7)


def evaluate_step(name: str, run: str, data: str, sc: Scale, legible: bool | None = None, sizes=(),
                  refine: RefineSettings | None = None) -> Step:
    """``dmptools eval`` of the run's test split; ``refine``: every movement refined on its ink first."""
    legible = sc.legible if legible is None else legible
    # "rollout": each DMP over its own tau (the scoring rule: a change of it must redo every evaluation)
    cfg = {"run": f"@{run}/run", "data": data, "split": "test", "legible": legible, "sizes": list(sizes),
           "rollout": "whole"}
    if legible:
        cfg["judge"] = "@legibility-judge/judge.pt"
    if refine is not None:  # only then: the keys of the existing evaluations stay as they were
        cfg["refine"] = refine.to_dict()
    return Step(name, "evaluate", cfg, cost=0.5 + 0.1 * len(sizes) + (1.0 if refine is not None else 0.0))


def _seed_option(seed: int) -> dict:
    return {"seed": seed} if seed else {}


# ---------------------------------------------------------------- Table 2.2


def _datasets_2_2(sc: Scale, ctx: dict) -> list[str]:
    """s-MNIST, and the dissertation's a-MNIST (digits 3 and 5) where the scale has it and the data is there."""
    return ["smnist", *(["amnist35"] if sc.table_2_2.amnist_column and ctx.get("amnist") else [])]


def _suffix(data: str) -> str:
    return "" if data == "smnist" else f"-{data}"


def _evals_2_2(sc: Scale, net: str, loss: str, data: str) -> list[str]:
    return [f"eval-{net}-{loss}{_suffix(data)}{seed_suffix(s)}" for s in sc.table_2_2.seeds]


def table_2_2_run(sc: Scale, net: str, loss: str, data: str = "smnist", seed: int = 0) -> Step:
    """One training of Table 2.2 (others read the s-MNIST trajectory-loss run of seed 0)."""
    n = 7 * sc.per_digit if data == "smnist" else 7300
    return train_step(f"train-{net}-{loss}{_suffix(data)}{seed_suffix(seed)}", data, sc, net, loss, samples=n,
                      **_seed_option(seed))


def table_2_2_steps(sc: Scale, ctx: dict) -> list[Step]:
    steps = [smnist_step(sc), *([judge_step()] if sc.legible else [])]
    for data in _datasets_2_2(sc, ctx):
        if data == "amnist35":
            steps.append(amnist35_step(ctx, "source", "human"))
        for net in sc.training.nets:
            runs = []
            for loss in ("parameter", "trajectory"):
                for seed in sc.table_2_2.seeds:
                    run = table_2_2_run(sc, net, loss, data, seed)
                    if seed == 0:
                        runs.append(f"@{run.name}/run")
                    steps += [run, evaluate_step(run.name.replace("train-", "eval-", 1), run.name,
                                                 f"@{data}/data.npz", sc, legible=sc.legible and data == "smnist")]
            steps.append(Step(f"compare-{net}{_suffix(data)}", "compare", {
                "runs": runs, "data": f"@{data}/data.npz",
                "names": ["parameter loss (2.35)", "trajectory loss (2.36)"], "test": "paired"}, cost=0.5))
    return steps


def table_2_2_cells(res: dict, sc: Scale, ctx: dict) -> dict[tuple, Sample]:
    return {(data, net, loss): run_sample(res, ctx, _evals_2_2(sc, net, loss, data), f"{data} test",
                                          copies=COPIES if data == "amnist35" else 1)
            for data in _datasets_2_2(sc, ctx) for net in sc.training.nets for loss in ("parameter", "trajectory")}


def published_2_2() -> dict[tuple, Sample]:
    return {(data, net, loss): Sample.summary(*cells[i], pub.N_TEST_DIGITS)
            for data, nets in pub.TABLE_2_2.items() for net, cells in nets.items()
            for i, loss in enumerate(("parameter", "trajectory"))}


def table_2_2_checks(cells: dict[tuple, Sample]) -> list[Verdict]:
    pairs = sorted({(d, n) for d, n, _ in cells}, key=lambda k: (list(DATASETS_2_2).index(k[0]), k[1]))
    return [v.less(cells[d, n, "trajectory"], cells[d, n, "parameter"],
                   f"{DATASETS_2_2[d]}, {NET_TITLES[n]}: the trajectory loss (2.36) beats the parameter loss (2.35)")
            for d, n in pairs]


def table_2_2_report(res: dict, sc: Scale, ctx: dict) -> Section:
    seeds = sc.table_2_2.seeds
    over = (f"mean ± sd over training seeds {', '.join(map(str, seeds))} of each run's mean" if len(seeds) > 1
            else "mean ± sd over the test digits of one run")
    lines = [f"DTW error, px: {over}; the dissertation's is mean ± sd over its 3,000 test digits.", "",
             "| data | network | loss | DTW error, px (dmptools) | dissertation | legible (predicted) |",
             "|---|---|---|---|---|---|"]
    cells = table_2_2_cells(res, sc, ctx)
    for data in _datasets_2_2(sc, ctx):
        for net in sc.training.nets:
            published = pub.TABLE_2_2[data][net]
            for i, loss in enumerate(("parameter", "trajectory")):
                c = cells[data, net, loss]
                e = res[_evals_2_2(sc, net, loss, data)[0]]
                lines.append(f"| {DATASETS_2_2[data]} | {NET_TITLES[net]} | {loss} loss "
                             f"({'2.35' if i == 0 else '2.36'}) | {pm(c.mean, c.sd)} | {pm(*published[i])} "
                             f"| {_share(e.get('legibility'))} |")
            t = res[f"compare-{net}{_suffix(data)}"]["test"]
            lines.append(f"| {DATASETS_2_2[data]} | {NET_TITLES[net]} | t-test, seed 0 | "
                         f"{_t_text(t)} | t(5998) = {published[2]:.2f}, p < 0.001 (two-sample) | |")
    net = sc.training.nets[-1]
    lines += ["", f"s-MNIST test trajectories blue, {NET_TITLES[net]} with the trajectory loss red:", "",
              f"![overlay](steps/eval-{net}-trajectory/overlay.png)"]
    return section(lines, table_2_2_checks(cells), "the trajectory loss (2.36) beats the parameter loss (2.35)")


def _t_text(t: dict) -> str:
    kind = "paired" if t.get("paired") else "two-sample"
    return f"{kind} t({t['df']}) = {t['t']:.2f}, {format_p(t['p'])}"


# ---------------------------------------------------------------- Table 2.2 on a-MNIST, 2 x 2
# split by source image (dmptools) or by copy (the dissertation's samples), the people's timing or
# one common timing; CIMEDNet with both losses, a training seed each.
SPLITS_2_2 = {"source": "by source image", "copy": "by copy"}
TIMINGS_2_2 = {"human": "the people's timing", "common": "one common timing"}


def amnist35_step(ctx: dict, split_by: str, timing: str) -> Step:
    """The dissertation's a-MNIST (digits 3 and 5, every split augmented to 10 copies); the cell by
    source image with the people's timing is Table 2.2's own dataset."""
    cfg = {"source": str(ctx["amnist"]), "image_size": 40, "copies": COPIES,
           "split_fractions": [0.7, 0.15, 0.15], "train_digits_only": True}
    if (split_by, timing) == ("source", "human"):
        return Step("amnist35", "amnist", cfg, cost=1.0)
    return Step(f"amnist35-{split_by}-{timing}", "amnist", {**cfg, "split_by": split_by, "timing": timing}, cost=1.0)


def cell_runs(sc: Scale, data: str, loss: str) -> list[str]:
    """The evaluation steps of one cell and loss, a training seed each (seed 0 is Table 2.2's run)."""
    net = sc.training.nets[-1]
    return [f"eval-{net}-{loss}-{data}{seed_suffix(s)}" for s in sc.amnist_2x2.seeds]


def amnist_2x2_steps(sc: Scale, ctx: dict) -> list[Step]:
    net = sc.training.nets[-1]
    steps = []
    for split_by in SPLITS_2_2:
        for timing in TIMINGS_2_2:
            d = amnist35_step(ctx, split_by, timing)
            steps.append(d)
            for loss in ("parameter", "trajectory"):
                for seed, ev in zip(sc.amnist_2x2.seeds, cell_runs(sc, d.name, loss)):
                    run = ev.replace("eval-", "train-", 1)
                    steps += [train_step(run, d.name, sc, net, loss, samples=7300, **_seed_option(seed)),
                              evaluate_step(ev, run, f"@{d.name}/data.npz", sc, legible=False)]
    return steps


def amnist_2x2_report(res: dict, sc: Scale, ctx: dict) -> Section:
    net = NET_TITLES[sc.training.nets[-1]]
    seeds = sc.amnist_2x2.seeds
    lines = [f"{net} on the dissertation's a-MNIST (digits 3 and 5, 10 copies of each image), the same "
             f"data for both losses and training seeds {', '.join(map(str, seeds))} per cell. DTW error on each "
             "cell's own test split, mean ± standard deviation over the seeds' means; the difference is trajectory "
             "minus parameter loss (negative: the trajectory loss wins), tested paired by seed:", "",
             "| split | timing | parameter loss (2.35) | trajectory loss (2.36) | difference | paired t-test |",
             "|---|---|---|---|---|---|"]
    diffs, fa, fb, cells = [], [], [], {}
    sd = lambda x: statistics.stdev(x) if len(x) > 1 else 0.0
    for split_by, split_name in SPLITS_2_2.items():
        for timing, timing_name in TIMINGS_2_2.items():
            data = amnist35_step(ctx, split_by, timing).name
            m = {loss: [res[k]["errors"]["overall"]["mean"] for k in cell_runs(sc, data, loss)]
                 for loss in ("parameter", "trajectory")}
            d = [t - p for p, t in zip(m["parameter"], m["trajectory"])]
            test = paired_t_test(m["trajectory"], m["parameter"]) if len(seeds) > 1 else None
            cells[split_by, timing] = (statistics.fmean(d), test)
            diffs += d
            fa += [split_by] * len(d)
            fb += [timing] * len(d)
            lines.append(f"| {split_name} | {timing_name} | " + " | ".join(
                pm(statistics.fmean(x), sd(x)) for x in (m["parameter"], m["trajectory"], d)) + " | " +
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
        if not t["p"] < 0.05:  # nan (no difference at all) included
            return "no significant difference (a tendency at most)"
        return "the trajectory loss wins" if mean < 0 else "the parameter loss wins"

    out = ["; ".join(f"{SPLITS_2_2[c[0]]}, {TIMINGS_2_2[c[1]]}: {side(c)}" for c in cells) + "."]
    moved = [name for key, name in (("a", "the split"), ("b", "the timing")) if anova[key]["p"] < 0.05]
    out.append(("Factors that change the difference (p < 0.05): " + " and ".join(moved) + ".") if moved else
               "Neither factor changes the difference at p < 0.05.")
    if anova["interaction"]["p"] < 0.05:
        out.append("Their interaction does too (p < 0.05): the effect of one factor depends on the other.")
    return " ".join(out)


# ---------------------------------------------------------------- Table 2.1
# networks trained on noiseless s-MNIST with the parameter loss (2.35), tested on five datasets
# (2.5.4); "end-to-end" starts from random weights, "frozen" from a digit classifier's convolutions
# kept fixed.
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
CLAIMED_2_1 = ("s-mnist", "awgn-19.0", "awgn-9.5", "rc-awgn")  # CIMEDNet (End-to-End) in bold
DEVIATIONS_2_1 = (
    "Deviations that can move this table: the frozen convolutions come from a digit classifier trained on "
    "s-MNIST, the dissertation's on MNIST (not downloadable here); RC-AWGN halves the contrast about mid-grey "
    "([0, 1] -> [0.25, 0.75]: the paper turns grey) and adds AWGN at SNR 9.5 as 2.5.1.2 says, where the authors' "
    "generator keeps the paper black at SNR 12 (issue 20).")


def _run_2_1(key: str) -> str:
    """Runs shared with Table 2.2 where they are the same run."""
    return f"train-{key}-parameter" if key in ("imednet", "cimednet") else f"train21-{key}"


def table_2_1_steps(sc: Scale, ctx: dict) -> list[Step]:
    steps = [smnist_step(sc)]
    for n in NOISE_2_1:
        steps.append(digits_step(f"noise-{n}", n, n_per_digit=sc.table_2_1.noise_per_digit,
                                 split_fractions=[0.0, 0.0, 1.0], seed=1))
    for key, (_, model, options) in NETS_2_1.items():
        steps.append(train_step(_run_2_1(key), "smnist", sc, model, "parameter", **options))
        steps += [evaluate_step(f"eval21-{key}-{n}", _run_2_1(key), f"@noise-{n}/data.npz", sc, legible=False)
                  for n in NOISE_2_1]
    return steps


def table_2_1_cells(res: dict, sc: Scale, ctx: dict) -> dict[tuple, Sample]:
    return {(k, n): run_sample(res, ctx, [f"eval21-{k}-{n}"], f"noise-{n} test") for k in NETS_2_1 for n in NOISE_2_1}


def published_2_1() -> dict[tuple, Sample]:
    return {(k, n): Sample.summary(*pub.TABLE_2_1[k][i], pub.N_TEST_DIGITS) for k in NETS_2_1
            for i, n in enumerate(NOISE_2_1)}


def table_2_1_checks(cells: dict[tuple, Sample]) -> list[Verdict]:
    return [v.best(cells["cimednet", n], [cells[k, n] for k in NETS_2_1 if k != "cimednet"],
                   f"CIMEDNet (End-to-End) is the best on {NOISE_2_1[n]}") for n in CLAIMED_2_1]


def table_2_1_report(res: dict, sc: Scale, ctx: dict) -> Section:
    head = "| network | " + " | ".join(NOISE_2_1.values()) + " |"
    sep = "|---|" + "---|" * len(NOISE_2_1)
    cells = table_2_1_cells(res, sc, ctx)
    ours, published = [head, sep], [head, sep]
    for key, (title, _, _) in NETS_2_1.items():
        ours.append(f"| {title} | " + " | ".join(pm(cells[key, n].mean, cells[key, n].sd) for n in NOISE_2_1) + " |")
        published.append(f"| {title} | " + " | ".join(pm(*c) for c in pub.TABLE_2_1[key]) + " |")
    best = {n: min(NETS_2_1, key=lambda k: cells[k, n].mean) for n in NOISE_2_1}
    lines = ["Trained on noiseless s-MNIST with the parameter loss (2.35), one training each, tested on "
             f"{sc.table_2_1.noise_per_digit * 10} digits of each dataset (the same digits for every network: "
             "the tests are paired); DTW error, px.", "", "dmptools:", "", *ours, "", "Dissertation:", "", *published,
             "", "Lowest mean per dataset here: " + ", ".join(f"{NOISE_2_1[n]}: {NETS_2_1[k][0]}"
                                                            for n, k in best.items()) + ".", "", DEVIATIONS_2_1]
    return section(lines, table_2_1_checks(cells),
                   "CIMEDNet (End-to-End) is the best on s-MNIST, AWGN 19.0, AWGN 9.5 and RC-AWGN")


# ---------------------------------------------------------------- Table 2.3
# DMP and normalized AL-DMP losses on s-MNIST(0,6,8,9) and on its time-scaled VTS variant.
LOSSES_2_3 = [("dmp", "parameter", "DMP parameters loss function (2.35)"),
              ("dmp", "trajectory", "DMP trajectory loss function (2.36)"),
              ("aldmp", "parameter", "Normalized AL-DMP parameters loss function (2.59)"),
              ("aldmp", "path", "Normalized AL-DMP path loss function (2.60)")]
DIGITS_0689 = [0, 6, 8, 9]
UNAFFECTED = 1.5  # "not affected at all" by time scaling: the path loss's errors within this factor


def _name_2_3(net: str, head: str, loss: str, vts: bool, seed: int = 0) -> str:
    return f"train23-{net}-{head}-{loss}" + ("-vts" if vts else "") + seed_suffix(seed)


def _cells_2_3():
    """(head, loss, vts) of every run: no VTS run of the parameter losses ("/" in the dissertation:
    the parameters of time-scaled demonstrations are not compared)."""
    return [(h, loss, vts) for h, loss, _ in LOSSES_2_3 for vts in (False, True) if not (vts and loss == "parameter")]


def table_2_3_steps(sc: Scale, ctx: dict) -> list[Step]:
    n = sc.table_2_3.per_digit
    steps = [digits_step("s0689", "s-mnist", digits=DIGITS_0689, n_per_digit=n),
             digits_step("s0689-vts", "vts", digits=DIGITS_0689, n_per_digit=n)]
    for net in sc.training.nets:
        for head, loss, vts in _cells_2_3():
            for seed in sc.table_2_3.seeds:
                name, data = _name_2_3(net, head, loss, vts, seed), "s0689-vts" if vts else "s0689"
                steps += [train_step(name, data, sc, net, loss, head=head, samples=int(0.7 * 4 * n),
                                     **_seed_option(seed)),
                          evaluate_step(f"eval-{name[6:]}", name, f"@{data}/data.npz", sc, legible=False)]
        steps.append(Step(f"compare23-{net}", "compare", {
            "runs": [f"@{_name_2_3(net, h, loss, False)}/run" for h, loss, _ in LOSSES_2_3], "data": "@s0689/data.npz",
            "names": [t for _, _, t in LOSSES_2_3], "test": "paired"}, cost=1.0))
    return steps


def _key_2_3(head: str, loss: str) -> str:
    """A loss's key in the cells of Table 2.3 (the two parameter losses apart)."""
    return "al-parameter" if (head, loss) == ("aldmp", "parameter") else loss


def table_2_3_cells(res: dict, sc: Scale, ctx: dict) -> dict[tuple, Sample]:
    return {(net, _key_2_3(h, loss), vts): run_sample(res, ctx, [f"eval-{_name_2_3(net, h, loss, vts, s)[6:]}"
                                                                 for s in sc.table_2_3.seeds],
                                                      "s0689-vts test" if vts else "s0689 test")
            for net in sc.training.nets for h, loss, vts in _cells_2_3()}


def published_2_3() -> dict[tuple, Sample]:
    cells = {}
    for net, rows in pub.TABLE_2_3.items():
        for (h, loss, _), (plain, vts) in zip(LOSSES_2_3, rows):
            cells[net, _key_2_3(h, loss), False] = Sample.summary(*plain, pub.N_TEST_DIGITS)
            if vts:
                cells[net, _key_2_3(h, loss), True] = Sample.summary(*vts, pub.N_TEST_DIGITS)
    return cells


def table_2_3_checks(cells: dict[tuple, Sample]) -> list[Verdict]:
    out = []
    for net in dict.fromkeys(k[0] for k in cells):
        def c(loss: str, vts: bool = False, net: str = net) -> Sample:
            return cells[net, loss, vts]

        t = NET_TITLES[net]
        out += [v.best(c("path"), [c("parameter"), c("trajectory"), c("al-parameter")],
                       f"{t}: the AL-DMP path loss (2.60) is the best on s-MNIST(0,6,8,9)"),
                v.best(c("trajectory"), [c("parameter"), c("al-parameter")],
                       f"{t}: the DMP trajectory loss (2.36) is the second best"),
                v.less(c("path", True), c("trajectory", True),
                       f"{t}: with time scaling (VTS) the AL-DMP path loss beats the DMP trajectory loss"),
                v.within([c("path"), c("path", True)], UNAFFECTED,
                         f"{t}: time scaling does not affect the AL-DMP path loss")]
    return out


def table_2_3_report(res: dict, sc: Scale, ctx: dict) -> Section:
    lines = ["| network | loss | s-MNIST(0,6,8,9), px | VTS, px | dissertation | dissertation, VTS |",
             "|---|---|---|---|---|---|"]
    cells = table_2_3_cells(res, sc, ctx)
    tests = []
    for net in sc.training.nets:
        for i, (head, loss, title) in enumerate(LOSSES_2_3):
            shown = [pm(cells[net, _key_2_3(head, loss), vts].mean, cells[net, _key_2_3(head, loss), vts].sd)
                     if (net, _key_2_3(head, loss), vts) in cells else "/" for vts in (False, True)]
            published = [pm(*p) if p else "/" for p in pub.TABLE_2_3[net][i]]
            lines.append(f"| {NET_TITLES[net]} | {title} | {shown[0]} | {shown[1]} | {published[0]} | {published[1]} |")
        t = res[f"compare23-{net}"]["test"]
        tests.append(f"{NET_TITLES[net]}: F({t['df_between']}, {t['df_within']}) = {t['F']:.2f}, {format_p(t['p'])}")
    seeds = sc.table_2_3.seeds
    lines += ["", (f"Mean ± sd over training seeds {', '.join(map(str, seeds))}. " if len(seeds) > 1 else "")
              + "ANOVA over the four losses on s-MNIST(0,6,8,9), seed 0 (pairwise tests in the compare23 steps' "
              "compare.md): " + "; ".join(tests) + "."]
    return section(lines, table_2_3_checks(cells),
                   "the AL-DMP path loss (2.60) is the best, and it alone survives time scaling (VTS)")


# ---------------------------------------------------------------- Tables 2.4 and 2.5
# digits on 80 x 80 backgrounds, CIMEDNet+ and VIMEDNet trained at 80 x 80 and tested at every size;
# CIMEDNet trained and tested at each size of its own.
BLOCKS = {  # key: (title, digits, variant, head, loss)
    "t24": ("DMP trajectory loss (2.36), s-MNIST with background", None, "s-mnist", "dmp", "trajectory"),
    "t25-al": ("Normalized AL-DMP path loss (2.60), s-MNIST(0,6,8,9)-VTS with background", DIGITS_0689, "vts",
               "aldmp", "path"),
    "t25-dmp": ("DMP trajectory loss (2.36), s-MNIST(0,6,8,9) with background", DIGITS_0689, "s-mnist", "dmp",
                "trajectory"),
    "t25-vts": ("DMP trajectory loss (2.36), s-MNIST(0,6,8,9)-VTS with background", DIGITS_0689, "vts", "dmp",
                "trajectory"),
}
MODELS_2_4 = ("cimednet-plus", "vimednet", "cimednet")
MODEL_TITLES = {"cimednet-plus": "CIMEDNet+", "vimednet": "VIMEDNet", "cimednet": "CIMEDNet"}
FLAT = 2.0      # the variable-input networks' error from 60 to 680 px within this factor of their best
DEGRADES = 2.0  # CIMEDNet's error at its largest size at least this many times that at its smallest


def _bg_data(digits, variant: str, size: int, sc: Scale) -> Step:
    tag = ("all" if digits is None else "0689") + ("-vts" if variant == "vts" else "")
    b = sc.backgrounds
    n = b.per_digit if digits is None else b.per_digit_0689
    settings = {"n_per_digit": n, "background": size, **({"digits": digits} if digits else {})}
    return digits_step(f"bg{size}-{tag}", variant, **settings)


def _block_steps(key: str, sc: Scale) -> list[Step]:
    _, digits, variant, head, loss = BLOCKS[key]
    b = sc.backgrounds
    n_train = int(0.7 * (b.per_digit * 10 if digits is None else b.per_digit_0689 * 4))
    steps = []
    for model in ("cimednet-plus", "vimednet"):
        data = _bg_data(digits, variant, 80, sc)
        run = f"train-{key}-{model}"
        steps += [data, train_step(run, data.name, sc, model, loss, head=head, samples=n_train, image=80,
                                   epochs=b.epochs, background=True),
                  evaluate_step(f"eval-{key}-{model}", run, f"@{data.name}/data.npz", sc, legible=False,
                                sizes=b.eval_sizes)]
    for size in b.cimednet_sizes:
        data = _bg_data(digits, variant, size, sc)
        run = f"train-{key}-cimednet-{size}"
        steps += [data, train_step(run, data.name, sc, "cimednet", loss, head=head, samples=n_train, image=size,
                                   epochs=b.epochs, background=True),
                  evaluate_step(f"eval-{key}-cimednet-{size}", run, f"@{data.name}/data.npz", sc, legible=False)]
    return steps


def block_cells(key: str, res: dict, sc: Scale, ctx: dict) -> dict[tuple, Sample]:
    """(block, model, size) -> cell; the variable-input networks at every size on the same test
    digits (paired), CIMEDNet on the test digits of its own size."""
    _, digits, variant, _, _ = BLOCKS[key]
    data80 = _bg_data(digits, variant, 80, sc).name
    cells = {(key, m, s): run_sample(res, ctx, [f"eval-{key}-{m}"], f"{data80} test", size=s)
             for m in ("cimednet-plus", "vimednet") for s in sc.backgrounds.eval_sizes}
    cells.update({(key, "cimednet", s): run_sample(res, ctx, [f"eval-{key}-cimednet-{s}"],
                                                   f"{_bg_data(digits, variant, s, sc).name} test")
                  for s in sc.backgrounds.cimednet_sizes})
    return cells


def published_2_4_2_5() -> dict[tuple, Sample]:
    return {(key, m, size): Sample.summary(*c, pub.N_TEST_DIGITS) for key, rows in pub.TABLES_2_4_2_5.items()
            for size, row in rows.items() for m, c in zip(MODELS_2_4, row) if c is not None}


def _sizes(cells: dict[tuple, Sample], key: str, model: str) -> list[Sample]:
    return [cells[k] for k in sorted((k for k in cells if k[0] == key and k[1] == model), key=lambda k: k[2])]


def block_checks(key: str, cells: dict[tuple, Sample], magnitude: bool) -> list[Verdict]:
    """VIMEDNet beats CIMEDNet+ at every size (by an order of magnitude where ``magnitude``), both
    hold their error over the sizes, CIMEDNet's grows with the size."""
    sizes = sorted(k[2] for k in cells if k[0] == key and k[1] == "vimednet")
    out = []
    for s in sizes:
        a, b = cells[key, "vimednet", s], cells[key, "cimednet-plus", s]
        if magnitude:
            out.append(v.times_less(a, b, v.ORDER_OF_MAGNITUDE, f"{key} {s} px: VIMEDNet about an order of "
                                    "magnitude better than CIMEDNet+"))
        else:
            out.append(v.less(a, b, f"{key} {s} px: VIMEDNet beats CIMEDNet+"))
    span = f"{sizes[0]} to {sizes[-1]} px" if sizes else "every size"
    for m in ("vimednet", "cimednet-plus"):
        out.append(v.within(_sizes(cells, key, m), FLAT, f"{key}: {MODEL_TITLES[m]}, trained at 80 px, holds its "
                            f"error from {span}"))
    out.append(v.grows(_sizes(cells, key, "cimednet"), DEGRADES, f"{key}: CIMEDNet, trained at each size, degrades "
                       "as the input grows"))
    return out


def table_2_4_checks(cells: dict[tuple, Sample]) -> list[Verdict]:
    return block_checks("t24", cells, magnitude=True)


def table_2_5_checks(cells: dict[tuple, Sample]) -> list[Verdict]:
    out = [c for key in ("t25-al", "t25-dmp", "t25-vts") for c in block_checks(key, cells, magnitude=False)]
    sizes = sorted(k[2] for k in cells if k[:2] == ("t25-al", "vimednet"))
    for m in ("vimednet", "cimednet-plus"):  # 2.5.7: "again by an order of magnitude better with normalized AL-DMPs"
        out += [v.times_less(cells["t25-al", m, s], cells["t25-vts", m, s], v.ORDER_OF_MAGNITUDE,
                             f"VTS {s} px, {MODEL_TITLES[m]}: the AL-DMP path loss an order of magnitude better "
                             "than the DMP trajectory loss") for s in sizes]
    for m in ("cimednet-plus", "cimednet"):  # "the results of CIMEDNet+ and CIMEDNet are better for normalized AL-DMPs"
        common = sorted(k[2] for k in cells if k[:2] == ("t25-al", m) and ("t25-dmp", m, k[2]) in cells)
        out += [v.less(cells["t25-al", m, s], cells["t25-dmp", m, s], f"{s} px, {MODEL_TITLES[m]}: the AL-DMP path "
                       "loss beats the DMP trajectory loss") for s in common]
    return out


def _block_table(key: str, cells: dict[tuple, Sample], sc: Scale) -> list[str]:
    lines = [f"**{BLOCKS[key][0]}**", "",
             "| size | CIMEDNet+ | VIMEDNet | CIMEDNet | dissertation: CIMEDNet+ | VIMEDNet | CIMEDNet |",
             "|---|---|---|---|---|---|---|"]
    for size in sc.backgrounds.eval_sizes:
        ours = [cells.get((key, m, size)) for m in MODELS_2_4]
        published = pub.TABLES_2_4_2_5[key][size]
        lines.append(f"| {size} x {size} | " + " | ".join(pm(c.mean, c.sd) if c else "/" for c in ours) + " | "
                     + " | ".join(pm(*x) if x else "/" for x in published) + " |")
    return lines


def table_2_4_steps(sc: Scale, ctx: dict) -> list[Step]:
    return _block_steps("t24", sc)


def table_2_4_report(res: dict, sc: Scale, ctx: dict) -> Section:
    cells = block_cells("t24", res, sc, ctx)
    lines = ["CIMEDNet+ and VIMEDNet trained on 40 x 40 digits pasted onto 80 x 80 backgrounds and tested "
             "on test backgrounds of every size; CIMEDNet trained and tested at each size; one training each. DTW "
             "error, px.", "", *_block_table("t24", cells, sc), "",
             "![VIMEDNet at every size](steps/eval-t24-vimednet/sizes.png)"]
    return section(lines, table_2_4_checks(cells), "VIMEDNet about an order of magnitude better than CIMEDNet+ at "
                   "every size; both flat over the sizes; CIMEDNet degrades with size")


def table_2_5_steps(sc: Scale, ctx: dict) -> list[Step]:
    return [s for key in ("t25-al", "t25-dmp", "t25-vts") for s in _block_steps(key, sc)]


def table_2_5_report(res: dict, sc: Scale, ctx: dict) -> Section:
    cells = {k: c for key in ("t25-al", "t25-dmp", "t25-vts") for k, c in block_cells(key, res, sc, ctx).items()}
    lines = [line for key in ("t25-al", "t25-dmp", "t25-vts") for line in (*_block_table(key, cells, sc), "")]
    lines.append("![VIMEDNet, AL-DMP path loss, every size](steps/eval-t25-al-vimednet/sizes.png)")
    return section(lines, table_2_5_checks(cells), "VIMEDNet beats CIMEDNet+ at every size; with time scaling the "
                   "AL-DMP path loss is an order of magnitude better than the DMP trajectory loss")
