"""Import of the real a-MNIST handwriting (read from ../shared/data/amnist; skipped without it)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from dmptools.digits.amnist import read_trajectory, repair_times

SOURCE = Path(__file__).resolve().parents[2] / "shared" / "data" / "amnist"
pytestmark = pytest.mark.skipif(not (SOURCE / "images.npz").is_file(), reason="a-MNIST not available")


@pytest.fixture(scope="module")
def amnist():
    from dmptools.digits.amnist import import_amnist

    return import_amnist(SOURCE, copies=3, seed=0)


def along(img, traj):
    return cv2.remap(img, traj[:, 0].astype(np.float32)[None], traj[:, 1].astype(np.float32)[None], cv2.INTER_LINEAR)[0]


def test_held_out_digits_are_test_only_and_never_augmented(amnist):
    test = amnist.split == 2
    held_out = ~np.isin(amnist.labels, (3, 5))
    assert np.all(test[held_out]) and held_out.sum() == 4160  # every held-out image exactly once, in test
    # the test share of the 3s and 5s: 15 % of their images, originals only
    n35 = int((test & ~held_out).sum())
    assert abs(n35 - 0.15 * 1044) <= 2
    assert (~test).sum() == 3 * (1044 - n35) and set(np.unique(amnist.split[~test])) == {0, 1}


def test_augmented_copies_stay_in_the_split_of_their_source(amnist):
    train35 = np.flatnonzero(amnist.split != 2)
    # copies of one source are consecutive: original then its affine copies
    codes = amnist.split[train35].reshape(-1, 3)
    assert np.all(codes == codes[:, :1])
    # a test 3 or 5 is not one of the training images, moved
    test35 = np.flatnonzero((amnist.split == 2) & np.isin(amnist.labels, (3, 5)))
    train_images = amnist.images[train35[::3]].reshape(len(train35) // 3, -1)
    for j in test35[:20]:
        assert np.abs(train_images - amnist.images[j].reshape(-1)).max(1).min() > 0.1


def test_trajectories_follow_the_ink_after_resizing_and_augmentation(amnist):
    train35 = np.flatnonzero(amnist.split != 2).reshape(-1, 3)[:200]
    orig = [along(amnist.images[j], amnist.trajectories[j]).mean() for j in train35[:, 0]]
    aug = [along(amnist.images[j], amnist.trajectories[j]).mean() for j in train35[:, 1:].reshape(-1)]
    assert np.mean(orig) > 0.5  # the person drew over the digit
    assert abs(np.mean(aug) - np.mean(orig)) < 0.05  # image and trajectory moved together
    assert amnist.images.shape[1:] == (40, 40)


def test_imported_trajectories_are_centred_on_the_ink(amnist):
    """The ink along the pen paths peaks within a fraction of a pixel of zero offset (measured
    about -0.1 px: annotation bias); reading the pixel-corner source coordinates as centres would
    put the peak at -0.7 px."""
    originals = np.flatnonzero(amnist.split == 2)[::10]
    ink = {d: np.mean([along(amnist.images[j], amnist.trajectories[j] + d).mean() for j in originals])
           for d in [(0, 0), (0.5, 0), (-0.5, 0), (0, 0.5), (0, -0.5)]}
    assert max(ink, key=ink.get) == (0, 0), ink


def test_resampling_keeps_the_last_pen_point():
    from dmptools.digits.amnist import resample

    xy = np.array([[0.0, 0.0], [1.0, 2.0], [3.0, 3.0]])
    out = resample(xy, np.array([0.0, 0.013, 0.034]), 0.01)
    np.testing.assert_array_equal(out[0], xy[0])
    np.testing.assert_array_equal(out[-1], xy[-1])
    assert len(out) == 5


def test_time_stamps_become_dt_samples():
    _, _, pts = read_trajectory(SOURCE / "trajectories" / "image_30508.json")  # irregular stamps
    t = repair_times(pts[:, 2])
    assert t[0] == 0 and np.all(np.diff(t) > 0)
    _, _, regular = read_trajectory(SOURCE / "trajectories" / "image_0.json")
    np.testing.assert_allclose(repair_times(regular[:, 2]) * 1000, regular[:, 2] - regular[0, 2])


def test_fits_of_real_handwriting(amnist):
    # DMP fits of human trajectories (which do not start at rest) stay within a few pixels;
    # measured median 0.22 px, 99th percentile 0.73 px (docs/datasets.md)
    assert np.median(amnist.dmp_error) < 0.5 and np.percentile(amnist.dmp_error, 99) < 1.2


def test_bad_source_is_reported(tmp_path):
    from dmptools.digits.amnist import import_amnist

    with pytest.raises(FileNotFoundError, match="a-MNIST folder"):
        import_amnist(tmp_path)
    for text, message in (('{"Path": 3}', r"bad.json: field 'Path' must be text, got 3"),
                          ('[1]', r"bad.json: not an a-MNIST trajectory file \(a JSON object was expected\)"),
                          ('{"Path": "[1, 2, 3], [4, 5, 6]", "Image number": 7, "Image shape": "three"}',
                           r"bad.json: field 'Image shape' must be a whole number, got 'three'"),
                          ('{"Path": "[1, 2, 3], [4, 5", "Image number": 7, "Image shape": 3}',
                           r"bad.json: field 'Path' is not a list of \[x, y, t\] triples"),
                          ('{"Path": 3', "not an a-MNIST trajectory file")):
        (tmp_path / "bad.json").write_text(text)
        with pytest.raises(ValueError, match=message):
            read_trajectory(tmp_path / "bad.json")


def test_the_dissertations_a_mnist_has_its_own_test_share():
    """Table 2.2's a-MNIST column: digits 3 and 5 only, split by source image into train,
    validation and test, the copies of an image in the split of their source."""
    from dmptools.digits.amnist import import_amnist

    data = import_amnist(SOURCE, copies=2, split_fractions=(0.7, 0.15, 0.15), train_digits_only=True)
    assert set(np.unique(data.labels)) == {3, 5} and len(data) == 2 * 1044
    codes = data.split.reshape(-1, 2)
    assert np.all(codes == codes[:, :1])
    share = np.bincount(codes[:, 0], minlength=3) / len(codes)
    assert np.allclose(share, (0.7, 0.15, 0.15), atol=0.02)
    with pytest.raises(ValueError, match="2 or 3 non-negative shares"):
        import_amnist(SOURCE, split_fractions=(0.7, 0.4))


def test_table_2_2_can_split_by_copy_and_resample_to_one_timing():
    """The two factors of the Table 2.2 experiment: copies of one image spread over the splits as
    the dissertation split its samples, and the people's timing replaced by one common timing on
    the same pen path."""
    from dmptools.digits.amnist import COMMON_SAMPLES, import_amnist
    from dmptools.digits.assemble import uniform_path

    by_copy = import_amnist(SOURCE, copies=4, train_digits_only=True, split_by="copy")
    codes = by_copy.split.reshape(-1, 4)
    mixed = (codes.min(1) != codes.max(1)).mean()
    assert mixed > 0.5  # most images have copies in two splits
    share = np.bincount(by_copy.split, minlength=3) / len(by_copy)
    assert np.allclose(share, (0.7, 0.15, 0.15), atol=0.01)
    # a test copy has a training copy of its own image: the same trajectory under a mild affine map
    assert ((codes == 2).any(1) & (codes == 0).any(1)).sum() > 100

    human = import_amnist(SOURCE, copies=1, train_digits_only=True)
    common = import_amnist(SOURCE, copies=1, train_digits_only=True, timing="common")
    assert np.array_equal(human.split, common.split) and np.array_equal(human.images, common.images)
    lengths = {len(t) for t in common.trajectories}
    assert lengths == {COMMON_SAMPLES} and len({len(t) for t in human.trajectories}) > 50
    for a, b in zip(human.trajectories[:50], common.trajectories[:50]):
        assert np.abs(a[0] - b[0]).max() < 1e-4 and np.abs(a[-1] - b[-1]).max() < 1e-4  # same ends
        dense = uniform_path(a, 4000)  # every common sample lies on the pen's path
        assert np.linalg.norm(b[:, None] - dense[None], axis=2).min(1).max() < 0.1  # corners cut by 200 path points
    assert common.manifest["settings"]["timing"] == "common"
    with pytest.raises(ValueError, match="only for train_digits_only"):
        import_amnist(SOURCE, split_by="copy")
    with pytest.raises(ValueError, match="timing must be one of human, common"):
        import_amnist(SOURCE, timing="fast")


@pytest.mark.parametrize("copies", [0, 10**6, 2.5, True])
def test_a_copy_count_no_run_needs_is_refused_before_reading(copies, tmp_path):
    with pytest.raises(ValueError, match="copies must be a whole number from 1 to 1000"):
        from dmptools.digits.amnist import import_amnist

        import_amnist(tmp_path, copies=copies)  # refused before the (missing) files are looked at
