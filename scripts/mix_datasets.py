"""One training dataset from a generated one and the train and validation samples of an a-MNIST
import (the real 3s and 5s and their affine copies; never its test split), for the training round
of docs/results.md that mixed real digits into the natural family:

    dmptools gen-data digits --style natural --one-way --n-per-digit 1000 --out natural.npz
    dmptools gen-data amnist --out a-mnist.npz
    python scripts/mix_datasets.py natural.npz a-mnist.npz mixed.npz
    dmptools train --data mixed.npz --model cimednet --loss trajectory --pretrain-epochs 50 --epochs 100 --out RUN
"""

from __future__ import annotations

import sys

import numpy as np

from dmptools.digits.dataset import SPLITS, DigitDataset, load_dataset


def _ragged(parts, prefix: str, fields: tuple[str, ...]) -> tuple[dict, np.ndarray]:
    out, lengths = {f: [] for f in fields}, []
    for d, idx in parts:
        o = getattr(d, f"{prefix}_offsets")
        for j in idx:
            for f in fields:
                out[f].append(getattr(d, f)[o[j] : o[j + 1]])
            lengths.append(o[j + 1] - o[j])
    return {f: np.concatenate(v) for f, v in out.items()}, np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)


def mix(generated: DigitDataset, amnist: DigitDataset) -> DigitDataset:
    for key in ("dmp_spec", "aldmp_spec", "dt"):
        if generated.manifest[key] != amnist.manifest[key]:
            raise SystemExit(f"the datasets differ in {key}")
    if generated.images.shape[1:] != amnist.images.shape[1:]:
        raise SystemExit(f"images of {generated.images.shape[1:]} and {amnist.images.shape[1:]} px")
    parts = [(generated, np.arange(len(generated))), (amnist, np.flatnonzero(amnist.split != SPLITS["test"]))]
    cat = lambda name: np.concatenate([getattr(d, name)[i] for d, i in parts])
    traj, traj_offsets = _ragged(parts, "traj", ("traj_points",))
    path, path_offsets = _ragged(parts, "path", ("path_points", "path_s", "path_dy", "path_ddy"))
    manifest = {**generated.manifest, "variant": "mixed",
                "mixed": [generated.manifest.get("settings"), amnist.manifest.get("settings")]}
    return DigitDataset(images=cat("images"), labels=cat("labels"), split=cat("split"), traj_offsets=traj_offsets,
                        path_offsets=path_offsets, dmp_params=cat("dmp_params"), dmp_error=cat("dmp_error"),
                        aldmp_params=cat("aldmp_params"), aldmp_error=cat("aldmp_error"), manifest=manifest,
                        **traj, **path)


if __name__ == "__main__":
    if len(sys.argv) != 4:
        raise SystemExit(__doc__)
    data = mix(load_dataset(sys.argv[1]), load_dataset(sys.argv[2]))
    data.save(sys.argv[3])
    print(f"{sys.argv[3]}: {len(data)} samples, splits {np.bincount(data.split, minlength=3).tolist()}")
