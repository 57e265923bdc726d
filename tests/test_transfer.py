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
    from dmptools.evaluation.transfer import Protocol, amnist_train_digit_images, classifier_transfer, held_out_transfer

    torch.set_num_threads(1)
    r = classifier_transfer("s-mnist", SOURCE, seed=0, protocol=Protocol(n_per_digit=100))  # 700 training images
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
    # the tuning figure on affine copies of the 3s and 5s is the test's (the same classifier, the same copies)
    held = held_out_transfer("s-mnist", SOURCE, seed=0, copies=5, protocol=Protocol(n_per_digit=100))
    assert r["amnist_3_5_affine"] == held["affine"]["3_5"] and r["amnist_3_5"] == held["originals"]["3_5"]


def test_the_held_out_check_reads_every_real_digit_and_the_copies_gen_data_amnist_makes():
    from dmptools.digits.amnist import import_amnist
    from dmptools.evaluation import transfer

    index, labels, images = transfer.read_images(SOURCE / "images.npz")
    data = import_amnist(SOURCE, copies=3, train_digits_only=True)
    first = int(np.flatnonzero(np.isin(labels, (3, 5)))[0])  # the import's first image
    own = transfer.affine_copies(transfer.source_image(images[first], 40)[None], index[first:first + 1], 2)
    assert np.allclose(own, data.images[1:3], atol=1e-6)  # its copies 1 and 2

    torch.set_num_threads(1)
    r = transfer.held_out_transfer("s-mnist", SOURCE, seed=0, copies=1, protocol=transfer.Protocol(n_per_digit=50,
                                                                                                   epochs=1))
    counts = np.bincount(labels, minlength=10)
    held = [d for d in range(10) if d not in (3, 5)]
    for name in ("originals", "affine"):
        by = r[name]["by_digit"]
        assert set(by) == {str(d) for d in range(10)} and all(0 <= v <= 1 for v in by.values())
        assert r[name]["held_out"] == pytest.approx(sum(by[str(d)] * counts[d] for d in held) / counts[held].sum())
        assert r[name]["3_5"] == pytest.approx((by["3"] * counts[3] + by["5"] * counts[5]) / (counts[3] + counts[5]))
