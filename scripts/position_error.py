"""Splits a DMP network's error on a background dataset into where and what: the mean distance to
the target trajectory, the same after removing the best translation of each prediction (the error
of the shape), and how well the predicted start follows the true one.

    python scripts/position_error.py RUN DATA.npz [--split test] [--n 1000]

Made for Table 2.4 (docs/results.md): CIMEDNet+ pools globally after two unpadded convolutions,
so nothing in it knows where on the background the digit was pasted.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from dmptools.digits.dataset import load_dataset
from dmptools.training.data import translate_params
from dmptools.training.run import load_run

SPLITS = {"train": 0, "val": 1, "test": 2}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run")
    ap.add_argument("data")
    ap.add_argument("--split", choices=tuple(SPLITS), default="test")
    ap.add_argument("--n", type=int, default=1000, help="the first N samples of the split")
    a = ap.parse_args()
    torch.set_num_threads(1)
    run, data = load_run(a.run), load_dataset(a.data)
    if run.options.head != "dmp":
        raise SystemExit("the run must have a DMP head (its targets are time-sampled trajectories)")
    index = np.flatnonzero(data.split == SPLITS[a.split])[: a.n]
    points, lengths = data.padded_trajectories(index)
    true = data.dmp_params[index]
    if run.frame == "digit" and data.digit_offsets is not None:  # compare in the run's frame
        o = data.digit_offsets[index]
        points, true = points - o[:, None, :], translate_params(true, -o, run.spec)
    params = run.predict(data.images[index])
    err, shape = [], []
    for p, target, n in zip(params, points, lengths):
        d = run.spec.rollout(p, int(n)) - target[:n]
        err.append(np.linalg.norm(d, axis=1).mean())
        shape.append(np.linalg.norm(d - d.mean(0), axis=1).mean())
    y0 = run.spec.layout["y0"]
    corr = [np.corrcoef(params[:, y0][:, k], true[:, y0][:, k])[0, 1] for k in range(2)]
    print(f"{run.model.name} ({run.frame} frame) on {len(index)} {a.split} samples: error {np.mean(err):.2f} px, "
          f"after the best translation {np.mean(shape):.2f} px; "
          f"correlation of predicted and true start x {corr[0]:.2f}, y {corr[1]:.2f}")


if __name__ == "__main__":
    main()
