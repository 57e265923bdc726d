"""The legibility judge's tuning rounds (docs/evaluation.md): trains the judge with settings that
differ from ``legibility.JUDGE`` and prints the share of the people's own a-MNIST trajectories it
reads: the 3s and 5s (which may be tuned on) and the held-out digits (measured, never chosen on).

    python scripts/judge_rounds.py ../shared/data/amnist --set n_per_digit=300 --set styles=natural --set epochs=5
    python scripts/judge_rounds.py ../shared/data/amnist --set seed=1        # the adopted settings, another seed
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch


def _setting(text: str) -> tuple[str, object]:
    key, _, value = text.partition("=")
    if key == "styles":
        return key, tuple(value.split(","))
    return key, json.loads(value)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("amnist", help="the a-MNIST folder")
    ap.add_argument("--set", action="append", default=[], type=_setting, metavar="KEY=VALUE",
                    help="a JUDGE setting (styles as a comma list, numbers as JSON)")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    from dmptools.digits.amnist import TRAIN_DIGITS, import_amnist
    from dmptools.evaluation import legibility

    settings = dict(args.set)
    judge = legibility.train_judge(settings)
    data = import_amnist(args.amnist, copies=1)
    read = legibility.read_as(judge, data.trajectories)
    print(json.dumps({**legibility.JUDGE, **settings}, default=list))
    for name, mask in (("real 3s and 5s", np.isin(data.labels, TRAIN_DIGITS)),
                       ("held-out digits", ~np.isin(data.labels, TRAIN_DIGITS))):
        per = {int(d): f"{100 * (read[data.labels == d] == d).mean():.0f}" for d in np.unique(data.labels[mask])}
        print(f"{name}: {100 * (read[mask] == data.labels[mask]).mean():.1f} % read as their digit; per digit {per}")


if __name__ == "__main__":
    main()
