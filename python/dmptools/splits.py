"""Train / validation / test split codes, shared by every dataset."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def assign_splits(labels: np.ndarray, fractions: Sequence[float], rng: np.random.Generator,
                  groups: np.ndarray | None = None) -> np.ndarray:
    """Stratified random split codes (0 train, 1 val, 2 test) per label; samples sharing a group
    id (augmented copies of one source) always land in the same split."""
    groups = np.arange(len(labels)) if groups is None else np.asarray(groups)
    split = np.zeros(len(labels), np.int8)
    for label in np.unique(labels):
        g = np.unique(groups[labels == label])
        g = g[rng.permutation(len(g))]
        n_val, n_test = int(round(fractions[1] * len(g))), int(round(fractions[2] * len(g)))
        n_train = len(g) - n_val - n_test  # rounding goes to training, never into an empty split
        for code, members in ((1, g[n_train : n_train + n_val]), (2, g[n_train + n_val :])):
            split[np.isin(groups, members) & (labels == label)] = code
    return split
