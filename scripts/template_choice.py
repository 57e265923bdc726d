"""The class template's choice (docs/evaluation.md): the plain mean of the generated paths in their
unit squares, or that mean stretched again to fill its square, each placed on the image's ink box
and scored on the real a-MNIST 3s and 5s (the digits that may be tuned on; originals):

    python scripts/template_choice.py ../shared/data/amnist
"""

from __future__ import annotations

import sys
from dataclasses import replace

import numpy as np
from scipy import stats

from dmptools.digits.amnist import TRAIN_DIGITS, import_amnist
from dmptools.evaluation.baseline import class_templates, template_paths, unit_square
from dmptools.evaluation.evaluate import dtw_errors


def main(source: str) -> None:
    data = import_amnist(source, copies=1)
    idx = np.flatnonzero(np.isin(data.labels, TRAIN_DIGITS))
    targets = [data.trajectories[j] for j in idx]
    plain = class_templates(40)
    stretched = replace(plain, paths=np.stack([unit_square(p) for p in plain.paths]))
    print(f"{len(idx)} real 3s and 5s; pen margin {plain.margin:.2f} px")
    errors = []
    for name, t in (("plain mean (adopted)", plain), ("mean stretched to its square", stretched)):
        errors.append(dtw_errors(template_paths(t, data.images[idx], data.labels[idx]), targets, threads=1))
        print(f"{name}: DTW {errors[-1].mean():.3f} ± {errors[-1].std(ddof=1):.3f} px")
    print(f"paired Wilcoxon signed-rank (the same digits): p = {stats.wilcoxon(*errors).pvalue:.2g}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "../shared/data/amnist")
