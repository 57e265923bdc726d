"""Statistics of DTW errors (2.5.3): summaries, the two-sample t-test of Table 2.2, and one-way
ANOVA with Tukey's honestly significant difference of Table 2.3, from ``scipy.stats``."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from scipy import stats


def summarize(errors, labels=None) -> dict:
    """Mean, standard deviation (ddof 1), median, max and count of errors, overall and per label."""
    e = np.asarray(errors, dtype=np.float64)
    if e.ndim != 1 or len(e) == 0:
        raise ValueError(f"errors must be a non-empty 1-D array, got shape {e.shape}")

    def one(x: np.ndarray) -> dict:
        return {"n": int(len(x)), "mean": float(x.mean()), "std": float(x.std(ddof=1)) if len(x) > 1 else 0.0,
                "median": float(np.median(x)), "max": float(x.max())}

    out = {"overall": one(e)}
    if labels is not None:
        labels = np.asarray(labels)
        if labels.shape != e.shape:
            raise ValueError(f"labels {labels.shape} and errors {e.shape} differ in shape")
        out["by_label"] = {str(int(k)): one(e[labels == k]) for k in np.unique(labels)}
    return out


def t_test(a, b) -> dict:
    """Two-sample t-test with pooled variance (Student's, as in Table 2.2): t, df = n_a + n_b - 2, p."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if len(a) < 2 or len(b) < 2:
        raise ValueError("a t-test needs at least two errors per group")
    r = stats.ttest_ind(a, b, equal_var=True)
    return {"test": "two-sample t-test (pooled variance)", "t": float(r.statistic), "df": int(len(a) + len(b) - 2),
            "p": float(r.pvalue), "mean_a": float(a.mean()), "mean_b": float(b.mean())}


def anova_tukey(groups: Mapping[str, Sequence[float]]) -> dict:
    """One-way ANOVA over the groups and Tukey's HSD for every pair (Table 2.3)."""
    names = list(groups)
    data = [np.asarray(groups[n], dtype=np.float64) for n in names]
    if len(data) < 3:
        raise ValueError(f"ANOVA with multiple comparisons needs at least three groups, got {len(data)}")
    if any(len(d) < 2 for d in data):
        raise ValueError("every group needs at least two errors")
    f = stats.f_oneway(*data)
    hsd = stats.tukey_hsd(*data)
    ci = hsd.confidence_interval(0.95)
    pairs = []
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            pairs.append({"a": names[i], "b": names[j], "mean_difference": float(hsd.statistic[i, j]),
                          "p": float(hsd.pvalue[i, j]), "ci95": [float(ci.low[i, j]), float(ci.high[i, j])]})
    n_total = sum(len(d) for d in data)
    return {"test": "one-way ANOVA + Tukey HSD", "F": float(f.statistic), "df_between": len(data) - 1,
            "df_within": n_total - len(data), "p": float(f.pvalue),
            "means": {n: float(d.mean()) for n, d in zip(names, data)}, "pairs": pairs}


def format_p(p: float) -> str:
    """p as tables print it: 'p < 0.001' below a thousandth."""
    return "p < 0.001" if p < 1e-3 else f"p = {p:.3f}"
