"""Why a natural-trained classifier misreads s-MNIST digits: shape, pen or framing? (docs/datasets.md)

    python scripts/smnist_framing.py [--seed 0] [--override '{"pen": {"shift": 0}}']

Trains the classifier of ``classifier_transfer`` (the issue's protocol) on natural digits, one
thread, then reads s-MNIST test digits as drawn, drawn with a 4 px pen, drawn with corners of
0.3 px instead of 3.5, and as drawn but moved so that their ink's centre of mass is at the image
centre, as MNIST centres (and the natural family, give or take ``PEN["shift"]``). Also prints where
s-MNIST puts each digit's centre of mass. ``--override`` as in transfer_seeds.py; with
``{"pen": {"shift": 0}, "forms": {"3": {"round": 0.75, "flat-top": 0.25}}}`` the natural family is
as it was before the shift (but for the few digits ``natural.place`` keeps off the edge).
"""

from __future__ import annotations

import argparse
import json

import cv2
import numpy as np
import torch

from dmptools.digits import DigitSettings, generate_digits
from dmptools.evaluation.transfer import protocol_classifier
from dmptools.nets.classifier import predict


def centre_of_mass(images: np.ndarray) -> np.ndarray:
    """(B, 2) x, y of each image's intensity centre of mass, relative to the image centre (px)."""
    ys, xs = np.indices(images.shape[1:])
    w = images.sum((1, 2))
    c = (np.asarray(images.shape[1:][::-1]) - 1) / 2
    return np.stack([(images * xs).sum((1, 2)) / w, (images * ys).sum((1, 2)) / w], 1) - c


def recentred(images: np.ndarray) -> np.ndarray:
    """Each image moved (bilinearly) so that its ink's centre of mass is at the image centre."""
    side = images.shape[1]
    return np.stack([cv2.warpAffine(im, np.float32([[1, 0, -dx], [0, 1, -dy]]), (side, side),
                                    flags=cv2.INTER_LINEAR) for im, (dx, dy) in zip(images, centre_of_mass(images))])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--override", type=json.loads, default={})
    a = ap.parse_args()
    torch.set_num_threads(1)
    clf, _ = protocol_classifier("natural", a.seed, natural=a.override or None)

    def smnist(**settings) -> tuple[np.ndarray, np.ndarray]:
        d = generate_digits(DigitSettings(n_per_digit=100, seed=a.seed + 1, **settings))
        return d.images, d.labels

    images, labels = smnist()
    for name, (x, y) in {"as drawn": (images, labels), "4 px pen": smnist(width=4.0),
                         "0.3 px corners": smnist(corner_radius=0.3),
                         "re-centred by centre of mass": (recentred(images), labels)}.items():
        p = predict(clf, x)
        print(f"s-MNIST {name}: {100 * (p == y).mean():.1f} % read correctly; per digit "
              + " ".join(f"{d}:{100 * (p[y == d] == d).mean():.0f}" for d in range(10)))
    com = centre_of_mass(images)
    print("s-MNIST centre of mass from the image centre (x, y; px, y down), mean per digit: "
          + " ".join(f"{d}:({com[labels == d, 0].mean():+.1f}, {com[labels == d, 1].mean():+.1f})" for d in range(10)))


if __name__ == "__main__":
    main()
