"""Refinement on the ink: the network's movement corrected to run along its image's ink.

A network reads an image once and writes the movement its training data taught it; on a real
person's digit the shape comes out close but not exact (the domain gap of issue 19). The image
itself says where the ink is, though not in which order or direction it was drawn. ``refine``
keeps what only the network knows (where the movement starts, its direction, its duration tau)
and moves the path onto the ink: Adam on the primitive's other parameters (a DMP's forcing
weights, goal and start; all of a normalized AL-DMP's), in the network head's standardised units,
minimising a robust chamfer distance between the path and the ink pixels (every ink pixel near
the path, weighted by its ink; every path point near an ink pixel) plus a quadratic penalty on
the change. Distances are ``sqrt(d^2 + softness^2)``: a stray pixel pulls no harder than a near one.

The settings were chosen on generated digits and the real test 3s and 5s only
(docs/evaluation.md); the held-out real digits were measured once with them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from dmptools.ops import aldmp_rollout, dmp_rollout
from dmptools.primitives import ALDMP, DMP

ALDMP_POINTS = 200  # points of s in [0, 1] an AL-DMP path is refined on (the evaluation's)
CHUNK = 256         # samples refined together


@dataclass(frozen=True)
class RefineSettings:
    """How a movement is fitted to its image's ink."""

    iterations: int = 100   # Adam steps
    lr: float = 0.05        # Adam's step, in standardised parameter units
    penalty: float = 0.3    # weight of the squared change of the standardised parameters
    ink_level: float = 0.5  # pixels at least this bright (0 paper, 1 ink) are ink
    every: int = 3          # every how many path samples enter the distance
    softness: float = 0.5   # px

    def __post_init__(self):
        for name in ("iterations", "every"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 1:
                raise ValueError(f"refine {name} must be an integer >= 1, got {v!r}")
        for name in ("lr", "softness"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ValueError(f"refine {name} must be a positive number, got {v!r}")
        if isinstance(self.penalty, bool) or not (isinstance(self.penalty, (int, float)) and np.isfinite(self.penalty)
                                                   and self.penalty >= 0):
            raise ValueError(f"refine penalty must be a number >= 0, got {self.penalty!r}")
        if not (isinstance(self.ink_level, (int, float)) and 0 < self.ink_level < 1):
            raise ValueError(f"refine ink_level must lie in (0, 1), got {self.ink_level!r}")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def _check(spec: DMP | ALDMP, params: np.ndarray, images: np.ndarray, scale: np.ndarray) -> None:
    if params.ndim != 2 or params.shape[1] != spec.n_params:
        raise ValueError(f"params must have shape (B, {spec.n_params}), got {params.shape}")
    if images.ndim != 3 or len(images) != len(params):
        raise ValueError(f"images must have shape ({len(params)}, H, W), one per parameter row, got {images.shape}")
    if not np.isfinite(params).all():
        raise ValueError("params hold NaN or inf")
    if not np.isfinite(images).all():
        raise ValueError("images hold NaN or inf")
    if scale.shape != (spec.n_params,) or not (np.isfinite(scale).all() and (scale > 0).all()):
        raise ValueError(f"scale must be {spec.n_params} positive numbers (the head's standardisation)")


def _free(spec: DMP | ALDMP) -> torch.Tensor:
    """1 for the parameters refinement may change: all but a DMP's tau."""
    free = torch.ones(spec.n_params, dtype=torch.float64)
    if isinstance(spec, DMP):
        free[spec.tau_index] = 0.0
    return free


def _ink(images: np.ndarray, level: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Per image its ink pixels' centres (B, K, 2; x = column, y = row, the paths' convention) and
    their ink as weights (B, K; 0 pads images with fewer than K ink pixels)."""
    b, h, w = images.shape
    ink = torch.as_tensor(images.reshape(b, -1), dtype=torch.float32)
    ink = torch.where(ink >= level, ink, torch.zeros_like(ink))
    k = max(1, int((ink > 0).sum(1).max()))
    top = torch.sort(ink, dim=1, descending=True, stable=True).indices[:, :k]
    rows, cols = np.mgrid[0:h, 0:w]
    centres = torch.as_tensor(np.stack([cols.ravel(), rows.ravel()], 1), dtype=torch.float32)
    return centres[top], torch.gather(ink, 1, top)


def chamfer(path: torch.Tensor, mask: torch.Tensor, ink: torch.Tensor, weights: torch.Tensor,
            softness: float) -> torch.Tensor:
    """Robust chamfer distance (B,) between paths (B, S, 2) with valid points ``mask`` (B, S) and
    ink pixels (B, K, 2) with ``weights`` (B, K): the weighted mean distance from an ink pixel to
    the path plus the mean distance from a path point to the ink, each ``sqrt(d^2 + softness^2)``.

    The nearest partners are found without gradient over all B x K x S pairs (the squared norm of
    the side being searched, minus twice the dot products); the distances, and so the gradient,
    are then taken only between each point and its partner: a minimum's gradient flows to its
    argument alone, and the full pair matrix never enters the backward pass."""
    path = path.float()
    with torch.no_grad():
        inf = torch.tensor(float("inf"))
        across = path.transpose(1, 2)
        path_norm = torch.where(mask > 0, (path ** 2).sum(-1), inf)[:, None, :]  # invalid points never nearest
        ink_norm = torch.where(weights > 0, (ink ** 2).sum(-1), inf)[:, :, None]
        to_path_at = torch.baddbmm(path_norm, ink, across, alpha=-2).argmin(2)  # (B, K)
        to_ink_at = torch.baddbmm(ink_norm, ink, across, alpha=-2).argmin(1)    # (B, S)
    nearest_path = torch.gather(path, 1, to_path_at[..., None].expand(-1, -1, 2))
    nearest_ink = torch.gather(ink, 1, to_ink_at[..., None].expand(-1, -1, 2))
    to_path = torch.sqrt(((ink - nearest_path) ** 2).sum(-1) + softness ** 2)
    to_ink = torch.sqrt(((path - nearest_ink) ** 2).sum(-1) + softness ** 2)
    cover = (weights * to_path).sum(1) / weights.sum(1).clamp_min(1e-12)
    stay = (mask * to_ink).sum(1) / mask.sum(1).clamp_min(1)
    return cover + stay


def _paths(spec: DMP | ALDMP, params: torch.Tensor, n_steps: int, every: int) -> torch.Tensor:
    if isinstance(spec, DMP):
        return dmp_rollout(params, spec, n_steps)[:, ::every]
    grid = torch.linspace(0.0, 1.0, ALDMP_POINTS, dtype=torch.float64)[::every]
    return aldmp_rollout(params, grid, spec)


def _samples(spec: DMP | ALDMP, params: np.ndarray, samples) -> np.ndarray:
    """The samples (B,) each path is taken over: a DMP's own (given), an AL-DMP's ``ALDMP_POINTS``."""
    if not isinstance(spec, DMP):
        return np.full(len(params), ALDMP_POINTS)
    n = np.asarray(samples, dtype=np.int64) if samples is not None else None
    if n is None or n.shape != (len(params),) or not (n >= 2).all():
        raise ValueError("a DMP is refined over its movement's samples: give samples (B,), each >= 2")
    return n


def _chunk_inputs(images: np.ndarray, n: np.ndarray, settings: RefineSettings):
    """A chunk's ink pixels and weights, its longest path's samples, and which of the every-th
    path samples (B, S) each path has."""
    ink, weights = _ink(images, settings.ink_level)
    n_steps = int(n.max())
    mask = (torch.arange(0, n_steps, settings.every)[None, :] < torch.as_tensor(n)[:, None]).float()
    return ink, weights, n_steps, mask


def ink_distance(spec: DMP | ALDMP, params, images, samples=None,
                 settings: RefineSettings = RefineSettings()) -> np.ndarray:
    """Per movement (B,) the chamfer distance, px, between its path and its image's ink, as
    :func:`refine` minimises it (without the penalty): how well a movement covers its ink, which
    needs no trajectory. ``samples`` as for :func:`refine`."""
    params = np.asarray(params, dtype=np.float64)
    images = np.asarray(images, dtype=np.float64)
    n = _samples(spec, params, samples)
    out = np.zeros(len(params))
    for chunk in np.array_split(np.arange(len(params)), max(1, -(-len(params) // CHUNK))):
        if len(chunk) == 0:
            continue
        ink, weights, n_steps, mask = _chunk_inputs(images[chunk], n[chunk], settings)
        with torch.no_grad():
            path = _paths(spec, torch.as_tensor(params[chunk]), n_steps, settings.every)
            out[chunk] = chamfer(path, mask, ink, weights, settings.softness).numpy()
    return out


def refine(spec: DMP | ALDMP, params, images, scale, samples=None, settings: RefineSettings = RefineSettings(),
           progress: Callable[[int], None] | None = None) -> np.ndarray:
    """Parameters (B, P) float64 whose paths run along the ink of ``images`` (B, H, W; 0 paper,
    1 ink, in the paths' pixels), started from ``params`` (the network's prediction). ``scale``
    (P,): the head's standardisation, the unit of each parameter's change. ``samples`` (B,): for a
    DMP, the samples of each movement (``evaluate.rollout_samples``); it keeps its tau, and so its
    samples. An AL-DMP is refined on 200 points of s. An image with no ink keeps its parameters."""
    params = np.array(params, dtype=np.float64, copy=True)
    images = np.asarray(images, dtype=np.float64)
    scale = np.asarray(scale, dtype=np.float64)
    _check(spec, params, images, scale)
    n = _samples(spec, params, samples)
    pixels = (images >= settings.ink_level).sum(axis=(1, 2))
    todo = np.flatnonzero(pixels)
    # a chunk's pair matrix is padded to its inkiest image and its longest path: sorted by the work of
    # each (ink pixels x samples), digits of about one duration (a network's tau varies little) share
    # chunks of similar ink
    todo = todo[np.argsort(pixels[todo] * n[todo], kind="stable")]
    free, unit = _free(spec), torch.as_tensor(scale)
    for chunk in np.array_split(todo, max(1, -(-len(todo) // CHUNK))):
        if len(chunk) == 0:
            continue
        start = torch.as_tensor(params[chunk])
        ink, weights, n_steps, mask = _chunk_inputs(images[chunk], n[chunk], settings)
        u = torch.zeros_like(start, requires_grad=True)
        opt = torch.optim.Adam([u], lr=settings.lr)
        for _ in range(settings.iterations):
            change = u * free
            path = _paths(spec, start + unit * change, n_steps, settings.every)
            loss = chamfer(path, mask, ink, weights, settings.softness).sum() \
                + settings.penalty * change.pow(2).sum()
            opt.zero_grad()
            loss.backward()
            opt.step()
        params[chunk] = (start + unit * (u.detach() * free)).numpy()
        if progress:
            progress(len(chunk))
    return params
