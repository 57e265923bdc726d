"""A PNG grid of dataset samples with their trajectories drawn over the images (cf. Fig. 2.9-2.16)."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from dmptools.digits.dataset import DigitDataset
from dmptools.fileio import atomic_file


def preview_grid(data: DigitDataset, per_digit: int = 8, scale: int = 4) -> np.ndarray:
    """BGR uint8 image: one row per digit present, ``per_digit`` samples each, every image
    enlarged ``scale`` times with its trajectory in blue (start marked by a red dot)."""
    rows = []
    for digit in np.unique(data.labels):
        idx = np.flatnonzero(data.labels == digit)[:per_digit]
        tiles = [_tile(data, j, scale) for j in idx]
        h, w = tiles[0].shape[:2]
        tiles += [np.zeros((h, w, 3), np.uint8)] * (per_digit - len(tiles))
        rows.append(np.concatenate(tiles, axis=1))
    return np.concatenate(rows, axis=0)


def _tile(data: DigitDataset, j: int, scale: int) -> np.ndarray:
    img = data.images[j]
    lo, hi = float(img.min()), float(img.max())
    grey = np.clip((img - lo) / max(hi - lo, 1e-6) * 255, 0, 255).astype(np.uint8)
    big = cv2.cvtColor(cv2.resize(grey, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST), cv2.COLOR_GRAY2BGR)
    traj = data.traj_points[data.traj_offsets[j] : data.traj_offsets[j + 1]]
    pts = np.round(((traj + 0.5) * scale - 0.5) * 16).astype(np.int32).reshape(-1, 1, 2)
    cv2.polylines(big, [pts], False, (255, 80, 0), 1, cv2.LINE_AA, shift=4)
    cv2.circle(big, tuple(int(v) for v in pts[0, 0]), 3 * 16, (0, 0, 255), -1, cv2.LINE_AA, shift=4)
    cv2.rectangle(big, (0, 0), (big.shape[1] - 1, big.shape[0] - 1), (60, 60, 60), 1)
    return big


def write_preview(data: DigitDataset, path: str | os.PathLike, per_digit: int = 8, scale: int = 4) -> Path:
    """Writes the preview grid as a PNG, atomically."""
    path = Path(path)
    ok, buf = cv2.imencode(".png", preview_grid(data, per_digit, scale))
    if not ok:
        raise RuntimeError("PNG encoding failed")
    with atomic_file(path) as f:
        f.write(buf.tobytes())
    return path


def comparison_grid(real: dict[int, np.ndarray], generated: dict[int, np.ndarray], scale: int = 3) -> np.ndarray:
    """Grey uint8 image: for each digit a row of real images above a row of generated ones,
    e.g. a-MNIST 3s and 5s beside the natural family's (docs/datasets.md)."""
    rows = []
    for d in real:
        for images in (real[d], generated[d]):
            row = np.concatenate([np.clip(im, 0, 1) for im in images], axis=1)
            rows.append(cv2.resize((row * 255).astype(np.uint8), None, fx=scale, fy=scale,
                                   interpolation=cv2.INTER_NEAREST))
        rows.append(np.full((scale * 2, rows[-1].shape[1]), 90, np.uint8))
    return np.concatenate(rows[:-1], axis=0)
