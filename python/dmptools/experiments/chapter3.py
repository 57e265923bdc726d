"""Chapter 3's experiments (Tables 3.1, 3.2, Figs. 3.10, 3.14): the steps at a scale, one
replicate per latent-space training seed, the cells, the checks of the dissertation's claims, and
the report sections (each table drawn by the renderer that its .md file and the CLI use)."""

from __future__ import annotations

import csv
import math
import statistics
from dataclasses import asdict, replace
from pathlib import Path

from dmptools.experiments import published as pub
from dmptools.experiments import verdicts as v
from dmptools.experiments.configs import Scale
from dmptools.experiments.runner import Step
from dmptools.experiments.sections import Section, section, seed_suffix
from dmptools.experiments.throwing import (GP_MODEL_NAMES, GPR_NAMES, RL_NAMES, augment_table, first_mean,
                                          gpr_table, latent_table, rl_table)
from dmptools.experiments.verdicts import Sample, Verdict


def _throwing(sc: Scale) -> list[Step]:
    t = sc.throwing
    steps = [Step("throwing", "throwing-data", asdict(t), cost=t.per_metre / 64)]
    for s in sc.throwing_seeds:
        steps.append(Step(f"throwing-latent{seed_suffix(s)}", "throwing-latent",
                          {"data": "@throwing/data.npz", **asdict(replace(sc.latent, seed=s))}, cost=0.6))
    return steps


def _seeds_text(sc: Scale) -> str:
    seeds = sc.throwing_seeds
    return (f"Mean ± sd over latent-space seeds {', '.join(map(str, seeds))} (each a whole replicate)."
            if len(seeds) > 1 else "One latent-space seed.")


def _seed_sample(values: list[float], sc: Scale) -> Sample:
    return Sample.of(values, "seeds", pairs="seeds " + ",".join(map(str, sc.throwing_seeds)))


def _csv_columns(ctx: dict, step: str, file: str, columns: list[str]) -> dict[str, list[float]] | None:
    """Columns of a finished step's per-item CSV, or None where it is not at hand."""
    root = ctx.get("steps")
    if root is None:
        return None
    try:
        with open(Path(root) / step / file, newline="") as f:
            rows = list(csv.DictReader(f))
        return {c: [float(r[c]) for r in rows] for c in columns} if rows else None
    except (OSError, KeyError, ValueError):
        return None


def _mean_sd(values: list[float]) -> tuple[float, float]:
    return statistics.fmean(values), statistics.stdev(values) if len(values) > 1 else 0.0


def _table_cells(tables: list[dict], sc: Scale, ctx: dict, mean: str, std: str, step: str, file: str,
                 unit: str, pairs: str, suffix: str = "") -> dict[str, Sample]:
    """Per space: the seeds' means where there are several seeds, else the per-item errors of the
    one run's CSV (column ``error_<space><suffix>_<unit of the mean>``), else its summary."""
    names = list(tables[0])
    if len(tables) > 1:
        return {k: _seed_sample([t[k][mean] for t in tables], sc) for k in names}
    column = lambda k: f"error_{k}{suffix}_{mean.rsplit('_', 1)[1]}"
    cols = _csv_columns(ctx, step, file, [column(k) for k in names])
    if cols is None:
        return {k: Sample.summary(t[mean], t[std], t["n_test"], unit) for k, t in tables[0].items()}
    return {k: Sample.of(cols[column(k)], unit, pairs=pairs) for k in names}


def _shown(tables: list[dict], mean: str, std: str) -> dict:
    """The table to render: one seed's, or over seeds the mean and sd of the seeds' means."""
    if len(tables) == 1:
        return tables[0]
    return {k: {**tables[0][k], **dict(zip((mean, std), _mean_sd([t[k][mean] for t in tables])))} for k in tables[0]}


# ---------------------------------------------------------------- Table 3.1


def table_3_1_steps(sc: Scale, ctx: dict) -> list[Step]:
    return _throwing(sc)


def _latents(res: dict, sc: Scale) -> list[dict]:
    return [res[f"throwing-latent{seed_suffix(s)}"]["table_3_1"] for s in sc.throwing_seeds]


def table_3_1_cells(res: dict, sc: Scale, ctx: dict) -> dict[str, Sample]:
    return _table_cells(_latents(res, sc), sc, ctx, "mean_rad", "std_rad", "throwing-latent", "latent.csv",
                        "test DMPs", "throwing test DMPs")


def published_3_1() -> dict[str, Sample]:
    return {k: Sample.summary(*x, pub.N_TEST_DMPS, "test DMPs") for k, x in pub.TABLE_3_1.items()}


def table_3_1_checks(cells: dict[str, Sample]) -> list[Verdict]:
    return [v.less(cells["ae-tanh"], cells["pca"], "the AE reproduces the DMPs better than PCA"),
            v.less(cells["ae-tanh"], cells["ae-linear"], "the AE beats its ablation with linear activations"),
            v.less(cells["ae-linear"], cells["pca"], "the linear AE still beats PCA")]


def table_3_1_report(res: dict, sc: Scale, ctx: dict) -> Section:
    tables = _latents(res, sc)
    shown = _shown(tables, "mean_rad", "std_rad")
    lines = [f"{res['throwing']['throws']} executable throws of {res['throwing']['targets']} targets; "
             f"{tables[0]['ae-tanh']['n_test']} test throws. " + _seeds_text(sc), "", *latent_table(shown), "",
             "![latent space](steps/throwing-latent/latent.png)"]
    return section(lines, table_3_1_checks(table_3_1_cells(res, sc, ctx)), "AE < linear AE < PCA")


# ---------------------------------------------------------------- Table 3.2


def table_3_2_steps(sc: Scale, ctx: dict) -> list[Step]:
    return [*_throwing(sc), *(Step(f"throwing-gpr{seed_suffix(s)}", "throwing-gpr", {
        "latent": f"@throwing-latent{seed_suffix(s)}", **asdict(replace(sc.gpr, seed=s))}, cost=0.4)
        for s in sc.throwing_seeds)]


def _gprs(res: dict, sc: Scale) -> list[dict]:
    return [res[f"throwing-gpr{seed_suffix(s)}"]["table_3_2"] for s in sc.throwing_seeds]


def table_3_2_cells(res: dict, sc: Scale, ctx: dict, model: str | None = None,
                    seeds: bool = True) -> dict[str, Sample]:
    """The cells of the checked GP model, or of ``model``; ``seeds=False``: the per-item errors of
    the first seed's run alone (for cells that no seed changes)."""
    tables = ([res[f"throwing-gpr{seed_suffix(s)}"]["by_model"][model] for s in sc.throwing_seeds] if model
              else _gprs(res, sc))
    suffix = f"_{model}" if model and model != sc.gpr.models[0] else ""
    return _table_cells(tables if seeds else tables[:1], sc, ctx, "mean_m", "std_m", "throwing-gpr", "gpr.csv",
                        "test throws", "GPR test targets", suffix)


def _less(a: Sample, b: Sample, items: tuple[Sample, Sample] | None, claim: str) -> Verdict:
    """``a < b`` across seeds; where that test is impossible (no seed changes either cell, as in
    the PCA and DMP spaces), paired over ``items``, one seed's per-throw errors of the same two
    cells: the items that do replicate there."""
    found = v.less(a, b, claim)
    if math.isnan(found.p) and items is not None:
        found = v.less(*items, claim)
    return found


def _model_comparison(res: dict, sc: Scale, ctx: dict, other: str) -> str:
    """The checked GP model against ``other``, per space, tested as :func:`_less` tests."""
    first, parts = sc.gpr.models[0], []
    for k in GPR_NAMES:
        pair = [table_3_2_cells(res, sc, ctx, m)[k] for m in (first, other)]
        items = tuple(table_3_2_cells(res, sc, ctx, m, seeds=False)[k] for m in (first, other))
        found = _less(*pair, items, "")
        parts.append(f"{GPR_NAMES[k]} {found.statistic} ({found.unit}, n = {found.n})")
    return "; ".join(parts)


def published_3_2() -> dict[str, Sample]:
    return {k: Sample.summary(*x, pub.N_TEST_THROWS, "test throws") for k, x in pub.TABLE_3_2.items()}


def table_3_2_checks(cells: dict[str, Sample], throws: dict[str, Sample] | None = None) -> list[Verdict]:
    """The orderings the dissertation's own numbers establish. AE < PCA is not among them (Welch
    p = 0.09 on its 49 throws, its per-throw errors unpublished): reported, not checked. Each is
    tested as :func:`_less` tests, ``throws`` holding one seed's per-throw cells."""
    def check(a: str, b: str, claim: str) -> Verdict:
        return _less(cells[a], cells[b], throws and (throws[a], throws[b]), claim)

    return [check("ae-tanh", "dmp", "GPR in the AE space beats the DMP space"),
            check("pca", "dmp", "GPR in the PCA space beats the DMP space")]


def _orderings(res: dict, sc: Scale, ctx: dict, model: str) -> str:
    """Within one GP model: the three spaces' orderings, tested as the checks test them."""
    cells = table_3_2_cells(res, sc, ctx, model)
    throws = table_3_2_cells(res, sc, ctx, model, seeds=False)
    checks = table_3_2_checks(cells, throws)
    ae_pca = _less(cells["ae-tanh"], cells["pca"], (throws["ae-tanh"], throws["pca"]), "")
    return "; ".join(f"{name} {c.outcome} ({c.statistic}, {c.unit}, n = {c.n})" for name, c in
                     zip(("AE < DMP", "PCA < DMP", "AE < PCA"), (*checks, ae_pca)))


def table_3_2_report(res: dict, sc: Scale, ctx: dict) -> Section:
    shown = _shown(_gprs(res, sc), "mean_m", "std_m")
    n = sc.gpr
    cells = table_3_2_cells(res, sc, ctx)
    ae_pca = v.less(cells["ae-tanh"], cells["pca"], "AE < PCA")
    published = published_3_2()
    others = []
    for m in n.models[1:]:  # the other GP models, shown beside the checked one, not checked
        runs = [res[f"throwing-gpr{seed_suffix(s)}"]["by_model"][m] for s in sc.throwing_seeds]
        others += [f"The same training throws with {GP_MODEL_NAMES[m]} (not checked):", "",
                   *gpr_table(_shown(runs, "mean_m", "std_m")), "",
                   f"The checked model ({GP_MODEL_NAMES[n.models[0]]}) against {GP_MODEL_NAMES[m]}: "
                   f"{_model_comparison(res, sc, ctx, m)}.", "",
                   f"Within {GP_MODEL_NAMES[m]}: {_orderings(res, sc, ctx, m)}.", ""]
    lines = [f"GPR trained on {n.n_train} x {n.n_train} targets, tested on the {n.n_test} x {n.n_test} in between, "
             f"every prediction thrown in MuJoCo; {GP_MODEL_NAMES[n.models[0]]}. " + _seeds_text(sc), "",
             *gpr_table(shown), "", *others,
             f"AE against PCA, not checked: here {ae_pca.statistic}; the dissertation's own numbers "
             f"do not establish it ({v.compare(published['ae-tanh'], published['pca'])[0]} on its 49 throws).", "",
             "![GPR errors](steps/throwing-gpr/gpr.png)"]
    return section(lines, table_3_2_checks(cells, table_3_2_cells(res, sc, ctx, seeds=False)),
                   "AE < DMP and PCA < DMP")


# ---------------------------------------------------------------- Fig. 3.10


def fig_3_10_steps(sc: Scale, ctx: dict) -> list[Step]:
    return [*_throwing(sc), *(Step(f"throwing-rl{seed_suffix(s)}", "throwing-rl", {
        "data": "@throwing/data.npz", "latent": f"@throwing-latent{seed_suffix(s)}", **asdict(replace(sc.rl, seed=s))},
        cost=0.25 * sc.rl.runs) for s in sc.throwing_seeds)]


def _rls(res: dict, sc: Scale) -> list[dict]:
    return [res[f"throwing-rl{seed_suffix(s)}"]["summary"] for s in sc.throwing_seeds]


def fig_3_10_cells(res: dict, sc: Scale, ctx: dict) -> dict[str, Sample]:
    runs = _rls(res, sc)
    if len(runs) > 1:
        return {k: _seed_sample([r[k]["rollouts_to_first_hit_mean"] for r in runs], sc) for k in RL_NAMES}
    return {k: Sample.of(x["first_hits"], "sessions", pairs="RL sessions") for k, x in runs[0].items()}


def fig_3_10_checks(cells: dict[str, Sample]) -> list[Verdict]:
    """Rollouts to the first hit are censored at the maximum: per session they are tested by ranks
    (Wilcoxon's signed-rank test drops the sessions where neither space hit); seed means by t."""
    rank = next(iter(cells.values())).unit == "sessions"
    return [v.less(cells["ae-tanh"], cells["dmp"], "RL in the AE space hits sooner than in the DMP space", rank),
            v.less(cells["pca"], cells["dmp"], "RL in the PCA space hits sooner than in the DMP space", rank),
            v.less(cells["ae-tanh"], cells["pca"], "RL in the AE space hits sooner than in the PCA space", rank)]


def _pooled_hits(summaries: list[dict]) -> dict:
    """The share of sessions that hit over several seeds' summaries of one space, its interval,
    and the share of rollouts that lost the ball (the mean over seeds)."""
    from scipy.stats import binomtest

    hits = sum(x.get("hits", round(x["hit_share"] * x["sessions"])) for x in summaries)
    n = sum(x["sessions"] for x in summaries)
    ci = binomtest(hits, n).proportion_ci(0.95, method="exact")
    return {"hit_share": hits / n, "hit_share_ci95": [float(ci.low), float(ci.high)],
            "lost_share": statistics.fmean(x.get("lost_share", 0.0) for x in summaries)}


def fig_3_10_report(res: dict, sc: Scale, ctx: dict) -> Section:
    runs = _rls(res, sc)
    shown = _shown(runs, "rollouts_to_first_hit_mean", "std")
    if len(runs) > 1:
        shown = {k: {**x, **_pooled_hits([r[k] for r in runs])} for k, x in shown.items()}
    lines = [f"{len(sc.rl.targets)} targets x {sc.rl.runs} sessions per space, at most {sc.rl.max_rollouts} "
             "rollouts each; a session without a hit counts as the maximum (censored), the same for every space. "
             "Holder "
             f"{sc.rl.holder!r}; exploration noise {', '.join(f'{RL_NAMES[k]} {v:g}' for k, v in sc.rl.sigmas.items())}"
             " times the space's spread. " + _seeds_text(sc) + (" Sessions that hit: over all seeds' sessions, with "
             "the 95 % Clopper-Pearson interval; rollouts that lost the ball: the mean of the seeds' shares."
             if len(runs) > 1 else ""), "",
             *rl_table(shown), "", "![RL](steps/throwing-rl/rl.png)"]
    return section(lines, fig_3_10_checks(fig_3_10_cells(res, sc, ctx)), "AE < PCA < DMP (fewest rollouts)")


# ---------------------------------------------------------------- Fig. 3.14


def _fig_3_14_scale(sc: Scale) -> Scale:
    """The scale with Fig. 3.14's seeds as its latent-space seeds (its augmentation is the costly part)."""
    return replace(sc, throwing_seeds=sc.fig_3_14_seeds)


def fig_3_14_steps(sc: Scale, ctx: dict) -> list[Step]:
    sc = _fig_3_14_scale(sc)
    a = sc.augment
    return [*_throwing(sc), *(Step(f"throwing-augment{seed_suffix(s)}", "throwing-augment", {
        "data": "@throwing/data.npz", "latent": f"@throwing-latent{seed_suffix(s)}", **asdict(replace(a, seed=s))},
        cost=a.repetitions * a.additions / 300) for s in sc.throwing_seeds)]


def _augments(res: dict, sc: Scale) -> list[dict]:
    """Fig. 3.14's summaries, one per seed of ``sc`` (a scale already made by _fig_3_14_scale)."""
    return [res[f"throwing-augment{seed_suffix(s)}"]["summary"] for s in sc.throwing_seeds]


def fig_3_14_cells(res: dict, sc: Scale, ctx: dict) -> dict[str, Sample]:
    sc = _fig_3_14_scale(sc)
    runs = _augments(res, sc)
    if len(runs) > 1:
        return {k: _seed_sample([r[k]["last_mean_m"] for r in runs], sc) for k in RL_NAMES}
    return {k: Sample.of(x["last_by_repetition"], "repetitions", pairs="augmentation repetitions")
            for k, x in runs[0].items()}


def fig_3_14_checks(cells: dict[str, Sample]) -> list[Verdict]:
    return [v.less(cells["ae-tanh"], cells["dmp"], "augmentation in the AE space ends lower than in the DMP space"),
            v.less(cells["ae-tanh"], cells["pca"], "augmentation in the AE space ends lower than in the PCA space")]


def fig_3_14_report(res: dict, sc: Scale, ctx: dict) -> Section:
    sc = _fig_3_14_scale(sc)
    runs = _augments(res, sc)
    if len(runs) > 1:
        shown = {k: {**runs[0][k], "first_mean_m": statistics.fmean(first_mean(r[k]) for r in runs),
                     "last_mean_m": statistics.fmean(r[k]["last_mean_m"] for r in runs)} for k in RL_NAMES}
    else:
        shown = runs[0]
    lines = [f"{sc.augment.repetitions} repetitions per space, 4 initial throws, {sc.augment.additions} added "
             "targets. " + _seeds_text(sc).replace("Mean ± sd", "Means"), "", *augment_table(shown), "",
             "![augmentation](steps/throwing-augment/aug.png)"]
    return section(lines, fig_3_14_checks(fig_3_14_cells(res, sc, ctx)), "the AE space converges lowest")
