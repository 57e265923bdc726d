"""Legibility: is a predicted trajectory, drawn the way the generator draws, read as its digit?

Each path is rendered as a clean s-MNIST image (2 px pen, Gaussian filter 0.8 px, for 40 px
images) and classified by a digit classifier trained on clean generated digits (never on the
evaluated data). The share of paths read as their true digit, beside the same share for the test
trajectories themselves, says how much of a digit's identity a prediction keeps.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch

from dmptools.digits.generate import DigitSettings, generate_digits
from dmptools.digits.render import render
from dmptools.fileio import atomic_file
from dmptools.nets.classifier import DigitClassifier, train_classifier

CLASSIFIER = {"n_per_digit": 300, "seed": 20261214, "epochs": 5, "lr": 0.05, "momentum": 0.9}


def render_paths(paths: list[np.ndarray], image_size: int = 40) -> np.ndarray:
    """Clean images (B, size, size) of paths given in pixels of a ``image_size`` digit image."""
    k = image_size / 40
    return np.stack([render(np.asarray(p, np.float64), image_size, 2.0 * k, 0.8 * k) for p in paths])


def clean_classifier(image_size: int = 40, cache: str | os.PathLike | None = None) -> DigitClassifier:
    """The digit classifier of section 2.4.2 trained on clean generated digits (``CLASSIFIER``
    settings: 300 per digit, SGD lr 0.05, momentum 0.9, 5 epochs). With ``cache``, its weights
    are stored there (tensors only) and reused when the settings match."""
    meta = {**CLASSIFIER, "image_size": image_size}
    if cache is not None and Path(cache).is_file():
        try:
            saved = torch.load(cache, map_location="cpu", weights_only=True)
            if saved.get("meta") == meta:
                model = DigitClassifier(image_size)
                model.load_state_dict(saved["state_dict"])
                return model.eval()
        except Exception:  # a damaged cache is rebuilt, never trusted
            pass
    c = CLASSIFIER
    data = generate_digits(DigitSettings(n_per_digit=c["n_per_digit"], image_size=image_size, seed=c["seed"]))
    model = train_classifier(data.images, data.labels, epochs=c["epochs"], lr=c["lr"], momentum=c["momentum"],
                             seed=c["seed"])
    if cache is not None:
        with atomic_file(cache) as f:
            torch.save({"meta": meta, "state_dict": model.state_dict()}, f)
    return model


@torch.no_grad()
def read_as(classifier: DigitClassifier, paths: list[np.ndarray], image_size: int = 40) -> np.ndarray:
    """The digit the classifier reads in each rendered path, (B,) int64."""
    images = torch.as_tensor(render_paths(paths, image_size))
    return torch.cat([classifier(x).argmax(1) for x in images.split(512)]).numpy()
