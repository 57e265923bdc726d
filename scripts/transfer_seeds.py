"""The classifier transfer of docs/datasets.md over many seeds, for tuning the natural family:

    python scripts/transfer_seeds.py ../shared/data/amnist --seeds 0-9 [--jobs 2] [--threads 1]
        [--style natural] [--override '{"traits": {"slant": [-0.2, 0.45]}, "forms": {"3": {"round": 0.75,
        "flat-top": 0.25}}}'] [--epochs 5] [--n-per-digit 2000]

Runs ``classifier_transfer`` (the issue's protocol: 2,000 digits per class, 5 epochs) once per seed,
one thread per process, and prints each seed's share of the real a-MNIST 3s and 5s read correctly,
what they were read as, the share of their affine copies (5 per image, as ``gen-data amnist``
makes them) read correctly, the s-MNIST digits per class, and the mean ± sd over the seeds; with
``--target 0.95`` the one-sample t-test of the seeds' shares of real 3s and 5s against it,
``--save FILE`` keeps the per-seed results (JSON) and ``--compare FILE`` tests against such a
file, paired by seed (the same seeds in both).
``--epochs`` and ``--n-per-digit`` change the classifier's protocol (``transfer.Protocol``): a
classifier trained longer or on more images measures the family together with the training, so
results under another protocol are compared only with each other.
``--override`` replaces entries of the natural family's tables (``DigitSettings.natural``, keys
"traits", "pen", "forms"; see ``natural.tables``). One five-epoch classifier varies by 1-3 points
between seeds: compare candidates on the same ten seeds and confirm on fresh ones. Only digits 3
and 5 of a-MNIST are read; never tune on the other eight.
"""

from __future__ import annotations

import argparse
import json
import statistics
from concurrent.futures import ProcessPoolExecutor

from dmptools.evaluation.transfer import Protocol


def _one(args: tuple[str, str, int, dict, int, int, int]) -> dict:
    amnist, style, seed, override, threads, epochs, n_per_digit = args
    import torch

    from dmptools.evaluation.transfer import classifier_transfer

    torch.set_num_threads(threads)
    protocol = Protocol(n_per_digit=n_per_digit, epochs=epochs)
    return classifier_transfer(style, amnist, seed=seed, protocol=protocol, natural=override or None)


def _seeds(text: str) -> list[int]:
    lo, _, hi = text.partition("-")
    return list(range(int(lo), int(hi or lo) + 1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("amnist", help="the a-MNIST folder")
    ap.add_argument("--seeds", type=_seeds, default=_seeds("0-9"), help="a seed or a range, e.g. 10-14")
    ap.add_argument("--style", default="natural")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--override", type=json.loads, default={})
    ap.add_argument("--threads", type=int, default=1, help="torch threads per classifier (the order of "
                    "floating-point sums, so the trained classifier, depends on it)")
    protocol = Protocol()
    ap.add_argument("--epochs", type=int, default=protocol.epochs,
                    help=f"the classifier's epochs (the protocol's: {protocol.epochs})")
    ap.add_argument("--n-per-digit", type=int, default=protocol.n_per_digit,
                    help=f"generated digits per class, train and test split together (the protocol's: "
                    f"{protocol.n_per_digit})")
    ap.add_argument("--target", type=float, help="one-sample t-test of the real 3s and 5s against this share")
    ap.add_argument("--save", help="write the per-seed results to this JSON file")
    ap.add_argument("--compare", help="a --save file of another candidate on the same seeds: paired t-test")
    a = ap.parse_args()
    if a.epochs < 1 or a.n_per_digit < 10:
        raise SystemExit(f"--epochs must be >= 1 and --n-per-digit >= 10, got {a.epochs} and {a.n_per_digit}")
    with ProcessPoolExecutor(a.jobs) as pool:
        runs = list(pool.map(_one, [(a.amnist, a.style, s, a.override, a.threads, a.epochs, a.n_per_digit)
                                       for s in a.seeds]))
    for r in runs:
        print(f"seed {r['seed']}: a-MNIST 3 and 5 {100 * r['amnist_3_5']:.1f} % (affine copies "
              f"{100 * r['amnist_3_5_affine']:.1f} %), read as "
              f"{r['amnist_read_as']}; s-MNIST {100 * r['smnist_test']:.1f} %, per digit "
              + " ".join(f"{d}:{100 * c[int(d)] / max(sum(c), 1):.0f}" for d, c in r["smnist_read_as"].items()))
    for key in ("amnist_3", "amnist_5", "amnist_3_5", "amnist_3_5_affine", "smnist_test"):
        v = [100 * r[key] for r in runs]
        sd = f" ± {statistics.stdev(v):.1f}" if len(v) > 1 else ""
        print(f"{key}: {statistics.fmean(v):.1f}{sd} % over seeds {a.seeds[0]}-{a.seeds[-1]}")
    _tests(runs, a)


def _tests(runs: list[dict], a) -> None:
    """The tests the docs quote: the seeds' mean against a target, and against another candidate."""
    from pathlib import Path

    from scipy import stats

    from dmptools.evaluation.stats import format_p, paired_t_test

    shares = [r["amnist_3_5"] for r in runs]
    if a.target is not None and len(shares) > 1:
        t = stats.ttest_1samp(shares, a.target)
        print(f"against {100 * a.target:.0f} %: one-sample t({len(shares) - 1}) = {t.statistic:.2f}, "
              f"{format_p(float(t.pvalue))}")
    if a.save:
        Path(a.save).write_text(json.dumps(runs, indent=1) + "\n")
    if a.compare:
        other = {r["seed"]: r["amnist_3_5"] for r in json.loads(Path(a.compare).read_text())}
        if sorted(other) != sorted(r["seed"] for r in runs):
            raise SystemExit(f"--compare {a.compare} holds seeds {sorted(other)}, not these")
        t = paired_t_test(shares, [other[r["seed"]] for r in runs])
        print(f"against {a.compare}: paired t({t['df']}) = {t['t']:.2f}, {format_p(t['p'])}, "
              f"mean difference {100 * t['mean_difference']:+.1f} points")
        saved = {r["seed"]: r for r in json.loads(Path(a.compare).read_text())}
        if all("amnist_3_5_affine" in r for r in saved.values()):
            t = paired_t_test([r["amnist_3_5_affine"] for r in runs],
                              [saved[r["seed"]]["amnist_3_5_affine"] for r in runs])
            print(f"affine copies against {a.compare}: paired t({t['df']}) = {t['t']:.2f}, {format_p(t['p'])}, "
                  f"mean difference {100 * t['mean_difference']:+.1f} points")


if __name__ == "__main__":
    main()
