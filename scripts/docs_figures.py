"""Makes the figures under docs/images from a demo reproduction and the a-MNIST folder:

    dmptools reproduce --out results/demo
    python scripts/docs_figures.py results/demo ../shared/data/amnist [results/reduced]

(without a demo run, its three figures are left as they are).

demo-overlay.png (two s-MNIST test digits per class from the demo's Table 2.2 overlay),
amnist-transfer-smnist.png and demo-real-handwriting.png (two real a-MNIST test digits per class
written by the demo's s-MNIST-trained network, and by the natural-trained one refined on the ink as
``eval predict`` writes),
natural-vs-amnist.png (real a-MNIST 3s and 5s above generated natural ones) and, given a reduced
run, amnist-transfer-natural.png (the natural-trained network on the held-out a-MNIST digits) and
sizes-vimednet-aldmp.png (Table 2.5's VIMEDNet at every test size).
"""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np

from dmptools.digits import DigitSettings, generate_digits
from dmptools.digits.preview import comparison_grid
from dmptools.evaluation.transfer import amnist_train_digit_images

OUT = Path(__file__).resolve().parents[1] / "docs" / "images"
TILE = 160  # the overlay tiles of dmptools eval


def two_per_class(overlay: Path) -> np.ndarray:
    """The first two tiles of every row of an eval overlay, one row per sample, at 5/8 size."""
    im = cv2.imread(str(overlay))
    rows = [np.concatenate([im[r * TILE:(r + 1) * TILE, c * TILE:(c + 1) * TILE]
                            for r in range(im.shape[0] // TILE)], 1) for c in range(2)]
    fig = np.concatenate(rows, 0)
    return cv2.resize(fig, (fig.shape[1] * 5 // 8, fig.shape[0] * 5 // 8), interpolation=cv2.INTER_AREA)


def main(demo: Path, amnist: Path, reduced: Path | None = None) -> None:
    steps = demo / "steps"
    png = [cv2.IMWRITE_PNG_COMPRESSION, 9]
    if steps.is_dir():
        cv2.imwrite(str(OUT / "demo-overlay.png"), two_per_class(steps / "eval-cimednet-trajectory" / "overlay.png"),
                    png)
        cv2.imwrite(str(OUT / "amnist-transfer-smnist.png"), two_per_class(steps / "eval-amnist" / "overlay.png"), png)
        cv2.imwrite(str(OUT / "demo-real-handwriting.png"),
                    two_per_class(steps / "eval-amnist-natural-refined" / "overlay.png"), png)
    else:
        print(f"{demo} holds no demo run: its three figures are left as they are")
    x, y = amnist_train_digit_images(amnist)
    rng = np.random.default_rng(0)
    real = {d: x[y == d][rng.choice((y == d).sum(), 12, replace=False)] for d in (3, 5)}
    g = generate_digits(DigitSettings(style="natural", digits=(3, 5), n_per_digit=12, seed=0))
    gen = {d: g.images[g.labels == d][:12] for d in (3, 5)}
    cv2.imwrite(str(OUT / "natural-vs-amnist.png"), comparison_grid(real, gen, 2), png)
    if reduced is not None:
        overlay = reduced / "steps" / "eval-amnist-natural" / "overlay.png"
        cv2.imwrite(str(OUT / "amnist-transfer-natural.png"), two_per_class(overlay), png)
        sizes = cv2.imread(str(reduced / "steps" / "eval-t25-al-vimednet" / "sizes.png"))
        cv2.imwrite(str(OUT / "sizes-vimednet-aldmp.png"),
                    cv2.resize(sizes, (sizes.shape[1] // 2, sizes.shape[0] // 2), interpolation=cv2.INTER_AREA), png)


if __name__ == "__main__":
    main(*(Path(a) for a in sys.argv[1:4]))
