"""Statistics of DTW errors (2.5.3): summaries, the two-sample t-test of Table 2.2, one-way
ANOVA with Tukey's honestly significant difference of Table 2.3, from ``scipy.stats``; and where
the items are the same (the runs' errors on one test set, or training seeds) the paired t-test,
the repeated-measures ANOVA with Holm-corrected paired comparisons, and a balanced two-way ANOVA."""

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


def paired_t_test(a, b) -> dict:
    """Paired t-test of a against b (the same items, e.g. one training seed each): t, df = n - 1, p."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1 or len(a) < 2:
        raise ValueError(f"a paired t-test needs two 1-D arrays of the same length >= 2, got {a.shape} and {b.shape}")
    r = stats.ttest_rel(a, b)
    return {"test": "paired t-test", "t": float(r.statistic), "df": int(len(a) - 1), "p": float(r.pvalue),
            "mean_difference": float((a - b).mean())}


def repeated_anova(groups: Mapping[str, Sequence[float]]) -> dict:
    """One-way repeated-measures ANOVA over groups measured on the same items (the errors of
    several runs on one test set), then a paired t-test for every pair with Holm's correction."""
    names = list(groups)
    x = np.asarray([np.asarray(groups[n], dtype=np.float64) for n in names])
    if x.ndim != 2 or len(names) < 3 or x.shape[1] < 2:
        raise ValueError(f"a repeated-measures ANOVA needs >= 3 groups of one length >= 2, got {len(names)} groups "
                         f"of lengths {[len(groups[n]) for n in names]}")
    k, n = x.shape
    grand = x.mean()
    ss_groups = n * ((x.mean(1) - grand) ** 2).sum()
    ss_items = k * ((x.mean(0) - grand) ** 2).sum()
    ss_error = ((x - grand) ** 2).sum() - ss_groups - ss_items
    df_between, df_error = k - 1, (k - 1) * (n - 1)
    f = (ss_groups / df_between) / (ss_error / df_error) if ss_error > 0 else np.inf
    pairs = []
    for i in range(k):
        for j in range(i + 1, k):
            t = paired_t_test(x[i], x[j])
            pairs.append({"a": names[i], "b": names[j], "mean_difference": t["mean_difference"], "t": t["t"],
                          "df": t["df"], "p_uncorrected": t["p"]})
    order = np.argsort([p["p_uncorrected"] for p in pairs])
    running = 0.0
    for rank, idx in enumerate(order):  # Holm: step down, adjusted p kept monotone
        running = max(running, min(1.0, (len(pairs) - rank) * pairs[idx]["p_uncorrected"]))
        pairs[idx]["p"] = running
    return {"test": "repeated-measures ANOVA + paired t-tests (Holm)", "F": float(f), "df_between": df_between,
            "df_within": df_error, "p": float(stats.f.sf(f, df_between, df_error)),
            "means": {nm: float(v.mean()) for nm, v in zip(names, x)}, "pairs": pairs}


def two_way_anova(values, a, b) -> dict:
    """Two-way ANOVA with interaction of a balanced design: ``values`` (n,) with factor levels ``a``
    and ``b`` (n,), the same number (>= 2) of replicates in every cell. F, degrees of freedom and p
    for each factor and their interaction (sums of squares of the cell means; in a balanced design
    the order of the factors does not matter)."""
    x = np.asarray(values, dtype=np.float64)
    a, b = np.asarray(a), np.asarray(b)
    if x.ndim != 1 or a.shape != x.shape or b.shape != x.shape:
        raise ValueError(f"values and both factors must be 1-D of one length, got {x.shape}, {a.shape}, {b.shape}")
    la, lb = np.unique(a), np.unique(b)
    counts = {(i, j): int(((a == i) & (b == j)).sum()) for i in la for j in lb}
    r = set(counts.values())
    if len(la) < 2 or len(lb) < 2 or len(r) != 1 or min(r) < 2:
        raise ValueError(f"a balanced design with >= 2 levels per factor and >= 2 replicates per cell is needed, got "
                         f"cells {counts}")
    r = r.pop()
    grand = x.mean()
    ma = np.array([x[a == i].mean() for i in la])
    mb = np.array([x[b == j].mean() for j in lb])
    cell = np.array([[x[(a == i) & (b == j)].mean() for j in lb] for i in la])
    ss = {"a": r * len(lb) * ((ma - grand) ** 2).sum(), "b": r * len(la) * ((mb - grand) ** 2).sum(),
          "interaction": r * ((cell - ma[:, None] - mb[None, :] + grand) ** 2).sum()}
    df = {"a": len(la) - 1, "b": len(lb) - 1, "interaction": (len(la) - 1) * (len(lb) - 1)}
    fitted = cell[np.searchsorted(la, a), np.searchsorted(lb, b)]
    df_error = len(x) - len(la) * len(lb)
    ms_error = ((x - fitted) ** 2).sum() / df_error
    out = {"test": "two-way ANOVA with interaction", "df_error": df_error}
    for k in ss:
        f = ss[k] / df[k] / ms_error if ms_error > 0 else np.inf
        out[k] = {"F": float(f), "df": df[k], "p": float(stats.f.sf(f, df[k], df_error))}
    return out


def format_p(p: float) -> str:
    """p as tables print it: 'p < 0.001' below a thousandth."""
    return "p < 0.001" if p < 1e-3 else f"p = {p:.3f}"
