"""The throwing experiments of chapter 3 as functions that write results beside their figures.

``latent_experiment``: the autoencoder, its linear ablation and PCA on the training split of a
throwing dataset; the reproduction errors (3.32) on its test split (Table 3.1) and the latent
space of the autoencoder coloured by target distance (Fig. 3.7).
"""

from __future__ import annotations

import csv
import io
import json
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from dmptools.fileio import atomic_file, writable_dir
from dmptools.throwing.dataset import load_dataset
from dmptools.throwing.latent import fit_autoencoder, fit_pca, reproduction_errors

PUBLISHED_TABLE_3_1 = {"ae-tanh": (0.0157, 0.0003), "pca": (0.0781, 0.0016), "ae-linear": (0.0516, 0.0019)}
NAMES = {"ae-tanh": "AE", "pca": "PCA", "ae-linear": "AE with linear activation functions"}


def _write(path: Path, data: bytes) -> None:
    with atomic_file(path) as f:
        f.write(data)


def latent_experiment(data_path: str | os.PathLike, out: str | os.PathLike, epochs: int = 500, patience: int = 50,
                      seed: int = 0, progress: Callable[[str], None] | None = None) -> dict:
    """Writes latent.md, latent.json, latent.csv (per test DMP), latent.png and the fitted spaces
    (ae-tanh.pt, ae-linear.pt: tensors only; pca.npz) into ``out``. Returns the table."""
    out = writable_dir(out)
    data = load_dataset(data_path)
    P = data.dmp_params
    train, val, test = (P[data.split == k] for k in (0, 1, 2))
    if min(len(train), len(val), len(test)) < 5:
        raise ValueError(f"the dataset's splits are too small ({len(train)}, {len(val)}, {len(test)} throws)")
    spaces = {"pca": fit_pca(train)}
    for act in ("tanh", "linear"):
        if progress:
            progress(f"training the {act} autoencoder")
        spaces[f"ae-{act}"] = fit_autoencoder(train, val, act, epochs=epochs, patience=patience, seed=seed)
    errors = {k: reproduction_errors(data.spec, test, s.decode(s.encode(test))) for k, s in spaces.items()}
    table = {k: {"mean_rad": float(e.mean()), "std_rad": float(e.std(ddof=1)), "n_test": int(len(e)),
                 "published": PUBLISHED_TABLE_3_1[k]} for k, e in errors.items()}
    result = {"dataset": str(Path(data_path).resolve()), "n_train": len(train), "n_val": len(val),
              "epochs": epochs, "seed": seed, "table_3_1": table}
    _write(out / "latent.json", (json.dumps(result, indent=2) + "\n").encode())
    lines = ["# Reproduction errors of the latent spaces (Table 3.1)", "",
             f"Test split: {len(test)} throws; eq. (3.32), mean ± std over the test DMPs, joint space.", "",
             "| latent space | joint trajectory error, rad | dissertation |", "|---|---|---|"]
    lines += [f"| {NAMES[k]} | {v['mean_rad']:.4f} ± {v['std_rad']:.4f} | {v['published'][0]:.4f} ± "
              f"{v['published'][1]:.4f} |" for k, v in table.items()]
    _write(out / "latent.md", ("\n".join(lines) + "\n\n![latent space](latent.png)\n").encode())
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["test_index", "distance", "height", *(f"error_{k}_rad" for k in errors)])
    targets = data.targets[data.split == 2]
    for i in range(len(test)):
        w.writerow([i, f"{targets[i, 0]:.4f}", f"{targets[i, 1]:.4f}", *(f"{errors[k][i]:.6g}" for k in errors)])
    _write(out / "latent.csv", buf.getvalue().encode())
    for k in ("ae-tanh", "ae-linear"):
        s = spaces[k]
        b = io.BytesIO()
        torch.save({"state_dict": s.model.state_dict(), "mean": torch.as_tensor(s.standardiser.mean),
                    "scale": torch.as_tensor(s.standardiser.scale)}, b)
        _write(out / f"{k}.pt", b.getvalue())
    pca = spaces["pca"]
    b = io.BytesIO()
    np.savez(b, components=pca.model.components_, pca_mean=pca.model.mean_, mean=pca.standardiser.mean,
             scale=pca.standardiser.scale, explained_variance=pca.model.explained_variance_)
    _write(out / "pca.npz", b.getvalue())
    _latent_figure(spaces["ae-tanh"].encode(P), data.targets[:, 0], out / "latent.png")
    return result


def _latent_figure(z: np.ndarray, distance: np.ndarray, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 5), dpi=100)
    ax = fig.add_subplot(projection="3d")
    sc = ax.scatter(z[:, 0], z[:, 1], z[:, 2], c=distance, s=2, cmap="viridis")
    fig.colorbar(sc, ax=ax, label="target distance, m", shrink=0.7)
    ax.set(xlabel="z1", ylabel="z2", zlabel="z3", title="autoencoder latent space (Fig. 3.7)")
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    _write(path, buf.getvalue())
