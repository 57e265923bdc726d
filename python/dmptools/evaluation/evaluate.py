"""Evaluate a trained run on a dataset split: predicted paths, DTW errors, legibility (2.5.3).

The network's parameters are integrated to a path (a DMP over its own predicted tau: the whole
movement it writes, whatever the test trajectory's timing; a normalized AL-DMP on 200 points of s
in [0, 1]); predicted and test paths are both resampled at
equidistant arc-length steps of about 0.2 px and compared by DTW, normalised by n + m.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dmptools.digits.backgrounds import background_bank, composite
from dmptools.digits.dataset import DigitDataset
from dmptools.evaluation.distance import dtw_distances, resample_arc_length
from dmptools.evaluation.refine import RefineSettings, refine
from dmptools.primitives import DMP
from dmptools.training.run import Run

ROLLOUT_FIELDS = ("n_dims", "n_basis", "alpha_z", "beta_z", "alpha_x", "centers", "widths", "rbf_cutoff",
                  "scale_forcing", "dt")  # what decides a rollout; fit settings may differ
ALDMP_POINTS = 200
MAX_ROLLOUT_S = 60.0  # see rollout_samples
PLAUSIBLE_REACH = 100  # image sides: how far from its image a path may go before the network is called broken


class EvaluationError(ValueError):
    """A run and a dataset that cannot be evaluated together."""


@dataclass
class Evaluation:
    """Per-sample results of one run on one split (and one image size)."""

    index: np.ndarray          # dataset indices
    labels: np.ndarray
    errors: np.ndarray         # DTW error, px
    predicted: list            # predicted paths (n_j, 2), px, in the run's target frame
    targets: list              # test trajectories, same frame
    images: np.ndarray         # the images the network saw
    size: int                  # their side, px
    offsets: np.ndarray        # (B, 2): where each digit image sits in ``images`` (zeros without background)
    frame: str = "image"       # "digit": paths in the digit image's own frame; "image": in ``images``

    def drawn(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """The test and the predicted path of sample ``i`` in the pixels of ``images[i]`` (overlays)."""
        o = self.offsets[i] if self.frame == "digit" else 0.0
        return self.targets[i] + o, self.predicted[i] + o


def check_compatible(run: Run, data: DigitDataset) -> None:
    """The dataset's primitive must integrate like the run's and its images must fit the network."""
    head = run.config["model"]["head"]
    theirs = (data.dmp_spec if head == "dmp" else data.aldmp_spec).to_dict()
    ours = run.spec.to_dict()
    diff = [k for k in ROLLOUT_FIELDS if k in ours and theirs.get(k) != ours.get(k)]
    if diff:
        raise EvaluationError(f"the dataset's {'DMP' if head == 'dmp' else 'AL-DMP'} differs from the run's in "
                              f"{diff}: its parameters do not fit this network")
    size = data.images.shape[1]
    if not run.model.variable_size and (data.images.shape[1], data.images.shape[2]) != (run.model.image_size,) * 2:
        raise EvaluationError(f"{run.model.name} takes {run.model.image_size} x {run.model.image_size} px images; "
                              f"the dataset's are {size} x {data.images.shape[2]}")


def rollout_samples(spec: DMP, params: np.ndarray) -> np.ndarray:
    """Samples (B,) of each DMP's whole movement, t = 0 .. tau: what the network writes, whatever
    the timing of the trajectory it is compared with; at least 2, at most ``MAX_ROLLOUT_S`` / dt + 1
    (a guard on memory against an absurd tau, not a rule of timing)."""
    tau = np.nan_to_num(np.asarray(params, np.float64)[..., spec.tau_index], nan=0.0)
    n = np.rint(np.clip(tau, 0.0, MAX_ROLLOUT_S) / spec.dt) + 1
    return np.clip(n, 2, None).astype(np.int64)


def predicted_paths(run: Run, params: np.ndarray) -> list[np.ndarray]:
    """Paths of predicted parameters: each DMP over its own predicted duration tau (its whole
    movement; :func:`rollout_samples`), AL-DMPs on 200 points of s in [0, 1]."""
    if not isinstance(run.spec, DMP):
        return list(run.spec.rollout(params, np.linspace(0.0, 1.0, ALDMP_POINTS)))
    n = rollout_samples(run.spec, params)
    out: list[np.ndarray] = [np.zeros((0, 2))] * len(n)
    # a tau below the Euler stability limit diverges past its own samples: such a DMP is rolled
    # out alone, over its own samples only (the same values as in a chunk, which cuts them there)
    fast = np.flatnonzero(~(params[:, run.spec.tau_index] > run.spec.alpha_z * run.spec.dt / 4))
    for j in fast:
        out[j] = run.spec.rollout(params[j : j + 1], int(n[j]))[0]
    order = np.setdiff1d(np.argsort(n, kind="stable"), fast, assume_unique=True)
    order = order[np.argsort(n[order], kind="stable")]  # similar lengths together: no chunk integrates far past
    for chunk in np.array_split(order, max(1, len(order) // 256)):
        if len(chunk) == 0:
            continue
        y = run.spec.rollout(params[chunk], int(n[chunk].max()))
        for b, j in enumerate(chunk):
            out[j] = y[b, : int(n[j])]
    return out


def refined_params(run: Run, params: np.ndarray, images: np.ndarray, settings: RefineSettings = RefineSettings(),
                   progress: Callable[[int], None] | None = None) -> np.ndarray:
    """The run's predicted ``params`` (B, P) refined on the ink of the ``images`` (B, H, W) it read
    (:func:`dmptools.evaluation.refine.refine`, in the units of the run's head, over each DMP's own
    samples)."""
    return refine(run.spec, params, images, run.model.head.scale.detach().cpu().numpy(),
                  rollout_samples(run.spec, params), settings, progress)


def check_plausible(run: Run, paths: list, side: int) -> None:
    """Refuses paths that go more than ``PLAUSIBLE_REACH`` image sides from their image: no
    network that learned to write does that, but a damaged head (a standardisation scale off by
    orders of magnitude) or a diverged training with finite weights does, and its DTW errors of
    1e12 px would otherwise be reported as if measured."""
    reach = np.array([np.abs(np.asarray(p, np.float64) - side / 2).max(initial=0.0) for p in paths])
    bound = PLAUSIBLE_REACH * side
    far = ~(reach <= bound)  # NaN counts as far
    if far.any():
        finite = reach[far][np.isfinite(reach[far])]
        worst = f"{finite.max():.3g} px" if len(finite) else "NaN"
        raise EvaluationError(
            f"the network of {run.path} writes {int(far.sum())} of {len(paths)} paths farther than "
            f"{PLAUSIBLE_REACH} image sides ({bound:,} px) from its {side} px image, up to {worst}: "
            "its weights or the standardisation of its head (mean, scale) are implausible (a damaged "
            "checkpoint or a diverged training)")


def dtw_errors(predicted: list, targets: list, step: float = 0.2, normalize: str = "lengths",
               threads: int = 0) -> np.ndarray:
    """DTW between each predicted and target path, both resampled at ``step`` px (2.5.3)."""
    a = [resample_arc_length(p, step) for p in predicted]
    b = [resample_arc_length(t, step) for t in targets]
    return dtw_distances(a, b, normalize=normalize, threads=threads)


def digit_frame(data: DigitDataset, index: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """The digit images before any background and their trajectories in those images' pixels."""
    if data.digit_images is None:
        return data.images[index], [data.trajectories[j] for j in index]
    o = data.digit_offsets
    return data.digit_images[index], [data.trajectories[j] - o[j] for j in index]


def evaluate(run: Run, data: DigitDataset, split: str = "test", size: int | None = None, step: float = 0.2,
             normalize: str = "lengths", seed: int = 0, threads: int = 0,
             progress: Callable[[int], None] | None = None, refined: RefineSettings | None = None) -> Evaluation:
    """Predicts and measures the ``split`` samples. ``size``: paste the digits onto test
    backgrounds of ``size`` px first (variable-input networks, Tables 2.4 / 2.5), positions drawn
    from ``seed``; None evaluates the dataset's own images. ``refined``: each movement fitted to
    its image's ink first (:mod:`dmptools.evaluation.refine`; plain digit images only)."""
    if refined is not None and (size is not None or data.digit_images is not None):
        raise EvaluationError("refinement fits a movement to the ink of a plain digit image; these images "
                              "have backgrounds, whose clutter is not ink")
    check_compatible(run, data)
    index = data.indices(split)
    if len(index) == 0:
        raise EvaluationError(f"the dataset has no {split!r} samples")
    frame = run.frame
    if size is None:
        images, (_, raw) = data.images[index], digit_frame(data, index)
        offsets = data.digit_offsets[index] if data.digit_offsets is not None else np.zeros((len(index), 2))
    else:
        if not run.model.variable_size:
            raise EvaluationError(f"{run.model.name} has a fixed input size; --sizes needs cimednet-plus or vimednet")
        digits, raw = digit_frame(data, index)
        if size < digits.shape[1]:
            raise EvaluationError(f"size {size} px cannot hold {digits.shape[1]} px digit images")
        images, offsets = composite(digits, background_bank("test", size, seed=seed),
                                    np.random.default_rng([seed, size]))
    targets = raw if frame == "digit" else [t + o for t, o in zip(raw, offsets)]
    params = []
    for chunk in np.array_split(np.arange(len(index)), max(1, len(index) // 256)):
        params.append(run.predict(images[chunk]))
        if progress:
            progress(len(chunk))
    params = np.concatenate(params)
    predicted = predicted_paths(run, params)
    check_plausible(run, predicted, int(images.shape[1]))
    if refined is not None:  # of movements that are plausible: a broken network is named as such first
        params = refined_params(run, params, images, refined, progress)
        predicted = predicted_paths(run, params)
    errors = dtw_errors(predicted, targets, step, normalize, threads)
    return Evaluation(index, data.labels[index], errors, predicted, targets, images, int(images.shape[1]),
                      np.asarray(offsets, np.float64), frame)
