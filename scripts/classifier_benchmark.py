"""Issue 19's classifier target, measured on seeds never used in tuning (docs/datasets.md): the
digit classifier of the transfer protocol (2,000 generated digits per class, 5 epochs) on every
real a-MNIST digit, the real 3s and 5s and the held-out digits, as originals and as the affine
copies ``gen-data amnist`` makes:

    python scripts/classifier_benchmark.py ../shared/data/amnist --seeds 30-34 [--style natural]
        [--copies 5] [--jobs 2] [--override '{"pen": {"affine": 0.5}}']

One thread per classifier. Never tune on what this prints: it reads the held-out digits.
"""

from __future__ import annotations

import argparse
import json
import statistics
from concurrent.futures import ProcessPoolExecutor


def _one(args: tuple[str, str, int, int, dict]) -> dict:
    amnist, style, seed, copies, override = args
    import torch

    from dmptools.evaluation.transfer import held_out_transfer

    torch.set_num_threads(1)
    return held_out_transfer(style, amnist, seed=seed, copies=copies, natural=override or None)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("amnist", help="the a-MNIST folder")
    ap.add_argument("--seeds", default="30-34", help="a range of seeds, e.g. 30-34")
    ap.add_argument("--style", default="natural")
    ap.add_argument("--copies", type=int, default=5, help="affine copies per real image")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--override", type=json.loads, default={}, help="entries of the natural family's tables "
                    "replaced (as scripts/transfer_seeds.py takes them)")
    a = ap.parse_args()
    lo, _, hi = a.seeds.partition("-")
    seeds = list(range(int(lo), int(hi or lo) + 1))
    with ProcessPoolExecutor(a.jobs) as pool:
        runs = list(pool.map(_one, [(a.amnist, a.style, s, a.copies, a.override) for s in seeds]))
    cells = [(s, g) for s in ("originals", "affine") for g in ("3_5", "held_out")]
    print(f"{a.style} family{' with ' + json.dumps(a.override) if a.override else ''}, classifier seeds "
          f"{a.seeds}, {a.copies} affine copies per image")
    print("| seed | " + " | ".join(f"{s} {g.replace('_', ' ')}" for s, g in cells) + " |")
    print("|---" * (len(cells) + 1) + "|")
    for r in runs:
        print(f"| {r['seed']} | " + " | ".join(f"{100 * r[s][g]:.1f} %" for s, g in cells) + " |")
    mean_sd = lambda v: f"{statistics.fmean(v):.1f} ± {statistics.stdev(v):.1f} %" if len(v) > 1 else f"{v[0]:.1f} %"
    print("| mean | " + " | ".join(mean_sd([100 * r[s][g] for r in runs]) for s, g in cells) + " |")
    for s in ("originals", "affine"):
        digits = runs[0][s]["by_digit"]
        print(f"{s} per digit: " + ", ".join(
            f"{d}: {statistics.fmean(100 * r[s]['by_digit'][d] for r in runs):.1f}" for d in digits) + " %")


if __name__ == "__main__":
    main()
