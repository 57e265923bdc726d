"""s-MNIST and its variants (2.5.1.2-2.5.1.3): generation, fitting and dataset assembly."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import cv2
import numpy as np

from dmptools.digits import natural as N
from dmptools.digits import render as R
from dmptools.digits.assemble import Progress, assemble
from dmptools.digits.backgrounds import background_bank, composite
from dmptools.digits.dataset import SPLITS, DigitDataset
from dmptools.digits.strokes import digit_path
from dmptools.limits import check_count, check_memory, check_side
from dmptools.primitives import ALDMP, DMP
from dmptools.splits import assign_splits

# The dissertation's named datasets, as settings on top of DigitSettings' defaults.
MAX_PER_DIGIT = 1_000_000  # samples per digit class: 500 times the dissertation's largest set
STYLES = ("s-mnist", "natural")  # shape and style families (natural.py for the second)
VARIANTS: dict[str, dict] = {
    "s-mnist": {},
    "awgn-19.0": {"snr": 19.0},
    "awgn-9.5": {"snr": 9.5},
    "mb": {"motion_blur": True},
    "rc-awgn": {"reduced_contrast": True, "snr": 9.5},
    "gray": {"gray": True},
    "vts": {"vts": True},
}


@dataclass(frozen=True)
class DigitSettings:
    """Every setting of the generator; recorded in the dataset manifest."""

    variant: str = "s-mnist"
    style: str = "s-mnist"        # shape and style family: "s-mnist" (the dissertation's) or "natural"
    one_way: bool = False         # natural: one writing direction per look (natural.ONE_WAY), for writing networks
    natural: dict | None = None   # natural: entries of its FORMS / PEN / TRAITS replaced (natural.tables), for tuning
    digits: tuple[int, ...] = tuple(range(10))
    n_per_digit: int = 2000
    image_size: int = 40          # lengths below (height, width, blur, shift) scale with it
    n_samples: int = 301          # trajectory samples: 3 s at dt = 0.01, as the authors' data
    dt: float = 0.01
    height: float = 26.0          # digit height in px before the affine transform
    width: float = 2.0            # curve width in px (s-MNIST)
    corner_radius: float = 3.5    # corners rounded (px at 40 px): see strokes.digit_path
    blur_sigma: float = 0.8       # Gaussian filter after rendering, px
    affine: bool = True           # +-3 px, +-8 deg, +-10 %, +-0.1 shear
    snr: float | None = None      # AWGN signal-to-noise power ratio
    motion_blur: bool = False     # 5 px at 15 deg counter-clockwise
    reduced_contrast: bool = False  # contrast halved (before AWGN)
    gray: bool = False            # curve width U[1.5, 4] px, ink U[0.6, 1], paper U[0, 0.4]
    vts: bool = False             # time course scaled by (2.74), a ~ U[-1, 1]
    background: int | None = None  # paste onto S x S textured backgrounds
    background_blur: float = 0.5
    split_fractions: tuple[float, float, float] = (0.7, 0.15, 0.15)
    only_split: str | None = None  # keep only 'train', 'val' or 'test' samples (e.g. big test backgrounds)
    seed: int = 0

    @staticmethod
    def for_variant(variant: str, **overrides) -> "DigitSettings":
        if variant not in VARIANTS:
            raise ValueError(f"unknown variant {variant!r}; choose one of {', '.join(VARIANTS)}")
        return DigitSettings(variant=variant, **{**VARIANTS[variant], **overrides})

    def __post_init__(self):
        bad = [d for d in self.digits if d not in range(10)]
        if bad or not self.digits:
            raise ValueError(f"digits must be a non-empty subset of 0..9, got {self.digits}")
        check_count("n_per_digit", self.n_per_digit, MAX_PER_DIGIT)
        check_side("image_size", self.image_size, low=16)
        if self.background is not None:
            check_side("background", self.background, low=1)
            if self.background < self.image_size:
                raise ValueError(f"background ({self.background} px) must be at least image_size "
                                 f"({self.image_size} px)")
        if self.style not in STYLES:
            raise ValueError(f"unknown style {self.style!r}; choose one of {', '.join(STYLES)}")
        if self.one_way and self.style != "natural":
            raise ValueError("one_way chooses among the natural family's forms: it needs style='natural'")
        if self.natural is not None:
            if self.style != "natural":
                raise ValueError("natural overrides change the natural family: they need style='natural'")
            from dmptools.digits.natural import tables

            tables(self.natural)  # checked before the work
        if self.only_split not in (None, *SPLITS):
            raise ValueError(f"only_split must be one of {sorted(SPLITS)} or None, got {self.only_split!r}")
        if len(self.split_fractions) != 3 or abs(sum(self.split_fractions) - 1) > 1e-9 or min(self.split_fractions) < 0:
            raise ValueError(f"split_fractions must be three non-negative numbers summing to 1, "
                             f"got {self.split_fractions}")
        shortest = DMP(dt=self.dt).min_demo_samples
        if self.n_samples < shortest:
            raise ValueError(f"n_samples must be at least {shortest} (a DMP's Euler rollout is stable only for "
                             f"tau > alpha_z dt / 4), got {self.n_samples}")
        if self.only_split is not None:
            labels = np.repeat(np.asarray(self.digits, np.int64), self.n_per_digit)
            split = assign_splits(labels, self.split_fractions, np.random.default_rng([self.seed, 1 << 30]))
            if not np.any(split == SPLITS[self.only_split]):
                raise ValueError(f"only_split={self.only_split!r} keeps none of the {len(labels)} samples: give "
                                 f"more samples per digit (n_per_digit={self.n_per_digit})")
        n = len(self.digits) * self.n_per_digit
        kept = n if self.only_split is None else n * self.split_fractions[list(SPLITS).index(self.only_split)]
        side = self.background or self.image_size
        check_memory(f"{n:,} images of {side} x {side} px",
                     4.0 * (n * self.image_size ** 2 + (kept * side ** 2 if self.background else 0)))


def _sample(settings: DigitSettings, label: int, index: int):
    """One image (size, size) and its trajectory (n_samples, 2) of sample ``index``.

    The shape (path and affine map) and the style (grey levels, width, time scaling, noise) come
    from two generators seeded by (seed, index): every variant of a seed draws the same digit
    shapes, so e.g. -VTS has exactly the paths of s-MNIST with another timing (2.5.1.2).
    """
    s = settings
    k = s.image_size / 40  # lengths in px are given for 40 px images
    shape_rng = np.random.default_rng([s.seed, index])
    style_rng = np.random.default_rng([s.seed, index, 1])
    width, ink, paper = s.width, 1.0, 0.0
    if s.gray:
        width, ink, paper = style_rng.uniform(1.5, 4.0), style_rng.uniform(0.6, 1.0), style_rng.uniform(0.0, 0.4)
    if s.style == "natural":
        path, img = _natural_sample(s, label, index, shape_rng, np.random.default_rng([s.seed, index, 2]), ink, paper)
        traj = N.sample_natural(path, s.n_samples, s.dt, style_rng.uniform(-1, 1) if s.vts else None)
    else:
        path = digit_path(label, shape_rng, s.image_size, s.height * k, s.corner_radius)
        if s.affine:
            c = (s.image_size - 1) / 2
            path = R.apply_affine_points(R.random_affine(shape_rng, (c, c), shift=3.0 * k), path)
        traj = R.sample_trajectory(path, s.n_samples, s.dt, style_rng.uniform(-1, 1) if s.vts else None)
        img = R.render(path, s.image_size, width * k, s.blur_sigma * k, ink, paper)
    if s.motion_blur:
        img = R.motion_blur(img)
    if s.reduced_contrast:
        img, paper = R.reduce_contrast(img), float(R.reduce_contrast(np.float32(paper)))
    if s.snr is not None:
        img = R.add_awgn(img, s.snr, style_rng, paper)
    return img, traj


def _natural_sample(s: DigitSettings, label: int, index: int, shape_rng, pen_rng, ink: float, paper: float):
    """The ``natural`` family's path (in pixels) and image, made the way MNIST's are: drawn with a
    pen of MNIST's width into 28 x 28 (box 20 x 20, centre of mass at the centre give or take
    ``PEN["shift"]``), then brought to the image size with bilinear interpolation, as ``gen-data
    amnist`` brings the real digits. The pen has its own generator, so every variant of a seed
    draws the same trajectories."""
    src = N.MNIST_SIZE
    forms, pen, traits = N.tables(s.natural)
    fine = pen_rng.random() < pen["fine_share"]
    width = pen_rng.uniform(*pen["fine_width" if fine else "width"])
    blur, gain = pen_rng.uniform(*pen["blur"]), pen_rng.uniform(*pen["gain"])
    box = pen_rng.uniform(*pen["fine_box"]) if fine else 1.0
    path = N.mnist_frame(N.natural_path(label, shape_rng, one_way=s.one_way, forms=forms, traits=traits)[0], src,
                         width, box)
    path = N.place(path, src, width, pen_rng.uniform(-pen["shift"], pen["shift"], 2))  # not always exactly centred
    if pen["affine"] > 0:  # its own generator: with no share, the family's data stay what they were
        affine_rng = np.random.default_rng([s.seed, index, 3])
        if affine_rng.random() < pen["affine"]:
            c = (src - 1) / 2
            path = R.apply_affine_points(R.random_affine(affine_rng, (c, c), shift=3.0 * src / 40), path)
    img = np.clip(gain * R.render(path, src, width, blur), 0.0, 1.0)
    if s.image_size != src:
        img = cv2.resize(img, (s.image_size, s.image_size), interpolation=cv2.INTER_LINEAR)
        path = (path + 0.5) * (s.image_size / src) - 0.5  # pixel centres, as cv2.resize maps them
    return path, (paper + (ink - paper) * img).astype(np.float32)


def generate_digits(settings: DigitSettings, progress: Progress | None = None) -> DigitDataset:
    """Generates, fits and assembles a synthetic digit dataset. Same settings, same arrays.

    ``progress(stage, done, total)`` follows the stages "drawing" and "fitting" (for a progress bar).
    """
    s = settings
    labels = np.repeat(np.asarray(s.digits, np.int64), s.n_per_digit)
    split = assign_splits(labels, s.split_fractions, np.random.default_rng([s.seed, 1 << 30]))
    images = np.empty((len(labels), s.image_size, s.image_size), np.float32)
    trajectories = []
    for j, label in enumerate(labels):
        if progress and j % 100 == 0:
            progress("drawing", j, len(labels))
        # generators per sample: a sample does not depend on how many came before it
        img, traj = _sample(s, int(label), j)
        images[j] = img
        trajectories.append(traj)
    if progress:
        progress("drawing", len(labels), len(labels))
    if s.only_split is not None:
        keep = np.flatnonzero(split == SPLITS[s.only_split])
        labels, images, split = labels[keep], images[keep], split[keep]
        trajectories = [trajectories[j] for j in keep]
    digit_images = offsets = None
    if s.background is not None:
        digit_images = images
        images, trajectories, offsets = _onto_backgrounds(images, trajectories, split, s)
    dmp = DMP(dt=s.dt, fit_method="trajectory")  # weights that minimise (2.36) for the stored data
    manifest = {"variant": s.variant, "settings": _jsonable(s), "seed": s.seed}
    return assemble(images, labels, trajectories, split, manifest, dmp, ALDMP(), digit_images=digit_images,
                    digit_offsets=offsets, progress=progress)


def _onto_backgrounds(images, trajectories, split, s: DigitSettings):
    """Test samples get backgrounds from the test photographs, the others from the training ones.
    Returns the composites, the shifted trajectories and the offsets (B, 2) that were added."""
    out = np.empty((len(images), s.background, s.background), np.float32)
    all_offsets = np.zeros((len(images), 2))
    trajectories = list(trajectories)
    for name, members in (("train", np.flatnonzero(split != SPLITS["test"])),
                          ("test", np.flatnonzero(split == SPLITS["test"]))):
        if len(members) == 0:
            continue
        bank = background_bank(name, s.background, seed=s.seed)
        comp, offsets = composite(images[members], bank, np.random.default_rng([s.seed, 1 << 31, len(name)]),
                                  s.background_blur)
        out[members] = comp
        all_offsets[members] = offsets
        for j, o in zip(members, offsets):
            trajectories[j] = trajectories[j] + o
    return out, trajectories, all_offsets


def _jsonable(settings: DigitSettings) -> dict:
    out = {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(settings).items()}
    if out["natural"] is None:
        del out["natural"]  # the manifests of the tables as they are stay what they were
    return out
