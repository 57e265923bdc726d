"""The digit dataset file: arrays plus a JSON manifest in one deterministic, atomically written
``.npz`` (never pickled).

Arrays (B samples; ragged sequences stored concatenated with offsets):

==================  ==============  =====================================================
name                shape           meaning
==================  ==============  =====================================================
images              (B, H, W) f32   white digit on dark paper (noise may leave [0, 1])
labels              (B,) i64        digit
split               (B,) i8         0 train, 1 validation, 2 test
traj_points         (sum T, 2) f32  time-sampled pen trajectories, pixels, x = column, y = row
traj_offsets        (B + 1,) i64    trajectory j is traj_points[offsets[j]:offsets[j + 1]]
path_points         (sum n, 2) f32  arc-length sampled path (2.32): points, repeated ones dropped
path_s, path_dy,    (sum n,) /      normalized arc length s, y' and y'' at each path point
path_ddy            (sum n, 2)
path_offsets        (B + 1,) i64
dmp_params          (B, 55) f64     fitted DMP (layout in docs/math.md)
dmp_error           (B,) f64        max |rollout - trajectory| of the fit, pixels
aldmp_params        (B, 56) f64     fitted normalized AL-DMP
aldmp_error         (B,) f64        max |path rollout - path| of the fit, pixels
==================  ==============  =====================================================

The manifest records the format name and version, the variant, every generator setting, the
seed, the package version, the time step and both primitive specs.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dmptools.fileio import read_npz, write_npz_atomic
from dmptools.primitives import ALDMP, DMP

FORMAT = "dmptools-digits"
VERSION = 1
SPLITS = {"train": 0, "val": 1, "test": 2}


class DatasetError(ValueError):
    """A file that is not a valid dmptools digit dataset (corrupted, foreign or of another version)."""


def _offsets(lengths) -> np.ndarray:
    return np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)


@dataclass
class DigitDataset:
    """A digit dataset in memory; see the module docstring for the arrays."""

    images: np.ndarray
    labels: np.ndarray
    split: np.ndarray
    traj_points: np.ndarray
    traj_offsets: np.ndarray
    path_points: np.ndarray
    path_s: np.ndarray
    path_dy: np.ndarray
    path_ddy: np.ndarray
    path_offsets: np.ndarray
    dmp_params: np.ndarray
    dmp_error: np.ndarray
    aldmp_params: np.ndarray
    aldmp_error: np.ndarray
    manifest: dict = field(default_factory=dict)
    digit_images: np.ndarray | None = None   # (B, h, w): the digits before pasting onto backgrounds
    digit_offsets: np.ndarray | None = None  # (B, 2): where they were pasted (x, y), already in the points

    ARRAYS = ("images", "labels", "split", "traj_points", "traj_offsets", "path_points", "path_s", "path_dy",
              "path_ddy", "path_offsets", "dmp_params", "dmp_error", "aldmp_params", "aldmp_error")
    OPTIONAL = ("digit_images", "digit_offsets")  # datasets with a background, for compositing afresh

    def __len__(self) -> int:
        return len(self.labels)

    @property
    def dt(self) -> float:
        return float(self.manifest["dt"])

    @property
    def dmp_spec(self) -> DMP:
        return DMP.from_dict(self.manifest["dmp_spec"])

    @property
    def aldmp_spec(self) -> ALDMP:
        return ALDMP.from_dict(self.manifest["aldmp_spec"])

    @property
    def trajectories(self) -> list[np.ndarray]:
        """Time-sampled trajectories, one (T_j, 2) array per sample (views)."""
        o = self.traj_offsets
        return [self.traj_points[o[j] : o[j + 1]] for j in range(len(self))]

    def padded_trajectories(self, index=None) -> tuple[np.ndarray, np.ndarray]:
        """(B, T_max, 2) zero-padded trajectories and their lengths (B,), for the losses."""
        return _padded(self.traj_points, self.traj_offsets, index)

    def padded_paths(self, index=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(B, n_max, 2) arc-length sampled paths, their grids s (B, n_max) and lengths (B,)."""
        points, lengths = _padded(self.path_points, self.path_offsets, index)
        s, _ = _padded(self.path_s, self.path_offsets, index)
        return points, s, lengths

    def indices(self, split: str) -> np.ndarray:
        """Sample indices of 'train', 'val' or 'test'."""
        if split not in SPLITS:
            raise ValueError(f"split must be one of {sorted(SPLITS)}, got {split!r}")
        return np.flatnonzero(self.split == SPLITS[split])

    def validate(self) -> None:
        """Checks the manifest, shapes, dtypes, offsets and values; raises DatasetError naming the problem."""
        _expect(isinstance(self.manifest, dict), "the manifest must be a JSON object")
        dt = self.manifest.get("dt")
        _expect(isinstance(dt, (int, float)) and not isinstance(dt, bool) and np.isfinite(dt) and dt > 0,
                f"the manifest's dt must be a positive number, got {dt!r}")
        dmp, aldmp = (_spec(self.manifest, key, cls) for key, cls in (("dmp_spec", DMP), ("aldmp_spec", ALDMP)))
        # the trajectories are sampled at the manifest's dt: a DMP spec of another step would
        # integrate (and score) them at the wrong time scale
        _expect(abs(dmp.dt - dt) <= 1e-9 * dt, f"dmp_spec has dt = {dmp.dt}, but the trajectories are sampled at "
                f"dt = {dt} (the manifest's)")
        for name in self.ARRAYS:
            a = getattr(self, name)
            kind = "iu" if name in ("labels", "split", "traj_offsets", "path_offsets") else "f"
            _expect(isinstance(a, np.ndarray) and a.dtype.kind in kind,
                    f"{name} has dtype {getattr(a, 'dtype', type(a))}")
        B = len(self.labels)
        _expect(self.labels.shape == (B,), f"labels has shape {self.labels.shape}, expected ({B},)")
        _expect(self.images.ndim == 3 and len(self.images) == B,
                f"images has shape {self.images.shape}, expected ({B}, H, W)")
        for name in ("split", "dmp_error", "aldmp_error"):
            a = getattr(self, name)
            _expect(a.shape == (B,), f"{name} has shape {a.shape}, expected ({B},)")
        for name, spec in (("dmp_params", dmp), ("aldmp_params", aldmp)):
            a = getattr(self, name)
            _expect(a.shape == (B, spec.n_params), f"{name} has shape {a.shape}, expected ({B}, {spec.n_params})")
        for name in ("traj", "path"):
            points, offsets = getattr(self, f"{name}_points"), getattr(self, f"{name}_offsets")
            _expect(offsets.shape == (B + 1,) and offsets[0] == 0 and np.all(np.diff(offsets) > 0)
                    and offsets[-1] == len(points), f"{name}_offsets do not index {name}_points")
            _expect(points.ndim == 2 and points.shape[1] == 2,
                    f"{name}_points has shape {points.shape}, expected (n, 2)")
        _expect(self.path_s.shape == (len(self.path_points),), "path_s does not match path_points")
        for name in ("path_dy", "path_ddy"):
            _expect(getattr(self, name).shape == self.path_points.shape, f"{name} does not match path_points")
        for name in self.ARRAYS:
            a = getattr(self, name)
            _expect(a.dtype.kind != "f" or bool(np.all(np.isfinite(a))), f"{name} holds NaN or inf")
        for name in ("dmp_error", "aldmp_error"):
            _expect(bool(np.all(getattr(self, name) >= 0)), f"{name} holds negative errors")
        tau = self.dmp_params[:, dmp.tau_index]
        _expect(bool(np.all(tau > 0)), f"dmp_params holds tau <= 0 (sample {int(np.argmax(tau <= 0))})")
        _check_grids(self.path_s, self.path_offsets)
        _expect(set(np.unique(self.split)) <= set(SPLITS.values()), "split holds codes other than 0, 1, 2")
        _expect(np.all((self.labels >= 0) & (self.labels <= 9)), "labels must be digits 0..9")
        _expect((self.digit_images is None) == (self.digit_offsets is None),
                "digit_images and digit_offsets come together")
        if self.digit_images is not None:
            di, do = self.digit_images, self.digit_offsets
            _expect(isinstance(di, np.ndarray) and di.ndim == 3 and len(di) == B and di.dtype.kind == "f"
                    and bool(np.all(np.isfinite(di))),
                    f"digit_images has shape {getattr(di, 'shape', None)}, expected ({B}, h, w) finite floats")
            _expect(di.shape[1] <= self.images.shape[1] and di.shape[2] <= self.images.shape[2],
                    "digit_images are larger than the images they were pasted into")
            _expect(isinstance(do, np.ndarray) and do.shape == (B, 2) and bool(np.all(np.isfinite(do))),
                    f"digit_offsets has shape {getattr(do, 'shape', None)}, expected ({B}, 2), finite")

    def save(self, path: str | os.PathLike) -> Path:
        """Writes the dataset atomically (temporary file + rename); same content, same bytes."""
        self.validate()
        arrays = {name: np.ascontiguousarray(getattr(self, name)) for name in self.ARRAYS}
        arrays.update({name: np.ascontiguousarray(getattr(self, name)) for name in self.OPTIONAL
                       if getattr(self, name) is not None})
        arrays["manifest"] = np.frombuffer(json.dumps(self.manifest, sort_keys=True).encode(), dtype=np.uint8)
        return write_npz_atomic(path, arrays)


def _expect(ok: bool, message: str) -> None:
    if not ok:
        raise DatasetError(message)


def _spec(manifest: dict, key: str, cls):
    """The primitive spec recorded under ``key``, or DatasetError saying why it is unusable."""
    _expect(isinstance(manifest.get(key), dict), f"the manifest has no {key}")
    try:
        spec = cls.from_dict(manifest[key])
    except (ValueError, TypeError) as e:
        raise DatasetError(f"the manifest's {key} is invalid: {e}") from None
    return spec


def _check_grids(s: np.ndarray, offsets: np.ndarray) -> None:
    """Each sample's normalized arc length starts at 0, never decreases and ends at 1 (2.23). Equal
    neighbours are allowed: points 1e-8 of the length apart are distinct in float64 but equal in
    the float32 the file stores, and a zero step is a valid Euler step."""
    starts, ends = offsets[:-1], offsets[1:] - 1
    _expect(bool(np.all(s[starts] == 0)), "path_s does not start at 0 in every sample")
    _expect(bool(np.all((s >= 0) & (s <= 1 + 1e-6))), "path_s leaves [0, 1]")
    inner = np.ones(max(len(s) - 1, 0), bool)
    inner[ends[:-1]] = False  # the step from one sample's last point to the next sample's first
    _expect(bool(np.all(np.diff(s)[inner] >= 0)), "path_s decreases within a sample")
    long = ends > starts
    _expect(bool(np.all(np.abs(s[ends[long]] - 1) <= 1e-6)), "path_s does not end at 1 in every sample")


def _padded(points: np.ndarray, offsets: np.ndarray, index=None):
    idx = np.arange(len(offsets) - 1) if index is None else np.asarray(index)
    lengths = (offsets[idx + 1] - offsets[idx]).astype(np.int64)
    out = np.zeros((len(idx), int(lengths.max()), *points.shape[1:]), dtype=points.dtype)
    for r, j in enumerate(idx):
        out[r, : lengths[r]] = points[offsets[j] : offsets[j + 1]]
    return out, lengths


def load_dataset(path: str | os.PathLike) -> DigitDataset:
    """Loads and validates a dataset written by :meth:`DigitDataset.save`.

    Raises FileNotFoundError for a missing file and DatasetError for anything that is not a
    dmptools digit dataset of this format version (empty, truncated, foreign, pickled, other
    version, inconsistent shapes).
    """
    arrays, manifest = read_npz(path, FORMAT, VERSION, DigitDataset.ARRAYS, DigitDataset.OPTIONAL, error=DatasetError)
    data = DigitDataset(**arrays, manifest=manifest)
    try:
        data.validate()
    except DatasetError as e:
        raise DatasetError(f"{path}: {e}") from None
    return data
