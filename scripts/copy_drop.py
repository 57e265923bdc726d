"""Why the natural family's classifier reads affine copies of the real 3s and 5s worse than the
originals (docs/datasets.md): one protocol classifier per seed, read on the copies' maps split
into their parts:

    python scripts/copy_drop.py ../shared/data/amnist --seeds 0-1 [--copies 5] [--jobs 2]

The maps are those of ``gen-data amnist`` (``amnist.copy_map``); "translation" keeps each map's
shift of the image centre and drops its rotation, scale and shear, "linear" the reverse; "integer
translation" rounds the shift to whole pixels, so that no interpolation blurs the image. Only
digits 3 and 5 of a-MNIST are read (the digits a generator may be tuned on).
"""

from __future__ import annotations

import argparse
import statistics
from concurrent.futures import ProcessPoolExecutor

import numpy as np

PARTS = ("originals", "full map", "linear part", "translation", "integer translation")


def split_map(M: np.ndarray, part: str, size: int) -> np.ndarray:
    """The part of the 2 x 3 map ``M`` (about the centre of a ``size`` px image) named ``part``."""
    c = np.full(2, (size - 1) / 2)
    shift = M[:, 2] + M[:, :2] @ c - c  # where the map takes the centre
    if part == "linear part":
        return np.concatenate([M[:, :2], (c - M[:, :2] @ c)[:, None]], axis=1)
    if part in ("translation", "integer translation"):
        return np.concatenate([np.eye(2), (np.round(shift) if part.startswith("integer") else shift)[:, None]], 1)
    return M


def _one(args: tuple[str, int, int]) -> dict:
    amnist, seed, copies = args
    from pathlib import Path

    import torch

    from dmptools.digits import render as R
    from dmptools.digits.amnist import TRAIN_DIGITS, copy_map, read_images, source_image
    from dmptools.evaluation.transfer import protocol_classifier
    from dmptools.nets.classifier import predict

    torch.set_num_threads(1)
    clf, _ = protocol_classifier("natural", seed)
    index, labels, images = read_images(Path(amnist) / "images.npz")
    keep = np.isin(labels, TRAIN_DIGITS)
    x = np.stack([source_image(a, 40) for a in images[keep]])
    maps = [copy_map(0, int(k), j, 40) for k in index[keep] for j in range(1, copies + 1)]
    originals, lab = np.repeat(x, copies, axis=0), np.repeat(labels[keep], copies)
    out = {"seed": seed}
    for part in PARTS:
        imgs = originals if part == "originals" else np.stack(
            [R.apply_affine_image(split_map(M, part, 40), img) for img, M in zip(originals, maps)])
        out[part] = float((predict(clf, imgs) == lab).mean())
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("amnist", help="the a-MNIST folder")
    ap.add_argument("--seeds", default="0-1", help="a range of classifier seeds, e.g. 0-4")
    ap.add_argument("--copies", type=int, default=5, help="affine copies per real image")
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    lo, _, hi = a.seeds.partition("-")
    seeds = list(range(int(lo), int(hi or lo) + 1))
    with ProcessPoolExecutor(a.jobs) as pool:
        runs = list(pool.map(_one, [(a.amnist, s, a.copies) for s in seeds]))
    print(f"natural family, classifier seeds {a.seeds}: real 3s and 5s read correctly, {a.copies} copies per image")
    print("| seed | " + " | ".join(PARTS) + " |")
    print("|---" * (len(PARTS) + 1) + "|")
    for r in runs:
        print(f"| {r['seed']} | " + " | ".join(f"{100 * r[p]:.1f} %" for p in PARTS) + " |")
    print("| mean | " + " | ".join(f"{statistics.fmean(100 * r[p] for r in runs):.1f} %" for p in PARTS) + " |")


if __name__ == "__main__":
    main()
