"""Checks of the dissertation's claims: each states its claim, its statistic, the replicate unit
and n, and gives one of three outcomes.

A table cell is a :class:`Sample`: the replicate values behind it (the means of training seeds, or
the per-item errors of one run, averaged per source image where samples are copies of one
image), or only its summary where that is all there is (the dissertation's mean ± sd over n test
samples). Two samples of the same items (``pairs`` equal: the same seeds, the same test digits)
are compared by a paired test, any others by Welch's test, from the summaries if need be. An
ordering **holds** where the means are in the claimed order and the test gives p < 0.05; it is a
**tendency** where the means are in order without that; otherwise it is **not reproduced**.

A check with nothing to compare (fewer than two cells) says so and counts for neither side.
Every check is fed the dissertation's own numbers by the test suite and must hold on them: a check
that its source fails tests the wrong claim.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

from dmptools.evaluation.stats import format_p

ALPHA = 0.05
HELD, TENDENCY, NOT_REPRODUCED, NOTHING = "held", "tendency", "not reproduced", "nothing to compare"
ORDER_OF_MAGNITUDE = math.sqrt(10)  # a ratio that rounds to one order of magnitude


@dataclass(frozen=True)
class Sample:
    """One cell: its mean and sd over ``n`` replicates of ``unit``; ``values`` where they are known,
    in the order given by ``pairs`` (the identity of the items: samples with equal ``pairs`` are
    paired item by item)."""

    mean: float
    sd: float
    n: int
    unit: str
    values: tuple[float, ...] | None = None
    pairs: str | None = None

    @classmethod
    def of(cls, values: Iterable[float], unit: str, pairs: str | None = None) -> Sample:
        v = tuple(float(x) for x in values)
        if not v or not all(math.isfinite(x) for x in v):
            raise ValueError(f"a sample needs finite values, got {v!r}")
        sd = float(np.std(v, ddof=1)) if len(v) > 1 else 0.0
        return cls(float(np.mean(v)), sd, len(v), unit, v, pairs)

    @classmethod
    def summary(cls, mean: float, sd: float, n: int, unit: str = "test samples") -> Sample:
        """A published cell: mean ± sd over n items, the items themselves unknown."""
        return cls(float(mean), float(sd), int(n), unit)


@dataclass(frozen=True)
class Verdict:
    """The outcome of one check, with what it measured."""

    claim: str
    outcome: str
    statistic: str
    unit: str = ""
    n: int = 0
    p: float = math.nan  # of the test behind the outcome, where there was one

    @property
    def held(self) -> bool:
        return self.outcome == HELD

    def line(self) -> str:
        """One Markdown table row: claim | outcome | statistic | replicate unit (n)."""
        unit = f"{self.unit} (n = {self.n})" if self.unit else ""
        shown = f"**{self.outcome}**" if self.outcome == NOT_REPRODUCED else self.outcome
        return f"| {self.claim} | {shown} | {self.statistic} | {unit} |"


def compare(a: Sample, b: Sample, rank: bool = False) -> tuple[str, float, int]:
    """(statistic text, two-sided p, n) of the test of a against b: paired across the shared items
    where both carry values of the same items, else Welch's t (from the summaries when the values
    are unknown). ``rank``: Wilcoxon's signed-rank test (paired) or Mann-Whitney's U instead of t,
    for values censored at a common maximum. p is nan where a test is impossible (one replicate,
    no spread)."""
    paired = a.values is not None and b.values is not None and a.pairs is not None and a.pairs == b.pairs
    if paired and a.n != b.n:
        raise ValueError(f"cells of the same items ({a.pairs!r}) hold {a.n} and {b.n} values")
    if paired and a.n > 1:
        if _constant(a) and _constant(b):  # e.g. PCA and the DMP space, which no training seed changes
            return "no test (every replicate gives the same value: the seeds do not replicate these cells)", \
                math.nan, a.n
        d = np.subtract(a.values, b.values)
        if np.all(d == d[0]):
            return f"paired: every difference {d[0]:.3g}", (0.0 if d[0] != 0 else 1.0), a.n
        if rank:
            w = stats.wilcoxon(a.values, b.values)
            return f"paired Wilcoxon W = {w.statistic:.0f}, {format_p(float(w.pvalue))}", float(w.pvalue), a.n
        t, p = stats.ttest_rel(a.values, b.values)
        return f"paired t({a.n - 1}) = {t:.2f}, {format_p(float(p))}", float(p), a.n
    n = min(a.n, b.n)
    if a.n < 2 or b.n < 2:
        return "no test (one replicate)", math.nan, n
    if a.sd == 0 and b.sd == 0:
        return "no test (no spread)", math.nan, n
    if rank and a.values is not None and b.values is not None:
        u = stats.mannwhitneyu(a.values, b.values)
        return f"Mann-Whitney U = {u.statistic:.0f}, {format_p(float(u.pvalue))}", float(u.pvalue), n
    t, p = stats.ttest_ind_from_stats(a.mean, a.sd, a.n, b.mean, b.sd, b.n, equal_var=False)
    return f"Welch t = {t:.2f}, {format_p(float(p))}", float(p), n


def less(a: Sample, b: Sample, claim: str, rank: bool = False) -> Verdict:
    """The claim ``a < b`` (``rank``: tested by ranks, see :func:`compare`)."""
    text, p, n = compare(a, b, rank)
    return Verdict(claim, _outcome(a.mean < b.mean, p), f"{a.mean:.3g} vs {b.mean:.3g}; {text}", _unit(a, b), n, p)


def times_less(a: Sample, b: Sample, factor: float, claim: str) -> Verdict:
    """The claim ``a`` is at least ``factor`` times below ``b``: the ratio of the means, and the
    ordering tested as by :func:`less`. A right ordering with a smaller ratio is a tendency."""
    text, p, n = compare(a, b)
    ratio = b.mean / a.mean if a.mean > 0 else math.inf
    outcome = _outcome(a.mean < b.mean, p)
    if outcome == HELD and ratio < factor:
        outcome = TENDENCY
    return Verdict(claim, outcome, f"ratio {ratio:.1f} (claimed >= {factor:.2g}); {text}", _unit(a, b), n, p)


def best(a: Sample, others: Sequence[Sample], claim: str) -> Verdict:
    """The claim that ``a`` is below each of ``others``: tested against each, the weakest of the
    comparisons decides and is the one shown (a reversal before a tendency before a held
    ordering; among reversals the cell furthest below ``a``, among the others the largest p)."""
    severity = {HELD: 0, TENDENCY: 1, NOT_REPRODUCED: 2}

    def weakness(pair: tuple[Verdict, Sample]) -> tuple:
        x, other = pair
        if x.outcome == NOT_REPRODUCED:
            return severity[x.outcome], a.mean - other.mean
        return severity[x.outcome], math.inf if math.isnan(x.p) else x.p

    worst = max(zip((less(a, o, claim) for o in others), others), key=weakness)[0]
    return Verdict(claim, worst.outcome, f"against the closest: {worst.statistic}", worst.unit, worst.n, worst.p)


def within(samples: Sequence[Sample], factor: float, claim: str) -> Verdict:
    """The claim that the means stay within ``factor`` of each other (a bound, not an ordering:
    the statistic is the ratio of the largest mean to the smallest)."""
    if len(samples) < 2:
        return Verdict(claim, NOTHING, "fewer than two cells")
    means = [s.mean for s in samples]
    ratio = max(means) / min(means) if min(means) > 0 else math.inf
    return Verdict(claim, HELD if ratio <= factor else NOT_REPRODUCED,
                   f"largest / smallest mean {ratio:.2f} (claimed <= {factor:g})", samples[0].unit,
                   min(s.n for s in samples))


def grows(samples: Sequence[Sample], factor: float, claim: str) -> Verdict:
    """The claim that the means rise from cell to cell and the last is at least ``factor`` times
    the first; the rise from the first to the last tested as by :func:`less`."""
    if len(samples) < 2:
        return Verdict(claim, NOTHING, "fewer than two cells")
    means = [s.mean for s in samples]
    rising = all(x < y for x, y in zip(means, means[1:]))
    first, last = samples[0], samples[-1]
    text, p, n = compare(first, last)
    outcome = _outcome(rising, p)
    ratio = last.mean / first.mean if first.mean > 0 else math.inf
    if outcome == HELD and ratio < factor:
        outcome = TENDENCY
    return Verdict(claim, outcome, " < ".join(f"{m:.3g}" for m in means) + f" (x{ratio:.1f}, claimed >= {factor:g}); "
                   + text, _unit(first, last), n, p)


def all_held(verdicts: Sequence[Verdict]) -> bool | None:
    """The experiment's summary: True when every check held, None when there was nothing to check."""
    real = [v for v in verdicts if v.outcome != NOTHING]
    return all(v.held for v in real) if real else None


def table(verdicts: Sequence[Verdict]) -> list[str]:
    """The checks as a Markdown table."""
    return ["| claim | outcome | statistic | replicate unit (n) |", "|---|---|---|---|", *(v.line() for v in verdicts)]


COPIES = 1e-4  # replicates within this share of their mean are copies of one value (numerical noise)


def _constant(s: Sample) -> bool:
    """Replicates that are copies of one value: a method no seed changes (PCA, the DMP space),
    whose seeds differ only by numerical noise (a part in a million: the GP optimiser's rounding,
    MuJoCo). Such a spread is no basis for a test."""
    return s.values is not None and max(s.values) - min(s.values) <= COPIES * max(abs(s.mean), 1e-300)


def _outcome(in_order: bool, p: float) -> str:
    if not in_order:
        return NOT_REPRODUCED
    return HELD if p < ALPHA else TENDENCY


def _unit(a: Sample, b: Sample) -> str:
    return a.unit if a.unit == b.unit else f"{a.unit} / {b.unit}"
