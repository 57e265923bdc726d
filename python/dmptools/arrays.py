"""Small array helpers shared by the numpy and torch faces: padding and dtype checks."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

FLOAT_DTYPES = (np.float32, np.float64)


def as_float_array(a, name: str, dtype=None) -> np.ndarray:
    """C-contiguous float32/float64 copy-free view of ``a`` (other dtypes become float64)."""
    arr = np.asarray(a)
    if dtype is None:
        dtype = arr.dtype if arr.dtype in FLOAT_DTYPES else np.float64
    if arr.dtype.kind not in "fiu":
        raise TypeError(f"{name} must be a numeric array, got dtype {arr.dtype}")
    return np.ascontiguousarray(arr, dtype=dtype)


def pad(sequences: Sequence[np.ndarray], dtype=None) -> tuple[np.ndarray, np.ndarray]:
    """Stacks ragged (T_j, ...) arrays into a zero-padded (B, T_max, ...) array plus lengths (B,)."""
    if len(sequences) == 0:
        raise ValueError("empty batch: expected at least one sequence")
    seqs = [np.asarray(s) for s in sequences]
    tail = seqs[0].shape[1:]
    for j, s in enumerate(seqs):
        if s.shape[1:] != tail:
            raise ValueError(f"sequence {j} has shape {s.shape}, expected (T, {', '.join(map(str, tail))})")
    if dtype is None:
        dtype = np.result_type(*seqs)
        dtype = dtype if dtype in FLOAT_DTYPES else np.float64
    lengths = np.array([len(s) for s in seqs], dtype=np.int64)
    out = np.zeros((len(seqs), int(lengths.max()), *tail), dtype=dtype)
    for j, s in enumerate(seqs):
        out[j, : len(s)] = s
    return out, lengths


def batch_and_lengths(data, lengths, name: str, n_dims: int, dtype=None):
    """Accepts a padded (B, T, d) array with optional lengths, or a list of (T_j, d) arrays."""
    if isinstance(data, (list, tuple)):
        if lengths is not None:
            raise ValueError(f"{name}: pass either a list of arrays or a padded array with lengths, not both")
        data, lengths = pad(data, dtype)
    data = as_float_array(data, name, dtype)
    if data.ndim != 3 or data.shape[2] != n_dims:
        raise ValueError(f"{name} must have shape (batch, T, {n_dims}), got {data.shape}")
    return data, as_lengths(lengths, data.shape[0], data.shape[1])


def as_lengths(lengths, batch: int, t_max: int) -> np.ndarray:
    """Lengths (B,) as int64, all of them (not None) by default; floats and bools are refused
    (10.7 would be truncated), as are lengths outside [1, t_max] (the same rule as the torch ops)."""
    if lengths is None:
        return np.full(batch, t_max, dtype=np.int64)
    arr = np.asarray(lengths)
    if arr.dtype.kind not in "iu":
        raise TypeError(f"lengths must be integers, got {arr.dtype}")
    if arr.shape != (batch,):
        raise ValueError(f"lengths must have shape ({batch},), got {arr.shape}")
    bad = np.flatnonzero((arr < 1) | (arr > t_max))
    if len(bad):
        raise ValueError(f"lengths[{bad[0]}] = {int(arr[bad[0]])} is outside [1, {t_max}] (the padded length)")
    return np.ascontiguousarray(arr, dtype=np.int64)
