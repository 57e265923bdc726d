"""The choice of the refinement's settings (docs/evaluation.md): the shipped model's movements
refined on the ink of the real test 3s and 5s (the only real digits that may be tuned on) with the
defaults and with one setting changed at a time, then the defaults on generated test digits:

    python scripts/refine_tuning.py ../shared/data/amnist GENERATED.npz [--generated-digits 300]

GENERATED.npz: a natural-family dataset, e.g. the ``natural-one-way`` step of ``dmptools reproduce
--scale reduced --only pretrained-model`` (the shipped model's own test split). No held-out digit
is read.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from dmptools.digits.amnist import TRAIN_DIGITS, import_amnist
from dmptools.digits.dataset import load_dataset
from dmptools.evaluation.evaluate import digit_frame, dtw_errors, predicted_paths, refined_params
from dmptools.evaluation.refine import RefineSettings
from dmptools.training.pretrained import load_pretrained

VARIATIONS = [{"penalty": 0.01}, {"penalty": 0.1}, {"penalty": 1.0}, {"lr": 0.03}, {"lr": 0.1},
              {"iterations": 200}, {"softness": 0.25}, {"softness": 1.0}, {"ink_level": 0.35},
              {"ink_level": 0.65}, {"every": 2}]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("amnist")
    ap.add_argument("generated")
    ap.add_argument("--generated-digits", type=int, default=300)
    a = ap.parse_args()
    run = load_pretrained()
    data = import_amnist(a.amnist, copies=1)
    test = data.indices("test")
    images, targets = digit_frame(data, test[np.isin(data.labels[test], TRAIN_DIGITS)])
    params = run.predict(images)
    print(f"{len(targets)} real test 3s and 5s; the network alone: "
          f"{dtw_errors(predicted_paths(run, params), targets, threads=1).mean():.3f} px")
    print("| settings | DTW, px |\n|---|---|")
    for change in [{}, *VARIATIONS]:
        settings = replace(RefineSettings(), **change)
        e = dtw_errors(predicted_paths(run, refined_params(run, params, images, settings)), targets, threads=1)
        print(f"| {change or 'defaults'} | {e.mean():.3f} |")
    gen = load_dataset(a.generated)
    images, targets = digit_frame(gen, gen.indices("test")[: a.generated_digits])
    params = run.predict(images)
    before = dtw_errors(predicted_paths(run, params), targets, threads=1).mean()
    after = dtw_errors(predicted_paths(run, refined_params(run, params, images)), targets, threads=1).mean()
    print(f"{len(targets)} generated test digits: {before:.3f} px, refined {after:.3f} px")


if __name__ == "__main__":
    main()
