"""How much of a network's error on real digits is the writing direction (docs/results.md): for each
digit of a-MNIST, the share of predictions that turn the same way as the person's pen (the sign of
the enclosed area) and the DTW error of those that do and of those that do not:

    python scripts/writing_direction.py RUN [--amnist ../shared/data/amnist] [--digits 0,6,9]

An image shows the shape, not the direction a loop was drawn in: where people write one digit both
ways, the predictions that turn the other way carry the error. A measurement of held-out digits:
never tune on it.
"""

from __future__ import annotations

import argparse

import numpy as np

from dmptools.digits.amnist import import_amnist
from dmptools.evaluation.evaluate import dtw_errors
from dmptools.evaluation.predict import trajectory
from dmptools.training.run import load_run


def turn(path: np.ndarray) -> float:
    """The sign of the signed area the path encloses (shoelace; image axes, y down): +1 or -1."""
    x, y = path[:, 0], path[:, 1]
    return float(np.sign(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1])))


def _mean(errors: np.ndarray) -> str:
    return f"{errors.mean():.3f}" if errors.size else "n/a"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run")
    ap.add_argument("--amnist", default="../shared/data/amnist")
    ap.add_argument("--digits", default="0,6,9", help="digits whose loops turn one way (an 8 turns both)")
    a = ap.parse_args()
    data = import_amnist(a.amnist, copies=1)
    run = load_run(a.run)
    print("| digit | n | DTW, px | turning the person's way | DTW of those, px | DTW of the others, px |")
    print("|---|---|---|---|---|---|")
    test = data.indices("test")
    for d in (int(k) for k in a.digits.split(",")):
        idx = test[data.labels[test] == d]
        pred = [trajectory(run.spec, p, 3.0)[1] for p in run.predict(data.images[idx])]
        targets = [data.trajectories[j] for j in idx]
        e = dtw_errors(pred, targets, threads=1)
        same = np.array([turn(p) == turn(t) for p, t in zip(pred, targets)])
        share = f"{100 * same.mean():.1f} %"
        print(f"| {d} | {len(idx)} | {e.mean():.3f} | {share} | {_mean(e[same])} | {_mean(e[~same])} |")


if __name__ == "__main__":
    main()
