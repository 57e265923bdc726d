"""The classifier transfer (docs/datasets.md): what it counts agrees with what it reports
(read from ../shared/data/amnist; skipped without it)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

SOURCE = Path(__file__).resolve().parents[2] / "shared" / "data" / "amnist"
pytestmark = pytest.mark.skipif(not (SOURCE / "images.npz").is_file(), reason="a-MNIST not available")


def test_the_transfer_figures_are_the_counts_of_what_each_digit_was_read_as():
    from dmptools.evaluation.transfer import amnist_train_digit_images, classifier_transfer

    torch.set_num_threads(1)
    r = classifier_transfer("s-mnist", SOURCE, seed=0, n_per_digit=100)  # 700 training images
    assert r["train_images"] == 700
    _, labels = amnist_train_digit_images(SOURCE)
    read = {int(d): np.asarray(c) for d, c in r["amnist_read_as"].items()}
    assert {d: c.sum() for d, c in read.items()} == {d: (labels == d).sum() for d in (3, 5)}
    for d, c in read.items():
        assert r[f"amnist_{d}"] == pytest.approx(c[d] / c.sum())
    assert r["amnist_3_5"] == pytest.approx(sum(c[d] for d, c in read.items()) / len(labels))
    sm = np.array([r["smnist_read_as"][str(d)] for d in range(10)])
    assert r["smnist_test"] == pytest.approx(np.trace(sm) / sm.sum())
    assert r["smnist_test"] > 0.5  # trained on its own family, far above chance (0.1)
