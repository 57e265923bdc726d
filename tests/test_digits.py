"""Synthetic digit datasets: geometry, noise, fits, files, determinism and the command line."""

from __future__ import annotations

import hashlib
import io
import json
import zipfile

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from dmptools.cli import app
from dmptools.digits import DatasetError, DigitSettings, generate_digits, load_dataset
from dmptools.digits import render as R
from dmptools.digits.backgrounds import TEST_SOURCES, TRAIN_SOURCES, background_bank, composite
from dmptools.fileio import write_npz_atomic
from dmptools.digits.assemble import uniform_path

# Fit bounds (max over samples of max |rollout - data|, px), measured on 2000 samples per digit
# (docs/datasets.md). DMP: the digits with corners taken at speed (3, 4, 5) need a pixel;
# AL-DMP: the digits without corners, the ones the dissertation uses with AL-DMPs.
DMP_BOUND = {3: 1.0, 4: 1.4, 5: 0.9}  # 4 has a cusp at the top of its stem, as people write it
DMP_BOUND_SMOOTH = 0.6
ALDMP_BOUND = {0: 0.1, 6: 0.1, 8: 0.1, 9: 0.1}


@pytest.fixture(scope="module")
def plain():
    return generate_digits(DigitSettings(n_per_digit=30, seed=3))


def bilinear(img: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return cv2.remap(img, pts[:, 0].astype(np.float32)[None], pts[:, 1].astype(np.float32)[None], cv2.INTER_LINEAR)[0]


def test_every_trajectory_point_lies_on_the_drawn_digit(plain):
    for j in range(len(plain)):
        traj = plain.trajectories[j]
        assert bilinear(plain.images[j], traj).min() > 0.4, f"sample {j} (digit {plain.labels[j]}) leaves its stroke"
    # and the image is dark away from the trajectory: the digit is drawn where the pen went
    j = 0
    far = np.stack(np.meshgrid(np.arange(40), np.arange(40)), -1).reshape(-1, 2).astype(float)
    dist = np.min(np.linalg.norm(far[:, None] - plain.trajectories[j][None], axis=2), axis=1)
    assert plain.images[j].reshape(-1)[dist > 4].max() < 0.05


def test_trajectory_is_centred_on_the_stroke_to_a_fraction_of_a_pixel(plain):
    """Over the dataset, the ink along the trajectories is highest at zero offset: a half-pixel
    error between rendering and trajectory would move the peak (single thin strokes may not)."""
    ink = {d: np.mean([bilinear(plain.images[j], plain.trajectories[j] + d).mean() for j in range(len(plain))])
           for d in [(0, 0), (0.25, 0), (-0.25, 0), (0, 0.25), (0, -0.25)]}
    assert max(ink, key=ink.get) == (0, 0), ink


def test_trajectories_follow_the_quintic_schedule_and_start_at_rest(plain):
    traj = plain.trajectories[5]
    assert len(traj) == 301
    speed = np.linalg.norm(np.diff(traj, axis=0), axis=1)
    assert speed[0] < 1e-3 and speed[-1] < 1e-3 and speed.max() > 0.2


def test_background_compositing_moves_the_trajectory_with_the_digit(plain):
    bank = background_bank("train", 80)
    rng = np.random.default_rng(0)
    comp, offsets = composite(plain.images[:20], bank, rng, blur_sigma=0.0)
    assert comp.shape == (20, 80, 80)
    for j in range(20):
        on_digit = bilinear(plain.images[j], plain.trajectories[j])
        np.testing.assert_allclose(bilinear(comp[j], plain.trajectories[j] + offsets[j]), on_digit, atol=1e-5)
    comp2, offsets2 = composite(plain.images[:20], bank, rng, blur_sigma=0.0)
    assert not np.array_equal(offsets, offsets2)  # a fresh draw per call (per epoch)


def test_backgrounds_are_distinct_and_train_test_sources_disjoint():
    assert not set(TRAIN_SOURCES) & set(TEST_SOURCES)
    train, test = background_bank("train"), background_bank("test")
    assert len(train) + len(test) >= 300 and len(train) >= 300
    assert len({b.tobytes() for b in train}) == len(train)
    assert train.std(axis=(1, 2)).min() > 0.02  # textures, not flat patches
    for size in (60, 120, 200, 360, 680):
        assert background_bank("test", size, crops_per_source=2).shape == (2 * len(TEST_SOURCES), size, size)


def test_dataset_with_background_keeps_trajectories_on_digits():
    data = generate_digits(DigitSettings(n_per_digit=3, background=80, background_blur=0.0, seed=4))
    assert data.images.shape[1:] == (80, 80)
    for j in range(len(data)):
        assert bilinear(data.images[j], data.trajectories[j]).min() > 0.4


@pytest.mark.parametrize("variant,snr", [("awgn-19.0", 19.0), ("awgn-9.5", 9.5), ("rc-awgn", 9.5)])
def test_measured_snr_is_within_5_percent(variant, snr):
    noisy = generate_digits(DigitSettings.for_variant(variant, n_per_digit=10, seed=5))
    clean = generate_digits(DigitSettings.for_variant(variant, n_per_digit=10, seed=5, snr=None))
    paper = 0.25 if variant == "rc-awgn" else 0.0
    # the documented formula, written out here: mean (I - paper)^2 over the half-maximum support
    p_signal = np.mean([np.mean((c - paper)[(c - paper) > 0.5 * (c - paper).max()] ** 2) for c in clean.images])
    p_noise = np.mean((noisy.images - clean.images) ** 2)
    assert abs(p_signal / p_noise / snr - 1) < 0.05


def test_motion_blur_and_contrast_variants_change_the_image_as_defined():
    base = generate_digits(DigitSettings(n_per_digit=2, seed=6))
    mb = generate_digits(DigitSettings.for_variant("mb", n_per_digit=2, seed=6))
    np.testing.assert_allclose(mb.images[0], R.motion_blur(base.images[0]), atol=1e-6)
    kernel_probe = np.zeros((21, 21), np.float32)
    kernel_probe[10, 10] = 1
    blurred = R.motion_blur(kernel_probe)  # the impulse response: the blur kernel itself
    assert blurred.sum() == pytest.approx(1.0, abs=1e-5)
    ys, xs = np.mgrid[:21, :21]
    x, y = xs - 10.0, -(ys - 10.0)  # y up: counter-clockwise angles as seen on screen
    mxx, myy, mxy = (blurred * x * x).sum(), (blurred * y * y).sum(), (blurred * x * y).sum()
    assert np.degrees(0.5 * np.arctan2(2 * mxy, mxx - myy)) == pytest.approx(15.0, abs=2.0)
    # the spread of a uniform line of length 5, plus its 1 px anti-aliased caps
    assert 2 * np.sqrt(3 * (mxx + myy)) == pytest.approx(5.5, abs=1.0)
    rc = R.reduce_contrast(np.array([0.0, 1.0], np.float32))
    np.testing.assert_allclose(rc, [0.25, 0.75])


def test_gray_variant_varies_ink_paper_and_width():
    gray = generate_digits(DigitSettings.for_variant("gray", n_per_digit=5, seed=7))
    papers = np.median(gray.images.reshape(len(gray), -1), axis=1)
    assert papers.std() > 0.05 and papers.min() >= 0.0 and papers.max() <= 0.4
    assert gray.images.max(axis=(1, 2)).std() > 0.02


def test_vts_changes_timing_not_path():
    """-VTS: the same paths as s-MNIST of the same seed, another time course (2.74)."""
    plain = generate_digits(DigitSettings(n_per_digit=2, seed=8))
    vts = generate_digits(DigitSettings.for_variant("vts", n_per_digit=2, seed=8))
    np.testing.assert_array_equal(plain.images, vts.images)
    for j in range(len(plain)):
        a, b = plain.trajectories[j], vts.trajectories[j]
        assert np.abs(a - b).max() > 0.5  # other timing ...
        # ... same path, up to the chords of two different samplings of its curves
        np.testing.assert_allclose(uniform_path(a, 200), uniform_path(b, 200), atol=0.15)
    # normalized AL-DMPs encode the path only: their parameters move far less than the DMPs'
    change = lambda a, b: np.abs(a - b).max() / np.abs(a).max()
    assert change(plain.aldmp_params, vts.aldmp_params) < 0.5 * change(plain.dmp_params, vts.dmp_params)


@pytest.fixture(scope="module")
def fits_large():
    return generate_digits(DigitSettings(n_per_digit=100, seed=9))


def test_fitted_dmps_reproduce_trajectories(fits_large):
    for digit in range(10):
        err = fits_large.dmp_error[fits_large.labels == digit].max()
        assert err < DMP_BOUND.get(digit, DMP_BOUND_SMOOTH), f"digit {digit}: {err:.3f} px"
    # the stored error is what a rollout of the stored parameters gives
    spec = fits_large.dmp_spec
    traj = fits_large.trajectories[0]
    roll = spec.rollout(fits_large.dmp_params[0], len(traj))
    # float32 storage
    assert np.linalg.norm(roll - traj, axis=1).max() == pytest.approx(fits_large.dmp_error[0], abs=1e-4)


def test_fitted_aldmps_reproduce_paths_of_the_smooth_digits(fits_large):
    for digit, bound in ALDMP_BOUND.items():
        err = fits_large.aldmp_error[fits_large.labels == digit].max()
        assert err < bound, f"digit {digit}: {err:.3f} px"
    points, s, lengths = fits_large.padded_paths([0])
    path = fits_large.aldmp_spec.rollout(fits_large.aldmp_params[0], s[0])
    assert np.linalg.norm(path - points[0], axis=1).max() == pytest.approx(fits_large.aldmp_error[0], abs=1e-4)


def test_splits_are_stratified_and_disjoint(fits_large):
    for digit in range(10):
        codes = fits_large.split[fits_large.labels == digit]
        assert list(np.bincount(codes, minlength=3)) == [70, 15, 15]
    assert len(fits_large.indices("train")) == 700


def test_same_seed_same_bytes_other_seed_other_data(tmp_path):
    a = generate_digits(DigitSettings(n_per_digit=3, seed=11)).save(tmp_path / "a.npz")
    b = generate_digits(DigitSettings(n_per_digit=3, seed=11)).save(tmp_path / "b.npz")
    c = generate_digits(DigitSettings(n_per_digit=3, seed=12)).save(tmp_path / "c.npz")
    digest = lambda p: hashlib.sha256(p.read_bytes()).hexdigest()
    assert digest(a) == digest(b) != digest(c)


def test_round_trip(tmp_path, plain):
    path = plain.save(tmp_path / "sub" / "plain.npz")
    again = load_dataset(path)
    for name in plain.ARRAYS:
        np.testing.assert_array_equal(getattr(again, name), getattr(plain, name))
    assert again.manifest == json.loads(json.dumps(plain.manifest))
    assert again.dmp_spec == plain.dmp_spec and again.dmp_spec.fit_method == "trajectory"
    assert again.manifest["settings"]["seed"] == 3 and again.manifest["dt"] == 0.01
    assert not list(tmp_path.glob("sub/.*.tmp"))  # no temporary file left behind


def _npz_bytes(arrays: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def test_corrupted_and_foreign_files_get_clear_errors(tmp_path, plain):
    good = plain.save(tmp_path / "good.npz").read_bytes()
    cases = {
        "empty.npz": b"",
        "truncated.npz": good[: len(good) // 2],
        "noise.npz": bytes(np.random.default_rng(0).integers(0, 256, 4000, dtype=np.uint8)),
        "foreign.npz": _npz_bytes({"x": np.zeros(3)}),
        "pickled.npz": _npz_bytes({"manifest": np.array([{"a": 1}], dtype=object)}),
    }
    for name, content in cases.items():
        (tmp_path / name).write_bytes(content)
        with pytest.raises(DatasetError):
            load_dataset(tmp_path / name)
    manifest = dict(plain.manifest, version=99)
    arrays = {n: getattr(plain, n) for n in plain.ARRAYS}
    as_bytes = lambda m: np.frombuffer(json.dumps(m).encode(), np.uint8)
    write_npz_atomic(tmp_path / "v99.npz", {**arrays, "manifest": as_bytes(manifest)})
    with pytest.raises(DatasetError, match="format version 99"):
        load_dataset(tmp_path / "v99.npz")
    arrays["labels"] = arrays["labels"][:-1]
    write_npz_atomic(tmp_path / "shape.npz", {**arrays, "manifest": as_bytes(plain.manifest)})
    with pytest.raises(DatasetError, match="shape"):
        load_dataset(tmp_path / "shape.npz")
    with pytest.raises(FileNotFoundError):
        load_dataset(tmp_path / "missing.npz")
    assert zipfile.is_zipfile(tmp_path / "good.npz")


def test_failed_write_leaves_the_old_file(tmp_path, plain):
    path = plain.save(tmp_path / "d.npz")
    before = path.read_bytes()
    with pytest.raises(ValueError, match="Object arrays cannot be saved"):
        write_npz_atomic(path, {"bad": np.array([object()], dtype=object)})
    assert path.read_bytes() == before and not list(tmp_path.glob(".*.tmp"))


def test_only_split_keeps_one_split_with_test_backgrounds():
    data = generate_digits(DigitSettings(n_per_digit=20, only_split="test", background=120, seed=13))
    assert len(data) == 30 and set(data.split.tolist()) == {2} and data.images.shape[1:] == (120, 120)


def test_small_and_large_images_keep_the_digit_inside():
    for size in (16, 64):
        data = generate_digits(DigitSettings(n_per_digit=5, image_size=size, seed=14))
        pts = data.traj_points
        assert pts.min() >= 0 and pts.max() <= size - 1
        assert data.dmp_error.max() < 1.0 * size / 40 + 0.2


def test_loader_rejects_inconsistent_content(tmp_path, plain):
    arrays = {n: getattr(plain, n) for n in plain.ARRAYS}
    manifest = np.frombuffer(json.dumps(plain.manifest).encode(), np.uint8)
    for name, bad, message in [("dmp_params", arrays["dmp_params"][:, :54], "dmp_params has shape"),
                               ("traj_points", np.full_like(arrays["traj_points"], np.nan), "NaN"),
                               ("traj_offsets", arrays["traj_offsets"].astype(float), "dtype")]:
        write_npz_atomic(tmp_path / "x.npz", {**arrays, name: bad, "manifest": manifest})
        with pytest.raises(DatasetError, match=message):
            load_dataset(tmp_path / "x.npz")
    write_npz_atomic(tmp_path / "x.npz", {**arrays, "manifest": np.frombuffer(b"[1, 2]", np.uint8)})
    with pytest.raises(DatasetError, match="not a JSON object"):
        load_dataset(tmp_path / "x.npz")


def test_settings_validation():
    with pytest.raises(ValueError, match="unknown variant"):
        DigitSettings.for_variant("s-mnist-3d")
    with pytest.raises(ValueError, match="digits must be"):
        DigitSettings(digits=(3, 12))
    with pytest.raises(ValueError, match="background"):
        DigitSettings(background=30)


def test_cli_writes_dataset_and_preview(tmp_path):
    out, png = tmp_path / "d.npz", tmp_path / "p.png"
    result = CliRunner().invoke(app, ["gen-data", "digits", "--digits", "0,6,8,9", "--n-per-digit", "3",
                                      "--variant", "gray", "--out", str(out), "--preview", str(png)])
    assert result.exit_code == 0, result.output
    data = load_dataset(out)
    assert sorted(set(data.labels.tolist())) == [0, 6, 8, 9] and data.manifest["variant"] == "gray"
    img = cv2.imread(str(png))
    assert img is not None and img.shape[0] == 4 * 40 * 4  # four digit rows of 4x enlarged tiles
    bad = CliRunner().invoke(app, ["gen-data", "digits", "--digits", "0,11", "--out", str(out)])
    assert bad.exit_code != 0 and "digits must be in 0..9" in bad.output
