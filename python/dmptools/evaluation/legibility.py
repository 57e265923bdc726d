"""Legibility: is a trajectory, drawn the way a scanned digit looks, read as its digit?

The judge renders every path it reads the same way, whatever its source (a prediction, a
generated digit, a person's a-MNIST trajectory): framed as MNIST frames a digit (its bounding box
scaled to 20 of 28 px, its centre of mass at the centre) and drawn with an MNIST-like pen
(``SCAN``). Position and size are thereby taken out: the judge reads shape only.

It is a digit classifier (2.4.2) trained on generated data alone, never on a-MNIST: the
trajectories of both generated families (s-MNIST and natural) rendered that way with a varied pen
and small rotations and shears (``JUDGE``). The share of the people's own a-MNIST trajectories it
reads as their digit is the human ceiling every report prints beside the share of predictions
(docs/evaluation.md gives it for three judge seeds).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from dmptools.digits import natural, render as R
from dmptools.digits.generate import DigitSettings, generate_digits
from dmptools.fileio import atomic_file
from dmptools.nets.classifier import DigitClassifier, predict, train_classifier

SIDE = natural.MNIST_SIZE  # the judge reads 28 x 28 images, as MNIST's
# The pen of the canonical rendering (px of the 28 px image) and the ranges of the training pens
SCAN = {"width": 2.0, "blur": 0.4, "gain": 1.3}
JUDGE = {"styles": ("natural", "s-mnist"), "n_per_digit": 1000, "seed": 20261217, "epochs": 10, "lr": 0.05,
         "momentum": 0.9, "width": (1.3, 2.8), "blur": (0.25, 0.55), "gain": (1.1, 1.5), "rotation_deg": 10.0,
         "shear": 0.15, "shift": 1.5}


def scan_image(path: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
    """One path (n, 2), in any pixel frame, as a (28, 28) float32 scan-like image: MNIST's framing
    and the ``SCAN`` pen; with ``rng``, a random pen, rotation, shear and shift of ``JUDGE``'s
    ranges (the judge's training images)."""
    p = np.asarray(path, np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 1 or not np.isfinite(p).all():
        raise ValueError(f"a path must be a finite (n, 2) array, got shape {p.shape}")
    width, blur, gain = SCAN["width"], SCAN["blur"], SCAN["gain"]
    if rng is not None:
        j = JUDGE
        width, blur, gain = rng.uniform(*j["width"]), rng.uniform(*j["blur"]), rng.uniform(*j["gain"])
        m = R.random_affine(rng, tuple(p.mean(0)), shift=0.0, rotation_deg=j["rotation_deg"], scale=0.0,
                            shear=j["shear"])
        p = R.apply_affine_points(m, p)
    p = natural.mnist_frame(p, SIDE, width)
    if rng is not None:
        p = natural.place(p, SIDE, width, rng.uniform(-JUDGE["shift"], JUDGE["shift"], 2))
    return np.clip(gain * R.render(p, SIDE, width, blur), 0.0, 1.0).astype(np.float32)


def render_paths(paths: Sequence[np.ndarray], rng: np.random.Generator | None = None) -> np.ndarray:
    """Scan-like images (B, 28, 28) of paths (see :func:`scan_image`)."""
    return np.stack([scan_image(p, rng) for p in paths]) if len(paths) else np.zeros((0, SIDE, SIDE), np.float32)


def train_judge(settings: dict | None = None) -> DigitClassifier:
    """The judge trained by ``settings`` (default ``JUDGE``) on generated trajectories only, on one
    thread: the same judge in every process of a machine (a classifier trained on two threads
    differs, and its ceiling with it, by up to 3 points)."""
    j = {**JUDGE, **(settings or {})}
    images, labels = [], []
    for k, style in enumerate(j["styles"]):
        data = generate_digits(DigitSettings(style=style, n_per_digit=j["n_per_digit"], seed=j["seed"] + k))
        images.append(render_paths(data.trajectories, np.random.default_rng([j["seed"], k])))
        labels.append(data.labels)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return train_classifier(np.concatenate(images), np.concatenate(labels), epochs=j["epochs"], lr=j["lr"],
                                momentum=j["momentum"], seed=j["seed"])
    finally:
        torch.set_num_threads(threads)


def judge_settings() -> dict:
    """Every setting the judge depends on, JSON-able (its cache key and the reports' record)."""
    return {k: list(v) if isinstance(v, tuple) else v for k, v in {**JUDGE, "scan": SCAN, "side": SIDE}.items()}


def legibility_judge(cache: str | os.PathLike | None = None) -> DigitClassifier:
    """The judge of ``JUDGE``'s settings. With ``cache``, its weights are stored there (tensors
    only, loaded with weights_only) and reused while the settings match."""
    meta = judge_settings()
    if cache is not None and Path(cache).is_file():
        try:
            saved = torch.load(cache, map_location="cpu", weights_only=True)
            if saved.get("meta") == meta:
                model = DigitClassifier(SIDE)
                model.load_state_dict(saved["state_dict"])
                return model.eval()
        except Exception:  # a damaged cache is rebuilt, never trusted
            pass
    model = train_judge()
    if cache is not None:
        with atomic_file(cache) as f:
            torch.save({"meta": meta, "state_dict": model.state_dict()}, f)
    return model


def read_as(judge: DigitClassifier, paths: Sequence[np.ndarray]) -> np.ndarray:
    """The digit the judge reads in each path, (B,) int64."""
    return predict(judge, render_paths(paths))
