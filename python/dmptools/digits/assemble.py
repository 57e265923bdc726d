"""From drawn samples to a dataset: arc-length paths, batched DMP / AL-DMP fits and their errors.

Shared by the synthetic generator and the a-MNIST import.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

import dmptools
import dmptools.arrays
from dmptools.digits.dataset import FORMAT, SPLITS, VERSION, DigitDataset, _offsets
from dmptools.primitives import ALDMP, DMP

Progress = Callable[[str, int, int], None]
"""``progress(stage, done, total)``: called with done = 0 when a stage starts and after each part."""

FIT_CHUNK = 1000  # samples per batched fit: fine enough for a progress bar, large enough for the threads


def uniform_path(trajectory: np.ndarray, n: int) -> np.ndarray:
    """n points equally spaced in arc length along the trajectory's polyline (pauses removed)."""
    step = np.linalg.norm(np.diff(trajectory, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(step)])
    keep = np.concatenate([[True], step > 1e-12])
    target = np.linspace(0.0, arc[-1], n)
    return np.stack([np.interp(target, arc[keep], trajectory[keep, k]) for k in range(trajectory.shape[1])], -1)


def _fit_chunk(trajectories: Sequence[np.ndarray], dmp: DMP, aldmp: ALDMP, path_points: int) -> dict:
    """DMP and AL-DMP fits of some samples with their errors; path arrays flattened over samples."""
    params = dmp.fit(list(trajectories))
    padded, lengths = dmptools.arrays.pad(list(trajectories))
    roll = dmp.rollout(params, padded.shape[1])
    mask = np.arange(padded.shape[1])[None, :] < lengths[:, None]
    fit = aldmp.fit(np.stack([uniform_path(t, path_points) for t in trajectories]))
    path = aldmp.rollout(fit.params, fit.grid, fit.lengths)
    pmask = np.arange(fit.grid.shape[1])[None, :] < fit.lengths[:, None]
    flat = lambda a: a[pmask].astype(np.float32)  # ragged rows, concatenated; float32 halves the file
    return {"dmp_params": params, "dmp_error": np.where(mask, np.linalg.norm(roll - padded, axis=2), 0).max(axis=1),
            "aldmp_params": fit.params,
            "aldmp_error": np.where(pmask, np.linalg.norm(path - fit.points, axis=2), 0).max(axis=1),
            "path_points": flat(fit.points), "path_s": flat(fit.grid), "path_dy": flat(fit.dy),
            "path_ddy": flat(fit.ddy), "path_lengths": fit.lengths}


def assemble(images: np.ndarray, labels: np.ndarray, trajectories: Sequence[np.ndarray], split: np.ndarray,
             manifest: dict, dmp: DMP, aldmp: ALDMP, path_points: int = 200, digit_images: np.ndarray | None = None,
             digit_offsets: np.ndarray | None = None, progress: Progress | None = None) -> DigitDataset:
    """Fits DMPs to the trajectories and normalized AL-DMPs to their paths (batched, C++) and
    packs everything with the manifest into a DigitDataset.

    The arc-length sampled path (2.32) of each sample is its trajectory resampled at
    ``path_points`` points equally spaced in arc length: fine enough for the explicit Euler
    steps of the AL-DMP (a short real trajectory may have only a dozen time samples), and
    nearly the same grid for every sample. Fits run in chunks of FIT_CHUNK samples (each sample's
    fit is independent of the others, so the result does not depend on the chunking), reported
    to ``progress`` as stage "fitting"."""
    n = len(trajectories)
    parts = []
    for start in range(0, n, FIT_CHUNK):
        if progress:
            progress("fitting", start, n)
        parts.append(_fit_chunk(trajectories[start : start + FIT_CHUNK], dmp, aldmp, path_points))
    if progress:
        progress("fitting", n, n)
    fits = {name: np.concatenate([p[name] for p in parts]) for name in parts[0]}
    manifest = {**manifest, "format": FORMAT, "version": VERSION, "dmptools": dmptools.__version__, "dt": dmp.dt,
                "dmp_spec": dmp.to_dict(), "aldmp_spec": aldmp.to_dict(), "splits": SPLITS,
                "path_points": path_points}
    data = DigitDataset(
        images=np.ascontiguousarray(images, dtype=np.float32), labels=np.asarray(labels, np.int64),
        split=np.asarray(split, np.int8), traj_points=np.concatenate(list(trajectories)).astype(np.float32),
        traj_offsets=_offsets([len(t) for t in trajectories]), path_points=fits["path_points"],
        path_s=fits["path_s"], path_dy=fits["path_dy"], path_ddy=fits["path_ddy"],
        path_offsets=_offsets(fits["path_lengths"]), dmp_params=fits["dmp_params"], dmp_error=fits["dmp_error"],
        aldmp_params=fits["aldmp_params"], aldmp_error=fits["aldmp_error"], manifest=manifest,
        digit_images=digit_images, digit_offsets=digit_offsets)
    data.validate()
    return data
