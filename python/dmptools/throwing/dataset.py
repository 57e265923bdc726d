"""Throwing datasets (3.4.1): executable throws of a target grid, each encoded as a DMP.

Same conventions as the digit datasets: one deterministic ``.npz`` of arrays plus a JSON manifest,
written atomically, read with ``allow_pickle=False`` and validated.

==================  ===============  ==================================================
name                shape            meaning
==================  ===============  ==================================================
targets             (n, 2) f64       (distance, height) of the target, m, base frame
split               (n,) i8          0 train, 1 validation, 2 test (70 / 15 / 15 %)
dmp_params          (n, 67) f64      the throw as a DMP (3 joints x 20 weights, tau, g, y0)
dmp_error           (n,) f64         max |DMP rollout - throw| over the samples, rad
q_release, qd_release (n, 3) f64     release posture (rad) and joint velocities (rad/s)
t_release, t_end    (n,) f64         release time and end of the motion, s
alpha               (n,) f64         arrival angle at the target, rad (3.24)
traj_points         (sum T, 3) f32   joint trajectories sampled every dt from rest to rest
traj_offsets        (n + 1,) i64     throw j is traj_points[offsets[j]:offsets[j + 1]]
==================  ===============  ==================================================
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import dmptools
import dmptools.arrays
from dmptools.digits.dataset import DatasetError
from dmptools.fileio import read_npz, write_npz_atomic
from dmptools.splits import assign_splits
from dmptools.primitives import DMP
from dmptools.throwing.arm import Arm
from dmptools.throwing.optimal_release import neighbour_changes
from dmptools.throwing.throws import GRID, RELEASES, THROW_DT, generate_throws, grid_shape, target_grid

FORMAT = "dmptools-throwing"
VERSION = 1


def throw_spec(dt: float = THROW_DT) -> DMP:
    """The throwing DMP: 3 joints, 20 basis functions each, 67 parameters, fitted by least squares
    on the Euler rollout (fit_method="trajectory") at ``THROW_DT``: 0.004 s keeps every DMP of the
    dataset within 1e-3 rad of its throw (at 0.01 s the worst is 2.0e-3)."""
    return DMP(n_dims=3, n_basis=20, dt=dt, fit_method="trajectory")


@dataclass
class ThrowingDataset:
    targets: np.ndarray
    split: np.ndarray
    dmp_params: np.ndarray
    dmp_error: np.ndarray
    q_release: np.ndarray
    qd_release: np.ndarray
    t_release: np.ndarray
    t_end: np.ndarray
    alpha: np.ndarray
    traj_points: np.ndarray
    traj_offsets: np.ndarray
    manifest: dict = field(default_factory=dict)

    ARRAYS = ("targets", "split", "dmp_params", "dmp_error", "q_release", "qd_release", "t_release", "t_end",
              "alpha", "traj_points", "traj_offsets")

    def __len__(self) -> int:
        return len(self.targets)

    @property
    def spec(self) -> DMP:
        return DMP.from_dict(self.manifest["dmp_spec"])

    @property
    def arm(self) -> Arm:
        return Arm.from_dict(self.manifest["arm"])

    @property
    def trajectories(self) -> list[np.ndarray]:
        o = self.traj_offsets
        return [self.traj_points[o[j] : o[j + 1]] for j in range(len(self))]

    def validate(self) -> None:
        """Shapes, dtypes and values; raises DatasetError naming the problem."""
        def expect(ok, message):
            if not ok:
                raise DatasetError(message)

        expect(isinstance(self.manifest, dict) and "dmp_spec" in self.manifest and "arm" in self.manifest,
               "the manifest lacks the DMP spec or the arm")
        try:
            Arm.from_dict(self.manifest["arm"])
        except ValueError as e:
            raise DatasetError(f"the manifest's arm is invalid: {e}") from None
        n = len(self.targets)
        spec, dt = DMP.from_dict(self.manifest["dmp_spec"]), self.manifest.get("dt")
        expect(isinstance(dt, (int, float)) and not isinstance(dt, bool) and math.isfinite(dt) and dt > 0
               and abs(spec.dt - dt) <= 1e-9 * dt, f"the manifest's dt ({dt!r}) must be positive and equal its "
               f"dmp_spec's dt ({spec.dt}): the throws are sampled at it")
        P = spec.n_params
        shapes = {"targets": (n, 2), "split": (n,), "dmp_params": (n, P), "dmp_error": (n,), "q_release": (n, 3),
                  "qd_release": (n, 3), "t_release": (n,), "t_end": (n,), "alpha": (n,), "traj_offsets": (n + 1,)}
        for name, shape in shapes.items():
            a = getattr(self, name)
            expect(isinstance(a, np.ndarray) and a.shape == shape, f"{name} has shape {np.shape(a)}, expected {shape}")
            expect(a.dtype.kind in ("iu" if name in ("split", "traj_offsets") else "f"), f"{name} has dtype {a.dtype}")
            if a.dtype.kind == "f":
                expect(bool(np.all(np.isfinite(a))), f"{name} holds NaN or inf")
        expect(self.traj_points.ndim == 2 and self.traj_points.shape[1] == 3, "traj_points must be (sum T, 3)")
        expect(bool(np.all(np.isfinite(self.traj_points))), "traj_points holds NaN or inf")
        o = self.traj_offsets
        expect(n == 0 or (o[0] == 0 and np.all(np.diff(o) > 0) and o[-1] == len(self.traj_points)),
               "traj_offsets do not index traj_points")
        tau = self.dmp_params[:, self.spec.tau_index]
        expect(bool(np.all(tau > 0)), "tau in dmp_params must be positive")
        expect(bool(np.all((self.t_release > 0) & (self.t_end > self.t_release))), "need 0 < t_release < t_end")
        expect(set(np.unique(self.split)) <= {0, 1, 2}, "split holds codes other than 0, 1, 2")

    def save(self, path: str | os.PathLike) -> Path:
        self.validate()
        arrays = {name: np.ascontiguousarray(getattr(self, name)) for name in self.ARRAYS}
        arrays["manifest"] = np.frombuffer(json.dumps(self.manifest, sort_keys=True).encode(), dtype=np.uint8)
        return write_npz_atomic(path, arrays)


def load_dataset(path: str | os.PathLike) -> ThrowingDataset:
    """Loads and validates a throwing dataset; FileNotFoundError or DatasetError otherwise."""
    arrays, manifest = read_npz(path, FORMAT, VERSION, ThrowingDataset.ARRAYS, kind="throwing dataset",
                                error=DatasetError)
    data = ThrowingDataset(**arrays, manifest=manifest)
    try:
        data.validate()
    except DatasetError as e:
        raise DatasetError(f"{path}: {e}") from None
    return data


def smoothness(throws, shape: tuple[int, int]) -> dict:
    """How smoothly the release (posture and arrival angle, rad) varies over the grid of targets:
    the largest and the median change between two neighbouring executable throws, and how many
    neighbouring pairs change by more than 0.2 rad (a jump between branches of solutions: 45 times the median)."""
    x = np.zeros((shape[0] * shape[1], 4))
    keep = np.zeros(len(x), bool)
    x[throws.kept], keep[throws.kept] = np.column_stack([throws.q_r, throws.alpha]), True
    c = neighbour_changes(x, shape, keep)
    return {"largest_jump_rad": float(c.max(initial=0.0)), "median_change_rad": float(np.median(c)) if len(c) else 0.0,
            "pairs_over_0.2_rad": int((c > 0.2).sum()), "pairs": len(c)}


def generate_dataset(arm: Arm | None = None, per_metre: int = GRID["per_metre"], dt: float = THROW_DT,
                     seed: int = 0, release: str = "continued") -> ThrowingDataset:
    """The throws of the 3.4.1 grid that the arm can execute, fitted as DMPs, split 70/15/15.
    ``release``: "continued" follows one branch of release solutions over the grid
    (``optimal_release.continue_release``), "best" takes each target's best minimum (which jumps
    between branches from one target to the next)."""
    if release not in RELEASES:
        raise ValueError(f"release must be one of {', '.join(RELEASES)}, got {release!r}")
    arm = arm or Arm()
    targets = target_grid(per_metre=per_metre)
    shape = grid_shape(per_metre=per_metre)
    throws = generate_throws(arm, targets, dt, shape=shape if release == "continued" else None)
    if len(throws.targets) == 0:
        raise ValueError(f"no target of the grid can be thrown at with this arm ({throws.reasons})")
    spec = throw_spec(dt)
    params = spec.fit(throws.trajectories)
    padded, lengths = dmptools.arrays.pad(throws.trajectories)
    y = spec.rollout(params, padded.shape[1])
    mask = np.arange(padded.shape[1])[None, :] < lengths[:, None]
    error = np.where(mask, np.linalg.norm(y - padded, axis=2), 0).max(axis=1)
    n = len(throws.targets)
    split = assign_splits(np.zeros(n, np.int64), (0.7, 0.15, 0.15), np.random.default_rng([seed, 3]))
    manifest = {"format": FORMAT, "version": VERSION, "dmptools": dmptools.__version__, "dt": dt,
                "arm": dataclasses.asdict(arm), "grid": {**GRID, "per_metre": per_metre}, "seed": seed,
                "dmp_spec": spec.to_dict(), "targets_asked": len(targets), "rejected": throws.reasons,
                "timing": "t_end = 2 t_r (3.26)", "release": release, "smoothness": smoothness(throws, shape)}
    manifest = json.loads(json.dumps(manifest))  # plain JSON types, as a loaded file has them
    data = ThrowingDataset(
        targets=throws.targets, split=split, dmp_params=params, dmp_error=error, q_release=throws.q_r,
        qd_release=throws.qd_r, t_release=throws.t_r, t_end=throws.t_end, alpha=throws.alpha,
        traj_points=np.concatenate(throws.trajectories).astype(np.float32),
        traj_offsets=np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64), manifest=manifest)
    data.validate()
    return data
