"""`dmptools eval predict` on photographed real digits (docs/evaluation.md): every held-out a-MNIST
digit (0, 1, 2, 4, 6, 7, 8, 9; originals) made into a phone photo of dark ink on light paper
(``images.photograph``: a random size of 64-640 px, grey paper lit unevenly, blur, noise), written as
a PNG file and given to ``eval predict``; the predicted movements scored like the benchmark's (DTW
against the person's trajectory, the legibility judge) beside the same network's predictions from
the clean images:

    python scripts/photographed_digits.py RUN [--amnist ../shared/data/amnist] [--judge judge.pt]
                                              [--per-digit N] [--seed 0]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import cv2
import numpy as np

from dmptools.digits.amnist import TRAIN_DIGITS, import_amnist
from dmptools.evaluation import legibility
from dmptools.evaluation.evaluate import dtw_errors
from dmptools.evaluation.images import network_input, photograph, read_grey
from dmptools.evaluation.predict import predict_images, trajectory
from dmptools.training.run import load_run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run")
    ap.add_argument("--amnist", default="../shared/data/amnist")
    ap.add_argument("--judge", default=None, help="judge cache (trained here when missing, about 2 min)")
    ap.add_argument("--per-digit", type=int, default=0, help="digits of each class, drawn at random (0: all)")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    data = import_amnist(a.amnist, copies=1)
    idx = np.flatnonzero(~np.isin(data.labels, TRAIN_DIGITS))
    if a.per_digit:
        idx = np.sort(np.concatenate([rng.choice(idx[data.labels[idx] == d], a.per_digit, replace=False)
                                      for d in np.unique(data.labels[idx])]))
    labels, targets = data.labels[idx], [data.trajectories[j] for j in idx]
    run = load_run(a.run)
    clean = [trajectory(run.spec, p, 3.0)[1] for p in run.predict(data.images[idx])]
    with tempfile.TemporaryDirectory() as tmp:
        files = []
        for j in idx:
            side = int(rng.integers(64, 641))
            files.append(Path(tmp) / f"digit_{j}.png")
            cv2.imwrite(str(files[-1]), photograph(data.images[j], (side, side), rng))
        predict_images(a.run, files, Path(tmp) / "out", refine_on_ink=False)  # the network alone, as the clean rows
        # pixels of the 40 px network input, as the clean images' predictions
        photo = [np.loadtxt(Path(tmp) / "out" / f"{f.stem}.csv", delimiter=",", skiprows=1)[:, 1:3] for f in files]
        # the same photographs without the stretch of paper and ink levels (what eval predict did before)
        size, variable = run.model.image_size, run.model.variable_size
        raw = np.stack([network_input(read_grey(f), size, variable, levels=False) for f in files])
        unstretched = [trajectory(run.spec, p, 3.0)[1] for p in run.predict(raw)]
    judge = legibility.legibility_judge(a.judge)
    rows = {"people's trajectories (ceiling)": targets, "predicted from the clean image": clean,
            "predicted from the photograph": photo, "predicted from the photograph, levels not stretched": unstretched}
    print(f"{len(idx)} held-out real digits, run {a.run}")
    print("| paths | DTW error to the person's, px | legible |\n|---|---|---|")
    for name, paths in rows.items():
        read = (legibility.read_as(judge, paths) == labels).mean()
        err = "" if paths is targets else f"{dtw_errors(paths, targets, threads=1).mean():.3f}"
        print(f"| {name} | {err} | {100 * read:.1f} % |")
    gap = dtw_errors(photo, clean, threads=1)
    print(f"photograph against clean prediction: DTW {gap.mean():.3f} px (median {np.median(gap):.3f})")


if __name__ == "__main__":
    main()
