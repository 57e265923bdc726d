"""Import of a-MNIST (2.5.1.1): real MNIST digits with the pen trajectories a person drew over them.

The source folder (``../shared/data/amnist``, see its README) holds ``images.npz`` and one JSON
file per image. The import brings images to the dataset's size with the trajectories transformed
consistently, turns the time stamps into samples every ``dt``, and fits DMPs and AL-DMPs.

Digits 3 and 5 form the dissertation's a-MNIST training set (train / validation splits by source
image, each image augmented to ``copies`` samples with the affine transforms of 2.5.1.1). All
other digits form a held-out **test** set of real handwriting (split code 2): never augmented,
never to be used for training or tuning.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from dmptools.digits import render as R
from dmptools.digits.generate import assemble, assign_splits
from dmptools.primitives import ALDMP, DMP

TRAIN_DIGITS = (3, 5)
SOURCE_SIZE = 28


def read_trajectory(path: Path) -> tuple[int, int, np.ndarray]:
    """(MNIST index, label, points (n, 3) of x, y in 28 px image pixels and t in ms) of one file."""
    try:
        record = json.loads(Path(path).read_text())
        points = np.asarray(json.loads("[" + record["Path"] + "]"), dtype=np.float64)
        index, label = int(record["Image number"]), int(record["Image shape"])
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ValueError(f"{path}: not an a-MNIST trajectory file ({e})") from e
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 2 or not np.all(np.isfinite(points)):
        raise ValueError(f"{path}: expected at least two finite [x, y, t] triples")
    return index, label, points


def repair_times(t_ms: np.ndarray) -> np.ndarray:
    """Seconds from the first sample, strictly increasing: a step that is not positive (or more
    than ten typical steps long) is replaced by the median step. Two source files have such
    irregular stamps (image_30508 at its start, image_30740 in the middle); the pen order of the
    points is kept."""
    steps = np.diff(t_ms)
    typical = np.median(steps[steps > 0])
    steps = np.where((steps > 0) & (steps < 10 * typical), steps, typical)
    return np.concatenate([[0.0], np.cumsum(steps)]) / 1000.0


def resample(points_xy: np.ndarray, t: np.ndarray, dt: float) -> np.ndarray:
    """Linear interpolation of the pen at t_i = i dt, i = 0 .. ceil(t_end / dt): the last sample is
    the last pen point (held there past t_end)."""
    ti = np.arange(int(np.ceil(t[-1] / dt - 1e-9)) + 1) * dt
    return np.stack([np.interp(ti, t, points_xy[:, k]) for k in range(2)], -1)


def rescale_points(points_xy: np.ndarray, source: int, size: int) -> np.ndarray:
    """a-MNIST points (pixel-corner coordinates of the ``source`` px image: the ink of pixel
    column c lies around x = c + 0.5) -> pixel-centre coordinates of the ``size`` px image, with
    the same scaling as cv2.resize. The half pixel was measured: the ink along the annotations
    peaks when they are shifted by -0.5 source px."""
    return points_xy * (size / source) - 0.5


def import_amnist(source: str | Path, image_size: int = 40, dt: float = 0.01, copies: int = 10,
                  split_fractions: tuple[float, ...] = (0.85, 0.15), seed: int = 0,
                  progress: Callable[[int], None] | None = None, train_digits_only: bool = False):
    """Reads a-MNIST from ``source`` and returns a DigitDataset (see the module docstring).

    ``train_digits_only``: only digits 3 and 5 (the dissertation's a-MNIST, Table 2.2); then
    ``split_fractions`` may hold three shares, (train, validation, test) by source image."""
    source = Path(source)
    if not (source / "images.npz").is_file() or not (source / "trajectories").is_dir():
        raise FileNotFoundError(f"{source} does not look like the a-MNIST folder (images.npz and trajectories/)")
    if copies < 1:
        raise ValueError(f"copies must be >= 1, got {copies}")
    n_shares = (2, 3) if train_digits_only else (2,)
    if len(split_fractions) not in n_shares or min(split_fractions) < 0 or abs(sum(split_fractions) - 1) > 1e-9:
        raise ValueError(f"split_fractions must be {' or '.join(map(str, n_shares))} non-negative shares summing to 1 "
                         f"(a test share of digits 3 and 5 needs train_digits_only), got {split_fractions}")
    with np.load(source / "images.npz", allow_pickle=False) as z:
        index, labels, images = z["index"], z["labels"], z["images"]
    if images.shape[1:] != (SOURCE_SIZE, SOURCE_SIZE):
        raise ValueError(f"a-MNIST images must be {SOURCE_SIZE}x{SOURCE_SIZE}, got {images.shape[1:]}")
    row_of = {int(k): r for r, k in enumerate(index)}
    files = sorted((source / "trajectories").glob("image_*.json"), key=lambda p: int(p.stem.split("_")[1]))
    out_images, out_labels, out_traj, groups = [], [], [], []
    c = (image_size - 1) / 2
    for f in files:
        mnist_index, label, pts = read_trajectory(f)
        if train_digits_only and label not in TRAIN_DIGITS:
            continue
        if mnist_index not in row_of:
            raise ValueError(f"{f}: image {mnist_index} is not in images.npz")
        r = row_of[mnist_index]
        if int(labels[r]) != label:
            raise ValueError(f"{f}: label {label} disagrees with images.npz ({labels[r]})")
        img = cv2.resize(images[r].astype(np.float32) / 255.0, (image_size, image_size), interpolation=cv2.INTER_LINEAR)
        traj = resample(rescale_points(pts[:, :2], SOURCE_SIZE, image_size), repair_times(pts[:, 2]), dt)
        if len(traj) < 3:
            continue  # shorter than two time steps: nothing to fit
        n = copies if label in TRAIN_DIGITS else 1
        for copy in range(n):
            if copy == 0:
                im, tr = img, traj
            else:
                M = R.random_affine(np.random.default_rng([seed, mnist_index, copy]), (c, c))
                im, tr = R.apply_affine_image(M, img), R.apply_affine_points(M, traj)
            out_images.append(im)
            out_traj.append(tr)
            out_labels.append(label)
            groups.append(mnist_index)
        if progress:
            progress(1)
    labels_arr, groups = np.asarray(out_labels, np.int64), np.asarray(groups)
    train = np.isin(labels_arr, TRAIN_DIGITS)
    split = np.full(len(labels_arr), 2, np.int8)
    fractions = (*split_fractions, 0.0)[:3]
    split[train] = assign_splits(labels_arr[train], fractions, np.random.default_rng([seed, 7]), groups[train])
    manifest = {"variant": "a-mnist", "seed": seed, "source": str(source),
                "settings": {"image_size": image_size, "dt": dt, "copies": copies, "train_digits": list(TRAIN_DIGITS),
                             "split_fractions": list(split_fractions), "train_digits_only": train_digits_only},
                "note": ("split 2 (test) holds a share of the images of digits 3 and 5" if train_digits_only else
                         "split 2 (test) is real handwriting held out from training and tuning")}
    return assemble(np.stack(out_images), labels_arr, out_traj, split, manifest, DMP(dt=dt, fit_method="trajectory"),
                    ALDMP())
