"""Fig. 3.10 per target, from the rl.csv files of one or more RL runs (e.g. one per latent-space seed):

    python scripts/rl_by_target.py results/reduced/steps/throwing-rl*/rl.csv [--data throwing.npz]

Per space and target: sessions that hit (a miss under 2 cm, as ``rl_run`` counts one) and the mean
rollouts to the first hit (a session without a hit counts as ``--max-rollouts``, RL's maximum). With
``--data``, how far each target lies from the nearest throw of the dataset: a target far from every
executable throw cannot be hit in any space. With several runs, the orderings over the targets that
some session hit, tested across the runs (paired t on the runs' means, as the report tests seeds),
and AE against PCA at each target alone.
"""

from __future__ import annotations

import argparse
import csv
from collections import defaultdict

import numpy as np
from scipy import stats

from dmptools.experiments.throwing import RL_NAMES


def sessions(path: str) -> dict[tuple[str, tuple[float, float]], list[int | None]]:
    """{(space, target): [rollouts to the first hit, or None, per session]} of one rl.csv."""
    runs: dict = defaultdict(list)
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            key = (r["space"], (float(r["target_distance"]), float(r["target_height"])), int(r["run"]))
            runs[key].append(float(r["miss_m"]))
    out: dict = defaultdict(list)
    for (space, target, _), misses in sorted(runs.items()):
        first = next((i + 1 for i, m in enumerate(misses) if m < 0.02), None)
        out[(space, target)].append(first)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv", nargs="+")
    ap.add_argument("--data")
    ap.add_argument("--max-rollouts", type=int, default=100)
    a = ap.parse_args()
    runs = [sessions(p) for p in a.csv]
    targets = sorted({t for r in runs for _, t in r})
    if a.data:
        from dmptools.throwing.dataset import load_dataset

        known = load_dataset(a.data).targets
        for t in targets:
            print(f"target {t}: nearest dataset throw {np.linalg.norm(known - np.asarray(t), axis=1).min():.3f} m away")
    cost = lambda hits: float(np.mean([a.max_rollouts if h is None else h for h in hits]))
    print(f"\n{len(runs)} runs\n\n| space | target | sessions that hit | rollouts to the first hit |")
    print("|---|---|---|---|")
    for space in RL_NAMES:
        for t in targets:
            hits = [h for r in runs for h in r[(space, t)]]
            print(f"| {RL_NAMES[space]} | {t} | {sum(h is not None for h in hits)} of {len(hits)} | {cost(hits):.1f} |")
    reachable = [t for t in targets if any(h is not None for r in runs for s in RL_NAMES for h in r[(s, t)])]
    if len(runs) > 1 and reachable:
        means = {s: [cost([h for t in reachable for h in r[(s, t)]]) for r in runs] for s in RL_NAMES}
        print(f"\nover the targets some session hit, {reachable}: mean over runs")
        for s, m in means.items():
            print(f"  {RL_NAMES[s]}: {np.mean(m):.1f} ± {np.std(m, ddof=1):.1f}")
        for x, y in (("ae-tanh", "dmp"), ("pca", "dmp"), ("ae-tanh", "pca")):
            t, p = stats.ttest_rel(means[x], means[y])
            print(f"  {RL_NAMES[x]} vs {RL_NAMES[y]}: paired t({len(runs) - 1}) = {t:.2f}, p = {p:.2g}")
        print("\nper target, the runs' means, AE vs PCA")
        for t in reachable:
            ae, pca = ([cost(r[(s, t)]) for r in runs] for s in ("ae-tanh", "pca"))
            res = stats.ttest_rel(ae, pca)
            print(f"  {t}: AE {np.mean(ae):.1f} ± {np.std(ae, ddof=1):.1f}, PCA {np.mean(pca):.1f} ± "
                  f"{np.std(pca, ddof=1):.1f}; paired t({len(runs) - 1}) = {res.statistic:.2f}, p = {res.pvalue:.2g}")


if __name__ == "__main__":
    main()
