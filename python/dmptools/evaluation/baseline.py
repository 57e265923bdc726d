"""The class-template baseline of the real-handwriting benchmark: a trajectory that knows the digit's
class and where its ink lies, but not its shape.

For each digit the template is the mean generated trajectory of that class (natural family: the
people's writing order and direction), each sample resampled to ``TEMPLATE["points"]`` points of
equal arc length and scaled to the unit square before averaging. For an image it is placed and
scaled (x and y separately) with the unit square onto the image's ink bounding box, shrunk by the
pen's margin measured on the same generated digits (how far their ink reaches past their pen path). A network that does
not beat this by far is not reading the image's shape.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dmptools.digits.assemble import uniform_path
from dmptools.digits.generate import DigitSettings, generate_digits

TEMPLATE = {"style": "natural", "n_per_digit": 100, "seed": 20261218, "points": 200, "ink_level": 0.5}


@dataclass(frozen=True)
class ClassTemplates:
    """Mean paths per digit in the unit square, (10, points, 2), and the pen margin, px per side."""

    paths: np.ndarray
    margin: float
    image_size: int


def unit_square(path: np.ndarray) -> np.ndarray:
    """The path scaled and moved so that its bounding box is [0, 1] x [0, 1] (a flat axis: 0.5)."""
    lo, span = path.min(0), np.ptp(path, axis=0)
    return np.where(span > 1e-9, (path - lo) / np.maximum(span, 1e-9), 0.5)


def ink_box(image: np.ndarray, level: float = TEMPLATE["ink_level"]) -> np.ndarray:
    """(x0, y0, x1, y1): the pixel centres where the ink (white on dark) reaches ``level`` of its
    peak above the paper; the whole image when it holds no ink."""
    image = np.asarray(image, np.float64)
    rise = image - np.median(image)  # the paper is most of the image
    if not np.isfinite(rise).all() or rise.max() <= 0:
        h, w = image.shape
        return np.array([0.0, 0.0, w - 1.0, h - 1.0])
    rows, cols = np.nonzero(rise >= level * rise.max())
    return np.array([cols.min(), rows.min(), cols.max(), rows.max()], np.float64)


def class_templates(image_size: int = 40) -> ClassTemplates:
    """The templates and margin from ``TEMPLATE``'s generated digits at ``image_size`` px."""
    t = TEMPLATE
    data = generate_digits(DigitSettings(style=t["style"], n_per_digit=t["n_per_digit"], image_size=image_size,
                                         seed=t["seed"]))
    trajectories = data.trajectories
    paths = np.zeros((10, t["points"], 2))
    for d in range(10):
        members = np.flatnonzero(data.labels == d)
        # the plain mean, which fills less than the unit square: a stronger baseline than the mean
        # stretched to fill it (1.36 against 1.46 px on the real 3s and 5s, docs/evaluation.md)
        paths[d] = np.mean([unit_square(uniform_path(trajectories[j], t["points"])) for j in members], axis=0)
    margins = []
    for image, traj in zip(data.images, trajectories):
        box = ink_box(image)
        margins += [traj.min(0) - box[:2], box[2:] - traj.max(0)]
    return ClassTemplates(paths, float(np.median(margins)), image_size)


def template_paths(templates: ClassTemplates, images: np.ndarray, labels: np.ndarray) -> list[np.ndarray]:
    """For each image (B, H, W) the template of its true label on its ink box, in its pixels."""
    images, labels = np.asarray(images), np.asarray(labels)
    if images.ndim != 3 or labels.shape != images.shape[:1]:
        raise ValueError(f"expected images (B, H, W) and labels (B,), got {images.shape} and {labels.shape}")
    if labels.size and (labels.min() < 0 or labels.max() > 9):
        raise ValueError("labels must be digits 0..9")
    out = []
    for image, label in zip(images, labels):
        box = ink_box(image)
        lo, hi = box[:2] + templates.margin, box[2:] - templates.margin
        mid = (box[:2] + box[2:]) / 2
        lo, hi = np.minimum(lo, mid), np.maximum(hi, mid)  # a box thinner than the pen: its centre line
        out.append(lo + templates.paths[int(label)] * (hi - lo))
    return out
