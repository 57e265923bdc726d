"""Distances between writing paths (2.5.3): equidistant resampling and dynamic time warping.

DTW aligns two point sequences a (n, d) and b (m, d) monotonically and sums the Euclidean
distances |a_i - b_j| of the aligned pairs; the accumulated cost D of the best alignment is
normalised one of two ways (docs/evaluation.md):

* ``"lengths"`` (default): D / (n + m), the convention of the dissertation authors' evaluation code.
* ``"path"``: D / K, K the number of aligned pairs on the optimal path: the mean distance between
  aligned points, in pixels; a path against a copy shifted by v gives exactly |v|.
* ``"none"``: D.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dmptools import _core
from dmptools.digits.assemble import uniform_path
from dmptools.parallel import check_parallel

NORMS = {"none": 0, "lengths": 1, "path": 2}


MAX_POINTS = 20_000  # points of a resampled path: 4,000 px at 0.2 px, 25 times a digit's 40 px page across


def resample_arc_length(path, step: float = 0.2) -> np.ndarray:
    """``path`` (n, d) resampled at equidistant arc-length steps of about ``step`` (the exact step
    is L / round(L / step), so both endpoints are kept). Repeated points are ignored. A path longer
    than MAX_POINTS steps (a prediction that flies off the page) gets MAX_POINTS points, coarser
    steps: its DTW error is huge either way, and the memory stays bounded."""
    p = _points(path, "path")
    if not (np.isfinite(step) and step > 0):
        raise ValueError(f"step must be positive and finite, got {step}")
    length = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
    n = max(2, min(MAX_POINTS, int(round(length / step)) + 1)) if np.isfinite(length) else MAX_POINTS
    return uniform_path(p, n)


def _points(a, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.ndim != 2 or a.shape[0] < 1 or a.shape[1] < 1:
        raise ValueError(f"{name} must have shape (n, d) with n >= 1, got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{name} holds NaN or inf")
    return a


def _band(band: int | None) -> int:
    if band is None:
        return -1
    if not isinstance(band, (int, np.integer)) or band < 0:
        raise ValueError(f"band must be a non-negative integer or None, got {band!r}")
    return int(band)


def _norm(normalize: str) -> int:
    if normalize not in NORMS:
        raise ValueError(f"normalize must be one of {sorted(NORMS)}, got {normalize!r}")
    return NORMS[normalize]


def dtw_distances(paths_a: Sequence, paths_b: Sequence, normalize: str = "lengths", band: int | None = None,
                  threads: int = 0) -> np.ndarray:
    """DTW distance of each pair (paths_a[p], paths_b[p]), (P,) float64.

    Paths are (n_p, d) arrays of any lengths. ``band``: Sakoe-Chiba half-width in samples,
    |i - j| <= max(band, |n - m|); None for the full table. Computed in the C++ core, pairs
    spread over ``threads`` threads (0: all cores), the GIL released.
    """
    check_parallel("threads", threads, zero_ok=True)
    if len(paths_a) != len(paths_b):
        raise ValueError(f"{len(paths_a)} paths against {len(paths_b)}: pairs need equal counts")
    a = [_points(p, f"paths_a[{i}]") for i, p in enumerate(paths_a)]
    b = [_points(p, f"paths_b[{i}]") for i, p in enumerate(paths_b)]
    dims = {p.shape[1] for p in a + b}
    if len(dims) > 1:
        raise ValueError(f"all paths must have the same number of coordinates, got {sorted(dims)}")
    d = dims.pop() if dims else 2
    flat = lambda ps: (np.concatenate(ps) if ps else np.zeros((0, d)),
                       np.concatenate([[0], np.cumsum([len(p) for p in ps])]).astype(np.int64))
    (ap, ao), (bp, bo) = flat(a), flat(b)
    return _core.dtw_distances(np.ascontiguousarray(ap), ao, np.ascontiguousarray(bp), bo, _band(band),
                               _norm(normalize), threads)


def dtw_distance(a, b, normalize: str = "lengths", band: int | None = None) -> float:
    """DTW distance between two paths a (n, d) and b (m, d); see :func:`dtw_distances`."""
    return float(dtw_distances([a], [b], normalize, band, threads=1)[0])
