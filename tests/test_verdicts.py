"""The checks of the dissertation's claims: every check holds on the dissertation's own numbers,
and fails when a table is perturbed against its claim; each picks the right test for its cells."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import stats

from dmptools.experiments import SCALES, chapter2, chapter3
from dmptools.experiments import verdicts as v
from dmptools.experiments.verdicts import Sample

PUBLISHED = {
    "table-2.1": (chapter2.published_2_1, chapter2.table_2_1_checks),
    "table-2.2": (chapter2.published_2_2, chapter2.table_2_2_checks),
    "table-2.3": (chapter2.published_2_3, chapter2.table_2_3_checks),
    "table-2.4": (lambda: {k: c for k, c in chapter2.published_2_4_2_5().items() if k[0] == "t24"},
                  chapter2.table_2_4_checks),
    "table-2.5": (lambda: {k: c for k, c in chapter2.published_2_4_2_5().items() if k[0] != "t24"},
                  chapter2.table_2_5_checks),
    "table-3.1": (chapter3.published_3_1, chapter3.table_3_1_checks),
    "table-3.2": (chapter3.published_3_2, chapter3.table_3_2_checks),
}


@pytest.mark.parametrize("name", PUBLISHED)
def test_every_check_holds_on_the_dissertations_own_numbers(name):
    cells, checks = PUBLISHED[name]
    verdicts = checks(cells())
    assert verdicts and all(x.outcome != v.NOTHING for x in verdicts)
    failed = [(x.claim, x.outcome, x.statistic) for x in verdicts if not x.held]
    assert not failed, failed
    assert all(x.unit == "test samples" or x.unit in ("test DMPs", "test throws") for x in verdicts)


def _scaled(cells: dict, key, factor: float) -> dict:
    c = cells[key]
    return {**cells, key: dataclasses.replace(c, mean=c.mean * factor, sd=c.sd * factor)}


@pytest.mark.parametrize("name, key, factor, claim", [
    ("table-2.2", ("smnist", "cimednet", "trajectory"), 1.6, "s-MNIST, CIMEDNet: the trajectory loss"),
    ("table-2.1", ("cimednet", "awgn-9.5"), 1.5, "best on AWGN 9.5-SNR"),
    ("table-2.3", ("imednet", "path", True), 40.0, "IMEDNet: with time scaling"),
    ("table-2.3", ("cimednet", "path", True), 1.8, "CIMEDNet: time scaling does not affect"),
    ("table-2.4", ("t24", "cimednet-plus", 200), 0.25, "t24 200 px: VIMEDNet about an order of magnitude"),
    ("table-2.4", ("t24", "vimednet", 680), 3.0, "t24: VIMEDNet, trained at 80 px, holds its error"),
    ("table-2.4", ("t24", "cimednet", 120), 0.5, "t24: CIMEDNet, trained at each size, degrades"),
    ("table-2.5", ("t25-vts", "vimednet", 360), 0.1, "VTS 360 px, VIMEDNet: the AL-DMP path loss an order"),
    ("table-2.5", ("t25-al", "cimednet", 80), 2.0, "80 px, CIMEDNet: the AL-DMP path loss beats"),
    ("table-3.1", "ae-linear", 1.6, "the linear AE still beats PCA"),
    ("table-3.2", "dmp", 0.5, "GPR in the AE space beats the DMP space"),
])
def test_a_perturbed_table_fails_the_check_of_its_claim(name, key, factor, claim):
    """Moving one published cell against a claim makes that check fail (and only checks that
    read the cell)."""
    cells, checks = PUBLISHED[name]
    failed = [x for x in checks(_scaled(cells(), key, factor)) if not x.held]
    assert failed and any(claim in x.claim for x in failed), [(x.claim, x.outcome) for x in failed]


def test_the_old_table_2_5_check_failed_its_source_and_the_ae_pca_gap_is_not_checked():
    """Why the checks are what they are: in the time-scaled DMP block at 60 px CIMEDNet (2.223)
    beats VIMEDNet (2.398), so "VIMEDNet is the best at every size" cannot hold on the
    dissertation's numbers; and its Table 3.2 does not establish AE < PCA (Welch p > 0.05 on 49
    throws), so that comparison is reported, not checked."""
    t = chapter2.published_2_4_2_5()
    assert v.less(t["t25-vts", "vimednet", 60], t["t25-vts", "cimednet", 60], "x").outcome == v.NOT_REPRODUCED
    p = chapter3.published_3_2()
    assert v.less(p["ae-tanh"], p["pca"], "x").outcome == v.TENDENCY
    ratios = [t["t24", "cimednet-plus", s].mean / t["t24", "vimednet", s].mean for s in (60, 80, 120, 200, 360, 680)]
    assert 7.9 < min(ratios) and max(ratios) < 9.3  # "an order of magnitude": not 10x, but rounds to it


def test_paired_cells_get_a_paired_test_and_others_welch():
    rng = np.random.default_rng(0)
    item = rng.normal(2.0, 1.0, 40)  # a spread between items much larger than the difference
    a, b = item, item + 0.05 + rng.normal(0, 0.02, 40)
    paired = v.less(Sample.of(a, "test digits", "d"), Sample.of(b, "test digits", "d"), "a < b")
    assert paired.held and paired.statistic.count("paired t(39)") == 1
    assert paired.p == pytest.approx(stats.ttest_rel(a, b).pvalue)
    unpaired = v.less(Sample.of(a, "test digits", "d"), Sample.of(b, "test digits", "other digits"), "a < b")
    assert unpaired.outcome == v.TENDENCY and "Welch" in unpaired.statistic
    assert unpaired.p == pytest.approx(stats.ttest_ind(a, b, equal_var=False).pvalue)
    wrong = v.less(Sample.of(b, "test digits", "d"), Sample.of(a, "test digits", "d"), "b < a")
    assert wrong.outcome == v.NOT_REPRODUCED
    one = v.less(Sample.of([1.0], "seeds", "s"), Sample.of([2.0], "seeds", "s"), "one seed")
    assert one.outcome == v.TENDENCY and "no test" in one.statistic


def test_cells_no_seed_changes_are_not_replicated_by_seeds():
    """PCA and the DMP space do not depend on the latent-space seed: five seeds give five copies of
    one value, and numerical noise in their differences must not pass for a t of 60,000. The
    ordering is a tendency; a cell that does vary (the AE) is still tested against a constant one."""
    from dmptools.experiments.verdicts import TENDENCY, Sample, less

    # the reduced run's Table 3.2 cells over latent seeds 0-4: the same fit up to a part in a million
    dmp = Sample.of([0.040485904366318284, 0.04048588634677107, 0.040485931529438135, 0.04048588634677107,
                     0.04048588634677107], "seeds", "seeds")
    pca = Sample.of([0.03939887463306831, 0.039398938209674536, 0.03939891004707204, 0.03939891988557734,
                     0.03939893866912146], "seeds", "seeds")
    v = less(pca, dmp, "PCA < DMP")
    assert v.outcome == TENDENCY and "do not replicate" in v.statistic
    ae = Sample.of([0.011, 0.014, 0.019, 0.012, 0.013], "seeds", "seeds")
    assert less(ae, pca, "AE < PCA").held


def test_table_2_2_over_seeds_is_tested_paired_by_seed():
    """Three seeds per cell: the seeds' means are the replicates (n = 3), paired by seed."""
    sc = SCALES["reduced"]
    res = {}
    for net in sc.training.nets:
        for seed, noise in zip(sc.table_2_2.seeds, (0.0, 0.02, -0.01)):
            for loss, m in (("parameter", 0.20), ("trajectory", 0.14)):
                res[f"eval-{net}-{loss}{chapter2.seed_suffix(seed)}"] = {
                    "errors": {"overall": {"mean": m + noise + (0.003 * seed if loss == "trajectory" else 0),
                                           "std": 0.05, "n": 1500}}}
    cells = chapter2.table_2_2_cells(res, sc, {"amnist": None})
    checks = chapter2.table_2_2_checks(cells)
    assert len(checks) == 2 and all(c.held and c.unit == "seeds" and c.n == 3 for c in checks)
    assert all("paired t(2)" in c.statistic for c in checks)
    # the trajectory loss ahead at two seeds of three only: not an ordering that holds
    res["eval-cimednet-trajectory-seed2"]["errors"]["overall"]["mean"] = 0.30
    flipped = chapter2.table_2_2_checks(chapter2.table_2_2_cells(res, sc, {"amnist": None}))
    assert {c.claim.split(":")[0]: c.outcome for c in flipped} == {"s-MNIST, IMEDNet": v.HELD,
                                                                   "s-MNIST, CIMEDNet": v.TENDENCY}


def test_a_single_run_is_tested_on_its_test_items_and_copies_per_source_image(tmp_path):
    """One seed: the per-digit errors of errors.csv, paired between runs on the same test set; the
    dissertation's a-MNIST copies averaged per source image (10 copies: n = images)."""
    from dmptools.experiments.sections import run_sample

    rng = np.random.default_rng(3)
    for name, shift in (("eval-p", 0.0), ("eval-t", -0.1)):
        folder = tmp_path / name
        folder.mkdir()
        errors = 1.0 + shift + rng.normal(0, 0.05, 40)
        rows = [f"{i},3,{e:.6f}" for i, e in zip(range(100, 140), errors)]
        (folder / "errors.csv").write_text("index,label,dtw_error_px\n" + "\n".join(rows[::-1]) + "\n")
    res = {n: {"errors": {"overall": {"mean": 1.0, "std": 0.1, "n": 40}}} for n in ("eval-p", "eval-t")}
    ctx = {"steps": tmp_path}
    p, t = (run_sample(res, ctx, [n], "amnist35 test", copies=10) for n in ("eval-p", "eval-t"))
    assert (p.n, p.unit, t.pairs) == (4, "source images", "amnist35 test")
    check = v.less(t, p, "t < p")
    assert check.held and "paired t(3)" in check.statistic
    digits = run_sample(res, ctx, ["eval-p"], "s test")
    assert digits.n == 40 and digits.unit == "test digits"
    missing = run_sample(res, {"steps": tmp_path / "none"}, ["eval-p"], "s test")
    assert missing.values is None and (missing.mean, missing.n) == (1.0, 40)  # the summary, untested pairs


def test_within_and_grows_are_bounds_on_the_means():
    s = lambda m, sd=0.1: Sample.summary(m, sd, 3000)
    assert v.within([s(1.0), s(1.9)], 2.0, "flat").held
    assert not v.within([s(1.0), s(2.1)], 2.0, "flat").held
    assert v.grows([s(0.5), s(4.0), s(4.9)], 2.0, "grows").held
    assert v.grows([s(0.5), s(0.4), s(4.9)], 2.0, "grows").outcome == v.NOT_REPRODUCED  # not rising throughout
    assert v.grows([s(0.5), s(0.8)], 2.0, "grows").outcome == v.TENDENCY  # rising, by less than claimed
    assert v.grows([s(0.5)], 2.0, "grows").outcome == v.NOTHING


def test_censored_counts_are_tested_by_ranks_and_mismatched_pairs_are_an_error():
    """Rollouts to the first hit stop at the maximum: Wilcoxon's signed-rank test drops the sessions
    where neither space hit, and Fig. 3.10's checks use it per session."""
    hits_a = [12, 30, 100, 100, 25, 40, 100, 18, 22, 35]
    hits_b = [60, 70, 100, 100, 90, 100, 100, 55, 80, 100]
    a, b = Sample.of(hits_a, "sessions", "s"), Sample.of(hits_b, "sessions", "s")
    ranked = v.less(a, b, "a < b", rank=True)
    ref = stats.wilcoxon(hits_a, hits_b)
    assert ranked.held and "Wilcoxon" in ranked.statistic and ranked.p == pytest.approx(ref.pvalue)
    checks = chapter3.fig_3_10_checks({"ae-tanh": a, "pca": a, "dmp": b})
    assert all("Wilcoxon" in c.statistic for c in checks[:2])
    with pytest.raises(ValueError, match="hold 10 and 9 values"):
        v.less(a, Sample.of(hits_b[:9], "sessions", "s"), "mismatch")


def test_best_shows_the_strongest_reversal():
    a = Sample.summary(1.0, 0.1, 3000)
    worse, better, much_better = Sample.summary(2.0, 0.1, 3000), Sample.summary(0.9, 0.1, 3000), \
        Sample.summary(0.5, 0.1, 3000)
    x = v.best(a, [worse, better, much_better], "a is the best")
    assert x.outcome == v.NOT_REPRODUCED and "1 vs 0.5" in x.statistic


def test_the_chapter_3_settings_refuse_counts_no_experiment_needs():
    from dmptools.experiments.configs import GPR, RL, Augment, Latent

    for make, match in ((lambda: RL(runs=10**9), "RL.runs must be a whole number from 1 to 10,000"),
                        (lambda: RL(max_rollouts=0), "RL.max_rollouts"),
                        (lambda: RL(holder="magnet"), "RL.holder must be one of decelerate, contact, plate"),
                        (lambda: RL(sigma_dmp=float("nan")), "RL.sigma_dmp must be a number in"),
                        (lambda: RL(sigma_pca=-0.1), "RL.sigma_pca"),
                        (lambda: RL(sigma_ae=True), "RL.sigma_ae"),
                        (lambda: RL(targets=()), "RL.targets must be distinct"),
                        (lambda: RL(targets=((3.0, float("nan")),)), "RL.targets"),
                        (lambda: RL(targets=((3.0, 1.0), (3.0, 1.0))), "RL.targets"),
                        (lambda: RL(targets=((-1.0, 1.0),)), "RL.targets"),
                        (lambda: RL(targets=(3.0, 1.0)), "RL.targets"),
                        (lambda: RL(targets=["12"]), "RL.targets"),
                        (lambda: RL(targets=((True, 1.0),)), "RL.targets"),
                        (lambda: Augment(additions=10**6), "Augment.additions"),
                        (lambda: Latent(epochs=True), "Latent.epochs"),
                        (lambda: GPR(n_train=5, n_test=5), "below n_train"),
                        (lambda: GPR(restarts=0), "GPR.restarts must be a whole number from 1"),
                        (lambda: GPR(release="sideways"), "GPR.release must be one of continued, best")):
        with pytest.raises(ValueError, match=match):
            make()
    assert Augment(additions=3).additions == 3
    assert RL(targets=[[2, 0.5]]).targets == ((2.0, 0.5),)  # a step's JSON lists


def test_fig_3_10_over_ten_seeds_is_paired_by_seed_and_pools_the_hit_rate():
    """The reduced scale: ten latent-space seeds for Table 3.2 and Fig. 3.10 (RL with the holder that
    can lose the ball), three for Fig. 3.14; Fig. 3.10's orderings tested on the seeds' means,
    paired by seed, and its hit rate pooled over every seed's sessions with its interval."""
    from scipy.stats import binomtest

    from dmptools.experiments import EXPERIMENTS, chapter3

    sc = SCALES["reduced"]
    assert len(sc.throwing_seeds) >= 10 and sc.fig_3_14_seeds == (0, 1, 2)
    rl = [s for s in EXPERIMENTS["fig-3.10"].steps(sc, {}) if s.kind == "throwing-rl"]
    assert len(rl) == 10 and all(s.config["holder"] == "contact" and s.config["runs"] == 15 for s in rl)
    assert len([s for s in EXPERIMENTS["fig-3.14"].steps(sc, {}) if s.kind == "throwing-augment"]) == 3
    rng = np.random.default_rng(0)
    res = {}
    for seed in sc.throwing_seeds:
        summary = {}
        for space, mean, hits in (("dmp", 60.0, 20), ("pca", 50.0, 30), ("ae-tanh", 40.0, 40)):
            summary[space] = {"rollouts_to_first_hit_mean": mean + rng.normal(0, 2), "std": 30.0,
                              "hit_share": hits / 45, "sessions": 45, "lost_share": 0.1, "first_hits": []}
        res[f"throwing-rl{chapter2.seed_suffix(seed)}"] = {"summary": summary}
    checks = chapter3.fig_3_10_checks(chapter3.fig_3_10_cells(res, sc, {}))
    assert all(c.held and c.unit == "seeds" and c.n == 10 and "paired t(9)" in c.statistic for c in checks)
    section = chapter3.fig_3_10_report(res, sc, {})
    ci = binomtest(400, 450).proportion_ci(method="exact")
    ae = next(line for line in section.markdown.splitlines() if line.startswith("| AE |"))
    assert f"| 89 % ({100 * ci.low:.0f}-{100 * ci.high:.0f} %) | 10.0 % |" in ae
    assert "Holder 'contact'" in section.markdown
