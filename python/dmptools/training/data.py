"""Training targets of a digit dataset as tensors, per split, and per-epoch background compositing.

A split holds the images (B, H, W), the target parameters (B, P) of the head's primitive, and the
targets of the physical losses: time-sampled trajectories (B, T, 2) with lengths for the DMP head,
arc-length sampled paths (B, n, 2) with their grids s (B, n) and lengths for the AL-DMP head.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import torch

from dmptools.digits.backgrounds import background_bank, composite
from dmptools.digits.dataset import DigitDataset
from dmptools.primitives import ALDMP, DMP
from dmptools.training.config import TARGET_FRAMES


@dataclass
class Split:
    """One split's tensors (on one device). ``index`` are the dataset's sample indices."""

    index: np.ndarray
    labels: np.ndarray
    images: torch.Tensor        # (B, H, W) float32
    params: torch.Tensor        # (B, P) float32 target parameters
    points: torch.Tensor        # (B, T, 2) trajectories (dmp) or paths (aldmp), zero-padded
    lengths: torch.Tensor       # (B,) int64
    grid: torch.Tensor | None   # (B, n) normalized arc length (aldmp), else None

    def __len__(self) -> int:
        return len(self.index)

    def take(self, idx: torch.Tensor) -> "Split":
        """The samples ``idx`` (positions within this split)."""
        i = idx.cpu().numpy()
        return Split(self.index[i], self.labels[i], self.images[idx], self.params[idx], self.points[idx],
                     self.lengths[idx], None if self.grid is None else self.grid[idx])

    def to(self, device) -> "Split":
        return replace(self, images=self.images.to(device), params=self.params.to(device),
                       points=self.points.to(device), grid=None if self.grid is None else self.grid.to(device))


def translate_params(params: np.ndarray, offsets: np.ndarray, spec: DMP | ALDMP) -> np.ndarray:
    """Start and goal shifted by offsets (B, 2): a translated copy of the same movement.

    The unscaled and the scaled forcing terms are both unchanged by a common shift of y0, g and y,
    so the weights (and tau, y'0) stay as they are."""
    parts = spec.unpack(params)  # the layout is defined once, in dmptools.primitives
    return spec.pack(**{**parts, "g": parts["g"] + offsets, "y0": parts["y0"] + offsets})


class TrainingData:
    """The train and validation splits of a dataset for one head.

    AL-DMP targets are taken only from samples whose stored fit error is at most
    ``max_fit_error`` px (digits with cusps cannot be represented, 2.5.1.2); ``excluded`` lists
    the samples left out. Datasets with a background (and their ``digit_images``) are composited
    afresh for every training epoch by :meth:`train_epoch`. Their targets lie in the pasted digit's
    own frame (``frame="digit"``: the dissertation's task, one target per digit shape whatever the
    position, 2.5.1.3) or where the digit lies in the background (``"image"``).
    """

    def __init__(self, data: DigitDataset, head: str, max_fit_error: float = 1.0, seed: int = 0,
                 frame: str = "digit"):
        if frame not in TARGET_FRAMES:
            raise ValueError(f"frame must be 'digit' or 'image', got {frame!r}")
        self.head, self.seed, self.frame = head, seed, frame
        self.spec = data.dmp_spec if head == "dmp" else data.aldmp_spec
        self.excluded = np.zeros(0, np.int64)
        keep = np.ones(len(data), bool)
        if head == "aldmp":
            keep = data.aldmp_error <= max_fit_error
            self.excluded = np.flatnonzero(~keep & (data.split != 2))
        self.train_index = np.flatnonzero(keep & (data.split == 0))
        self.val_index = np.flatnonzero(keep & (data.split == 1))
        if len(self.train_index) == 0 or len(self.val_index) == 0:
            raise ValueError(f"the dataset has {len(self.train_index)} training and {len(self.val_index)} validation "
                             f"samples usable by the {head} head; both splits need at least one")
        self.excluded_labels = {int(k): int(v)
                                for k, v in zip(*np.unique(data.labels[self.excluded], return_counts=True))}
        self.image_size = int(data.images.shape[1])
        if data.images.shape[1] != data.images.shape[2]:
            raise ValueError(f"images must be square, got {data.images.shape[1]} x {data.images.shape[2]}")
        self.train = self._split(data, self.train_index)
        self.val = self._split(data, self.val_index)
        self._digits = None
        if data.digit_images is not None:
            self._digits = data.digit_images[self.train_index]
            self._offsets_of_train = data.digit_offsets[self.train_index]
            self._bank = background_bank("train", self.image_size, seed=int(data.manifest.get("seed", 0)))
            self._blur = float(data.manifest.get("settings", {}).get("background_blur", 0.5))

    @property
    def composites(self) -> bool:
        """Whether the training images are composited afresh every epoch."""
        return self._digits is not None

    def _split(self, data: DigitDataset, index: np.ndarray) -> Split:
        if self.head == "dmp":
            points, lengths = data.padded_trajectories(index)
            params, grid = data.dmp_params[index], None
        else:
            points, s, lengths = data.padded_paths(index)
            params, grid = data.aldmp_params[index], torch.as_tensor(s, dtype=torch.float32)
        if data.digit_offsets is not None and self.frame == "digit":  # stored targets follow the stored offsets
            o = data.digit_offsets[index]
            params, points = translate_params(params, -o, self.spec), points - o[:, None, :]
        return Split(index, data.labels[index], torch.as_tensor(data.images[index]),
                     torch.as_tensor(params, dtype=torch.float32), torch.as_tensor(points, dtype=torch.float32),
                     torch.as_tensor(lengths), grid)

    def _moved(self, split: Split, offsets: np.ndarray) -> Split:
        """``split`` with its targets (parameters and points) shifted by offsets (B, 2)."""
        params = translate_params(split.params.numpy().astype(np.float64), offsets, self.spec)
        return replace(split, params=torch.as_tensor(params, dtype=torch.float32),
                       points=split.points + torch.as_tensor(offsets, dtype=torch.float32)[:, None, :])

    def train_epoch(self, epoch: int) -> Split:
        """The training split of ``epoch``: new positions and backgrounds when compositing,
        drawn from a generator seeded by (seed, epoch), so a resumed run sees the same images;
        in the image frame the targets move with the digits."""
        if self._digits is None:
            return self.train
        rng = np.random.default_rng([self.seed, epoch, 7])
        images, offsets = composite(self._digits, self._bank, rng, self._blur)
        if self.frame == "digit":
            return replace(self.train, images=torch.as_tensor(images))
        moved = self._moved(self.train, offsets - self._offsets_of_train)
        return replace(moved, images=torch.as_tensor(images))
