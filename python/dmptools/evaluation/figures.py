"""Overlay figures: images with the test trajectory in blue and the predicted one in red
(like Fig. 2.17, 2.20 and, one row per image size, Fig. 2.23)."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from dmptools.fileio import atomic_file

BLUE, RED = (255, 90, 0), (0, 0, 255)  # BGR


def overlay_tile(image: np.ndarray, target: np.ndarray | None, predicted: np.ndarray | None,
                 tile: int = 160) -> np.ndarray:
    """One BGR uint8 tile of ``tile`` x ``tile`` px: the grey image (contrast stretched) with the
    paths drawn over it at the same scale."""
    h, w = image.shape
    scale = tile / max(h, w)
    lo, hi = float(np.min(image)), float(np.max(image))
    grey = np.clip((image - lo) / max(hi - lo, 1e-6) * 255, 0, 255).astype(np.uint8)
    big = cv2.resize(grey, (int(round(w * scale)), int(round(h * scale))),
                     interpolation=cv2.INTER_NEAREST if scale >= 1 else cv2.INTER_AREA)
    canvas = np.zeros((tile, tile, 3), np.uint8)
    canvas[: big.shape[0], : big.shape[1]] = cv2.cvtColor(big, cv2.COLOR_GRAY2BGR)
    for path, colour in ((target, BLUE), (predicted, RED)):
        if path is None or len(path) == 0:
            continue
        pts = np.round(((np.asarray(path) + 0.5) * scale - 0.5) * 16).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(canvas, [pts], False, colour, 1, cv2.LINE_AA, shift=4)
    cv2.rectangle(canvas, (0, 0), (tile - 1, tile - 1), (60, 60, 60), 1)
    return canvas


def grid(rows: list[list[np.ndarray]]) -> np.ndarray:
    """Tiles laid out row by row; short rows are padded with black tiles."""
    width = max(len(r) for r in rows)
    t = rows[0][0].shape[0]
    return np.concatenate([np.concatenate(r + [np.zeros((t, t, 3), np.uint8)] * (width - len(r)), axis=1)
                           for r in rows], axis=0)


def pick_per_label(labels: np.ndarray, per_label: int) -> list[np.ndarray]:
    """Positions of the first ``per_label`` samples of each label present, one array per label."""
    return [np.flatnonzero(labels == k)[:per_label] for k in np.unique(labels)]


def write_png(image: np.ndarray, path: str | os.PathLike) -> Path:
    """Writes a BGR uint8 image as PNG, atomically."""
    ok, buf = cv2.imencode(".png", image)
    if not ok:
        raise RuntimeError("PNG encoding failed")
    with atomic_file(path) as f:
        f.write(buf.tobytes())
    return Path(path)
