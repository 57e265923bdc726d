"""Does synthetic training transfer to real handwriting? The digit classifier of section 2.4.2
trained on generated digits, measured on real a-MNIST images of digits 3 and 5.

``classifier_transfer`` reads only digits 3 and 5: they are the dissertation's a-MNIST training
digits, on which a generator may be tuned. The other eight a-MNIST digits are a held-out test that
it never looks at (docs/datasets.md). ``held_out_transfer`` is the test: the same classifier on
every real digit, the originals and affine copies as ``gen-data amnist`` makes them; run it on
seeds never used in tuning, and never tune on it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dmptools.digits import render as R
from dmptools.digits.amnist import TRAIN_DIGITS, copy_map, read_images, source_image
from dmptools.digits.generate import DigitSettings, generate_digits
from dmptools.nets.classifier import DigitClassifier, predict, train_classifier

@dataclass(frozen=True)
class Protocol:
    """How the transfer classifier is trained: digits per class (2,000: 14,000 training images),
    epochs and SGD settings."""

    n_per_digit: int = 2000
    epochs: int = 5
    lr: float = 0.05
    momentum: float = 0.9


def amnist_train_digit_images(source: str | os.PathLike, image_size: int = 40, copies: int = 0
                              ) -> tuple[np.ndarray, np.ndarray]:
    """The real images of digits 3 and 5 resized as ``gen-data amnist`` does: the originals (no
    augmentation), or with ``copies`` their affine copies instead, image by image."""
    index, x, labels = _train_digit_originals(source, image_size)
    if copies:
        return affine_copies(x, index, copies), np.repeat(labels, copies)
    return x, labels


def _train_digit_originals(source: str | os.PathLike, image_size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(MNIST index, image, label) of the real 3s and 5s, resized as ``gen-data amnist`` does."""
    index, labels, images = read_images(Path(source) / "images.npz")
    keep = np.isin(labels, TRAIN_DIGITS)
    return index[keep], np.stack([source_image(a, image_size) for a in images[keep]]), labels[keep].astype(np.int64)


def protocol_classifier(style: str, seed: int = 0, protocol: Protocol = Protocol(),
                        image_size: int = 40, natural: dict | None = None) -> tuple[DigitClassifier, int]:
    """The classifier trained by ``protocol`` on the train split of generated ``style`` digits, and
    the number of training images; ``natural``: the natural family's tables overridden
    (``DigitSettings.natural``)."""
    train = generate_digits(DigitSettings(style=style, n_per_digit=protocol.n_per_digit, image_size=image_size,
                                          seed=seed, natural=natural))
    idx = train.indices("train")
    clf = train_classifier(train.images[idx], train.labels[idx], epochs=protocol.epochs, lr=protocol.lr,
                           momentum=protocol.momentum, seed=seed)
    return clf, len(idx)


def classifier_transfer(style: str, amnist: str | os.PathLike, seed: int = 0, protocol: Protocol = Protocol(),
                        image_size: int = 40, natural: dict | None = None, copies: int = 5) -> dict:
    """Trains the classifier on the train split of generated ``style`` digits (``natural``: with
    the natural family's tables overridden) and returns its accuracy on the real a-MNIST 3s and 5s
    (and on ``copies`` affine copies of each, as ``held_out_transfer`` makes them) and on
    generated s-MNIST test digits."""
    clf, n_train = protocol_classifier(style, seed, protocol, image_size, natural)
    index, real, real_labels = _train_digit_originals(amnist, image_size)
    smnist = generate_digits(DigitSettings(n_per_digit=200, image_size=image_size, seed=seed + 1))
    t = smnist.indices("test")
    real_pred, sm_pred, sm_labels = predict(clf, real), predict(clf, smnist.images[t]), smnist.labels[t]
    out = {"style": style, "seed": seed, "train_images": n_train,
           "amnist_3_5": float((real_pred == real_labels).mean()),
           "smnist_test": float((sm_pred == sm_labels).mean())}
    for d in TRAIN_DIGITS:
        out[f"amnist_{d}"] = float((real_pred[real_labels == d] == d).mean())
    if copies:
        moved = affine_copies(real, index, copies)  # the same copies as held_out_transfer's
        out["amnist_3_5_affine"] = float((predict(clf, moved) == np.repeat(real_labels, copies)).mean())
    # what each real digit and each s-MNIST digit was read as (counts over 0..9): where tuning looks
    out["amnist_read_as"] = {str(d): np.bincount(real_pred[real_labels == d], minlength=10).tolist()
                             for d in TRAIN_DIGITS}
    out["smnist_read_as"] = {str(d): np.bincount(sm_pred[sm_labels == d], minlength=10).tolist() for d in range(10)}
    return out


def affine_copies(images: np.ndarray, index: np.ndarray, copies: int, seed: int = 0) -> np.ndarray:
    """``copies`` affine copies of each image (copies 1 .. copies of ``gen-data amnist``: the maps of
    2.5.1.1 drawn from [seed, MNIST index, copy]), (len(images) * copies, H, W) image by image."""
    return np.stack([R.apply_affine_image(copy_map(seed, k, j, images.shape[1]), img)
                     for img, k in zip(images, index) for j in range(1, copies + 1)])


def held_out_transfer(style: str, amnist: str | os.PathLike, seed: int, copies: int = 5,
                      protocol: Protocol = Protocol(), image_size: int = 40, natural: dict | None = None) -> dict:
    """The ``protocol`` classifier of ``style`` digits (``natural``: the natural family's tables
    overridden) on every real a-MNIST digit: the 3s and 5s and the held-out digits, each as
    originals and as ``copies`` affine copies per image. Accuracies, overall and per digit."""
    clf, n_train = protocol_classifier(style, seed, protocol, image_size, natural)
    index, labels, images = read_images(Path(amnist) / "images.npz")
    x = np.stack([source_image(a, image_size) for a in images])
    sets = {"originals": (x, labels), "affine": (affine_copies(x, index, copies), np.repeat(labels, copies))}
    out = {"style": style, "seed": seed, "train_images": n_train, "copies": copies}
    for name, (imgs, lab) in sets.items():
        pred = predict(clf, imgs)
        right = pred == lab
        train = np.isin(lab, TRAIN_DIGITS)
        out[name] = {"3_5": float(right[train].mean()), "held_out": float(right[~train].mean()),
                     "by_digit": {str(d): float(right[lab == d].mean()) for d in np.unique(lab)}}
    return out
