"""Paired comparison of builds from logs of `bench_losses.py --kernel-only` run in alternation.

Each argument is LABEL=GLOB: the logs of one build, one file per round. Files are sorted by name
and paired with the other builds' by level and position, so round r of every build must have been
run back to back (the machine's speed drifts over minutes). For each level, precision and kernel
it prints the range and median of every build, how often each build was faster than the one
before it in the list, the paired Wilcoxon signed-rank test and the median ratio of times, and
the kernel's ratio to its bound at the measured FMA rate. docs/performance.md gives the loop that
produced the logs it cites.

    python benchmarks/compare_kernels.py old='runs/old_*.log' new='runs/new_*.log'
"""

from __future__ import annotations

import argparse
import glob
import re
from collections import defaultdict

import numpy as np
from scipy import stats

LINE = re.compile(r"^(float\d+): trajectory loss \+ gradient ([0-9.]+) ns, rollout ([0-9.]+) ns.*?"
                  r"bound [0-9.]+ / [0-9.]+ ns, ([0-9.]+)x / ([0-9.]+)x it", re.M)
LEVEL = re.compile(r"level (\S+?),")


def parse(path: str) -> tuple[str, dict[str, tuple[float, float, float]]]:
    """(level, {precision: (loss + gradient ns, rollout ns, loss + gradient / bound)}) of one log."""
    text = open(path).read()
    level = LEVEL.search(text)
    rows = {m[1]: (float(m[2]), float(m[3]), float(m[4])) for m in LINE.finditer(text)}
    if not level or not rows:
        raise SystemExit(f"{path}: not a log of bench_losses.py --kernel-only")
    return level.group(1), rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("builds", nargs="+", metavar="LABEL=GLOB")
    args = parser.parse_args()
    runs: dict[str, dict[str, list]] = {}
    for spec in args.builds:
        label, _, pattern = spec.partition("=")
        files = sorted(glob.glob(pattern))
        if not label or not files:
            raise SystemExit(f"{spec!r}: give LABEL=GLOB matching at least one log")
        by_level = defaultdict(list)
        for f in files:
            level, rows = parse(f)
            by_level[level].append(rows)
        runs[label] = by_level
    labels = list(runs)
    for level in sorted({lv for r in runs.values() for lv in r}, reverse=True):
        n = min(len(runs[b].get(level, [])) for b in labels)
        if n == 0:
            continue
        print(f"\n{level}, {n} rounds")
        for prec in ("float64", "float32"):
            for k, kernel in ((0, "loss + gradient"), (1, "rollout")):
                v = {b: np.array([runs[b][level][r][prec][k] for r in range(n)]) for b in labels}
                cells = [f"{b} {v[b].min():.1f}-{v[b].max():.1f} ns (median {np.median(v[b]):.2f})" for b in labels]
                print(f"  {prec} {kernel}: " + ", ".join(cells))
                for a, b in zip(labels, labels[1:]):
                    p = stats.wilcoxon(v[a], v[b]).pvalue if n > 1 and np.any(v[a] != v[b]) else 1.0
                    print(f"    {b} faster than {a} in {(v[b] < v[a]).sum()} of {n}, median ratio "
                          f"{np.median(v[a] / v[b]):.3f}, Wilcoxon p = {p:.4f}")
            ratio = {b: [runs[b][level][r][prec][2] for r in range(n)] for b in labels}
            print(f"  {prec} loss + gradient / bound at the measured FMA rate: " +
                  ", ".join(f"{b} {min(ratio[b]):.1f}-{max(ratio[b]):.1f}x" for b in labels))


if __name__ == "__main__":
    main()
