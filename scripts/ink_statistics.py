"""How the natural family's ink compares with real ink, on the a-MNIST 3s and 5s only:

    python scripts/ink_statistics.py ../shared/data/amnist [--override '{"pen": {"gain": [0.9, 1.2]}}']
        [--n-per-digit 150] [--seed 0] [--grid]

Per image at MNIST's 28 px (ink: pixels above half the image's maximum), the ink's area, its
stroke width (area over the length of its skeleton), its mean grey level and the share of edge
pixels (grey between 0.1 and 0.9) per ink pixel; the quartiles of each for the real 3s and 5s and
for generated 3s and 5s (``--override``: the natural family's tables replaced, as in
scripts/transfer_seeds.py), and the two-sample Kolmogorov-Smirnov distance between them; with
``--grid`` only the sums of the distances for the pens of ``GRID`` (width, blur and gain ranges),
closest first. A measure of the pen, for tuning it on the training digits: never run it on the
other eight.
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import numpy as np
from rich.progress import track
from scipy.stats import ks_2samp
from skimage.morphology import skeletonize

from dmptools.digits.amnist import TRAIN_DIGITS, read_images
from dmptools.digits.generate import DigitSettings, generate_digits
from dmptools.digits.natural import MNIST_SIZE

NAMES = ("ink area, px", "stroke width, px", "ink grey level", "edge px per ink px")
GRID = {"width": ([1.3, 2.8], [1.1, 2.5], [1.0, 2.8]), "blur": ([0.25, 0.55], [0.35, 0.65]),
        "gain": ([1.1, 1.5], [0.95, 1.3], [0.9, 1.2])}


def ink_statistics(images: np.ndarray) -> np.ndarray:
    """(n, 4): the statistics of ``NAMES`` for each image (n, 28, 28), any grey scale."""
    out = []
    for a in images.astype(np.float64):
        a = a / max(a.max(), 1e-12)
        ink = a > 0.5
        area = ink.sum()
        out.append((area, area / max(skeletonize(ink).sum(), 1), a[ink].mean(),
                    ((a > 0.1) & (a < 0.9)).sum() / max(area, 1)))
    return np.asarray(out)


def _generated(override: dict, args: argparse.Namespace) -> np.ndarray:
    """The statistics of generated natural 3s and 5s at 28 px, the family's tables overridden."""
    data = generate_digits(DigitSettings(style="natural", n_per_digit=args.n_per_digit, image_size=MNIST_SIZE,
                                         seed=args.seed, natural=override or None))
    return ink_statistics(data.images[np.isin(data.labels, TRAIN_DIGITS)])


def _distances(real: np.ndarray, generated: np.ndarray) -> list[float]:
    return [float(ks_2samp(real[:, i], generated[:, i]).statistic) for i in range(len(NAMES))]


def _quartiles(x: np.ndarray) -> str:
    return " / ".join(f"{v:.2f}" for v in np.percentile(x, (25, 50, 75)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("amnist", help="the a-MNIST folder")
    ap.add_argument("--override", type=json.loads, default={}, help="entries of the natural family's tables")
    ap.add_argument("--n-per-digit", type=int, default=150)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--grid", action="store_true", help="the sums of the distances for the pens of GRID")
    args = ap.parse_args()
    _, labels, images = read_images(Path(args.amnist) / "images.npz")
    real = ink_statistics(images[np.isin(labels, TRAIN_DIGITS)])
    if args.grid:
        pens = [{"pen": dict(zip(GRID, p))} for p in itertools.product(*GRID.values())]
        sums = [sum(_distances(real, _generated(pen, args))) for pen in track(pens, description="pens")]
        for total, pen in sorted(zip(sums, pens), key=lambda r: r[0]):
            print(f"{total:.3f}  --override '{json.dumps(pen)}'")
        return
    generated = _generated(args.override, args)
    print(f"real 3s and 5s: {len(real)}, generated: {len(generated)}; quartiles (25 / 50 / 75 %)")
    distances = _distances(real, generated)
    for i, (name, ks) in enumerate(zip(NAMES, distances)):
        print(f"{name:20s} real {_quartiles(real[:, i]):20s} generated {_quartiles(generated[:, i]):20s} KS {ks:.3f}")
    print(f"sum of the KS distances: {sum(distances):.3f}")


if __name__ == "__main__":
    main()
