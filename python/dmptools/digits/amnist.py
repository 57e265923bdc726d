"""Import of a-MNIST (2.5.1.1): real MNIST digits with the pen trajectories a person drew over them.

The source folder (``../shared/data/amnist``, see its README) holds ``images.npz`` and one JSON
file per image. The import brings images to the dataset's size with the trajectories transformed
consistently, turns the time stamps into samples every ``dt``, and fits DMPs and AL-DMPs.

Digits 3 and 5 form the dissertation's a-MNIST training set (train / validation / test splits by
source image; train and validation images augmented to ``copies`` samples with the affine
transforms of 2.5.1.1). All other digits form a held-out **test** set of real handwriting (split
code 2) beside the test share of the 3s and 5s: never augmented, never to be used for training or
tuning.

Two choices of the import exist for Table 2.2's a-MNIST column (docs/results.md): ``split_by``
"copy" splits the augmented samples themselves, so that copies of one image may land in training
and test (the dissertation augments 1,170 images per digit to 11,700 and then splits samples), and
``timing`` "common" resamples every pen path onto one timing, COMMON_SAMPLES samples with the
quintic schedule of s-MNIST, instead of the person's own.
"""

from __future__ import annotations

import re
import zipfile
import zlib
from pathlib import Path

import cv2
import numpy as np

from dmptools.digits import render as R
from dmptools.digits.assemble import Progress, assemble, uniform_path
from dmptools.fileio import parse_json
from dmptools.limits import check_memory, check_side
from dmptools.splits import assign_splits
from dmptools.primitives import ALDMP, DMP

TRAIN_DIGITS = (3, 5)
SOURCE_SIZE = 28
SPLIT_BY = ("source", "copy")
MAX_COPIES = 1000  # the 3s and 5s x 1,000 copies of 40 x 40 px: about 15 GB; no run needs more
AMNIST_FILES, COPIED_IMAGES = 5_300, 2_400  # about: trajectory files, and the 3s and 5s among them (copied)
COPIES = 10  # samples per training image, original and affine copies: 2.5.1.1's 1,170 images per digit to 11,700
TIMINGS = ("human", "common")
COMMON_SAMPLES = 101  # 1 s at dt = 0.01: about the people's median for the 3s and 5s (104 and 101 samples)


def read_trajectory(path: Path) -> tuple[int, int, np.ndarray]:
    """(MNIST index, label, points (n, 3) of x, y in 28 px image pixels and t in ms) of one file."""
    try:
        record = parse_json(Path(path).read_bytes(), str(path), limit=1 << 20)  # a few kB each
    except (OSError, ValueError) as e:
        raise ValueError(f"{path}: not an a-MNIST trajectory file ({e})") from e
    if not isinstance(record, dict):
        raise ValueError(f"{path}: not an a-MNIST trajectory file (a JSON object was expected)")
    fields = {}
    for name, kind in (("Path", str), ("Image number", int), ("Image shape", int)):
        value = record.get(name)
        if kind is int and isinstance(value, str) and value.strip().lstrip("+").isdigit():
            value = int(value)  # the files store the numbers as text
        if not isinstance(value, kind) or isinstance(value, bool):
            raise ValueError(f"{path}: field {name!r} must be {'text' if kind is str else 'a whole number'}, got "
                             f"{'nothing' if name not in record else repr(record[name])[:40]}")
        fields[name] = value
    try:
        points = np.asarray(parse_json("[" + fields["Path"] + "]", str(path), limit=1 << 20), dtype=np.float64)
    except (ValueError, TypeError) as e:
        raise ValueError(f"{path}: field 'Path' is not a list of [x, y, t] triples ({e})") from e
    index, label = fields["Image number"], fields["Image shape"]
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 2 or not np.all(np.isfinite(points)):
        raise ValueError(f"{path}: expected at least two finite [x, y, t] triples")
    return index, label, points


def repair_times(t_ms: np.ndarray) -> np.ndarray:
    """Seconds from the first sample, strictly increasing: a step that is not positive (or more
    than ten typical steps long) is replaced by the median step. Two source files have such
    irregular stamps (image_30508 at its start, image_30740 in the middle); the pen order of the
    points is kept."""
    steps = np.diff(t_ms)
    typical = np.median(steps[steps > 0])
    steps = np.where((steps > 0) & (steps < 10 * typical), steps, typical)
    return np.concatenate([[0.0], np.cumsum(steps)]) / 1000.0


def read_images(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(index, labels, images (n, 28, 28)) of a-MNIST's images.npz; ValueError naming the file
    for anything else (truncated, foreign, pickled, wrong shapes)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            index, labels, images = z["index"], z["labels"], z["images"]
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, zlib.error) as e:
        raise ValueError(f"{path}: not a readable a-MNIST image file with index, labels and images ({e})") from None
    n = len(images) if images.ndim else 0
    if images.shape != (n, SOURCE_SIZE, SOURCE_SIZE) or index.shape != (n,) or labels.shape != (n,):
        raise ValueError(f"{path}: expected images ({n}, {SOURCE_SIZE}, {SOURCE_SIZE}) with index and labels ({n},), "
                         f"got {images.shape}, {index.shape}, {labels.shape}")
    if index.dtype.kind not in "iu" or labels.dtype.kind not in "iu":
        raise ValueError(f"{path}: index and labels must be integers, got {index.dtype} and {labels.dtype}")
    return index, labels, images


def source_image(image: np.ndarray, size: int) -> np.ndarray:
    """A 28 px a-MNIST image (uint8) as a (size, size) float image in [0, 1] (bilinear, as cv2.resize)."""
    return cv2.resize(image.astype(np.float32) / 255.0, (size, size), interpolation=cv2.INTER_LINEAR)


def trajectory_files(folder: Path) -> list[Path]:
    """The image_<number>.json files of ``folder`` in number order; ValueError if there are none
    or one is named otherwise."""
    files = sorted(folder.glob("image_*.json"))
    for f in files:
        if not re.fullmatch(r"image_\d+\.json", f.name):
            raise ValueError(f"{f}: a-MNIST trajectory files are named image_<number>.json")
    if not files:
        raise ValueError(f"{folder} holds no image_<number>.json trajectory files")
    return sorted(files, key=lambda p: int(p.stem.split("_")[1]))


def resample(points_xy: np.ndarray, t: np.ndarray, dt: float) -> np.ndarray:
    """Linear interpolation of the pen at t_i = i dt, i = 0 .. ceil(t_end / dt): the last sample is
    the last pen point (held there past t_end)."""
    ti = np.arange(int(np.ceil(t[-1] / dt - 1e-9)) + 1) * dt
    return np.stack([np.interp(ti, t, points_xy[:, k]) for k in range(2)], -1)


def rescale_points(points_xy: np.ndarray, source: int, size: int) -> np.ndarray:
    """a-MNIST points (pixel-corner coordinates of the ``source`` px image: the ink of pixel
    column c lies around x = c + 0.5) -> pixel-centre coordinates of the ``size`` px image, with
    the same scaling as cv2.resize. The half pixel was measured: the ink along the annotations
    peaks when they are shifted by -0.5 source px."""
    return points_xy * (size / source) - 0.5


def copy_map(seed: int, mnist_index: int, copy: int, image_size: int) -> np.ndarray:
    """The affine map (2 x 3) of copy ``copy`` (>= 1) of image ``mnist_index``: 2.5.1.1's ranges
    about the image centre, drawn from [seed, MNIST index, copy]."""
    c = (image_size - 1) / 2
    return R.random_affine(np.random.default_rng([seed, int(mnist_index), copy]), (c, c))


def common_timing(trajectory: np.ndarray, dt: float, n_samples: int = COMMON_SAMPLES) -> np.ndarray:
    """The pen's path (pauses removed) drawn in ``n_samples`` samples with the quintic schedule of
    s-MNIST: every trajectory gets the same timing, whatever the person's."""
    return R.sample_trajectory(uniform_path(trajectory, 200), n_samples, dt)


def import_amnist(source: str | Path, image_size: int = 40, dt: float = 0.01, copies: int = COPIES,
                  split_fractions: tuple[float, ...] = (0.7, 0.15, 0.15), seed: int = 0,
                  progress: Progress | None = None, train_digits_only: bool = False,
                  split_by: str = "source", timing: str = "human"):
    """Reads a-MNIST from ``source`` and returns a DigitDataset (see the module docstring).

    Digits 3 and 5 are split by source image into ``split_fractions`` (train, validation[, test]);
    their train and validation images are augmented to ``copies`` samples. The test split holds the
    held-out digits and the test share of the 3s and 5s, all originals (the real-handwriting
    benchmark, docs/evaluation.md), except with ``train_digits_only``: only digits 3 and 5, every
    split augmented as the dissertation's a-MNIST of Table 2.2. ``split_by`` and ``timing``: see the
    module docstring; splitting by copy is only for ``train_digits_only`` (elsewhere it would put
    copies of the benchmark's test images into training).
    ``progress(stage, done, total)`` follows the stages "reading" (files) and "fitting" (samples)."""
    if isinstance(copies, bool) or not isinstance(copies, int) or not 1 <= copies <= MAX_COPIES:
        raise ValueError(f"copies must be a whole number from 1 to {MAX_COPIES} (samples per image: the "
                         f"dissertation's is {COPIES}), got {copies!r}")
    check_side("image_size", image_size, low=16)
    check_memory(f"a-MNIST with {copies} copies at {image_size} x {image_size} px",
                 4.0 * image_size ** 2 * (COPIED_IMAGES * copies + AMNIST_FILES))
    source = Path(source)
    if not (source / "images.npz").is_file() or not (source / "trajectories").is_dir():
        raise FileNotFoundError(f"{source} does not look like the a-MNIST folder (images.npz and trajectories/)")
    if len(split_fractions) not in (2, 3) or min(split_fractions) < 0 or abs(sum(split_fractions) - 1) > 1e-9:
        raise ValueError(f"split_fractions must be 2 or 3 non-negative shares summing to 1, got {split_fractions}")
    if split_by not in SPLIT_BY:
        raise ValueError(f"split_by must be one of {', '.join(SPLIT_BY)}, got {split_by!r}")
    if timing not in TIMINGS:
        raise ValueError(f"timing must be one of {', '.join(TIMINGS)}, got {timing!r}")
    if split_by == "copy" and not train_digits_only:
        raise ValueError("split_by='copy' is only for train_digits_only: it would put copies of the held-out test "
                         "images into training")
    index, labels, images = read_images(source / "images.npz")
    row_of = {int(k): r for r, k in enumerate(index)}
    files = trajectory_files(source / "trajectories")
    originals = []  # (MNIST index, label, image, trajectory) of every usable file, in file order
    dmp, held = DMP(dt=dt, fit_method="trajectory"), 0
    for i, f in enumerate(files):
        if progress and i % 100 == 0:
            progress("reading", i, len(files))
        mnist_index, label, pts = read_trajectory(f)
        if train_digits_only and label not in TRAIN_DIGITS:
            continue
        if mnist_index not in row_of:
            raise ValueError(f"{f}: image {mnist_index} is not in images.npz")
        r = row_of[mnist_index]
        if int(labels[r]) != label:
            raise ValueError(f"{f}: label {label} disagrees with images.npz ({labels[r]})")
        traj = resample(rescale_points(pts[:, :2], SOURCE_SIZE, image_size), repair_times(pts[:, 2]), dt)
        if len(traj) < 3:
            continue  # shorter than two time steps: nothing to fit
        if timing == "common":
            traj = common_timing(traj, dt)
        if len(traj) < dmp.min_demo_samples:
            # the fastest strokes (a few take 0.12 s) rest at their end up to the shortest duration
            # whose Euler rollout is stable, which DMP.fit requires
            held += 1
            traj = np.concatenate([traj, np.repeat(traj[-1:], dmp.min_demo_samples - len(traj), axis=0)])
        originals.append((mnist_index, label, source_image(images[r], image_size), traj))
    if progress:
        progress("reading", len(files), len(files))
    if not originals:
        wanted = "of digits 3 or 5 " if train_digits_only else ""
        raise ValueError(f"{source}: none of the {len(files)} trajectory files {wanted}has two time steps to fit")
    source_labels = np.asarray([o[1] for o in originals], np.int64)
    train = np.isin(source_labels, TRAIN_DIGITS)
    source_split = np.full(len(originals), 2, np.int8)  # one code per source image, copies follow it
    fractions = (*split_fractions, 0.0)[:3]
    source_split[train] = assign_splits(source_labels[train], fractions, np.random.default_rng([seed, 7]),
                                        np.asarray([o[0] for o in originals])[train])
    out_images, out_labels, out_traj, split = [], [], [], []
    for (mnist_index, label, img, traj), code in zip(originals, source_split):
        n = copies if label in TRAIN_DIGITS and (code != 2 or train_digits_only) else 1
        for copy in range(n):
            if copy == 0:
                im, tr = img, traj
            else:
                M = copy_map(seed, mnist_index, copy, image_size)
                im, tr = R.apply_affine_image(M, img), R.apply_affine_points(M, traj)
            out_images.append(im)
            out_traj.append(tr)
            out_labels.append(label)
            split.append(code)
    split = np.asarray(split, np.int8)
    if split_by == "copy":  # every sample on its own: copies of one image spread over the splits
        split = assign_splits(np.asarray(out_labels), fractions, np.random.default_rng([seed, 8]))
    manifest = {"variant": "a-mnist", "seed": seed, "source": str(source),
                "settings": {"image_size": image_size, "dt": dt, "copies": copies, "train_digits": list(TRAIN_DIGITS),
                             "split_fractions": list(split_fractions), "train_digits_only": train_digits_only,
                             "split_by": split_by, "timing": timing,
                             **({"common_samples": COMMON_SAMPLES} if timing == "common" else {})},
                "held_at_the_end": int(held),
                "note": ("split 2 (test) holds a share of the samples of digits 3 and 5: copies of images whose "
                         "other copies are in training" if split_by == "copy" else
                         "split 2 (test) holds a share of the images of digits 3 and 5, augmented"
                         if train_digits_only else
                         "split 2 (test) is real handwriting held out from training and tuning (originals): the "
                         "other digits, and a share of the 3s and 5s")}
    return assemble(np.stack(out_images), np.asarray(out_labels, np.int64), out_traj, split,
                    manifest, dmp, ALDMP(), progress=progress)
