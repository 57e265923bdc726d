"""Latent spaces of throwing DMPs (3.1.2-3.1.3, 3.4.2): an autoencoder 67-15-10-3-10-15-67 and PCA.

Both work on standardised DMP parameters (each of the 67 parameters minus its training mean,
divided by its training standard deviation): in raw units the forcing-term weights would decide
everything. The autoencoder's hidden layers use tanh, its output is linear (``activation="linear"``
is the ablation of Table 3.1: every layer linear, the same number of parameters); PCA keeps
3 components (scikit-learn). Latent values of the autoencoder lie in [-1, 1] (tanh).

The reproduction error (3.32) of a DMP is the mean joint-space distance between the rollout of the
DMP passed through the latent space and the rollout of the original, over the original's samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from dmptools.primitives import DMP

LAYERS = (67, 15, 10, 3, 10, 15, 67)


class Standardiser:
    """Per-parameter standardisation fitted on training parameters (n, P)."""

    def __init__(self, params: np.ndarray):
        self.mean = params.mean(0)
        self.scale = np.maximum(params.std(0), 1e-9 * np.maximum(1.0, np.abs(self.mean)))

    def __call__(self, params: np.ndarray) -> np.ndarray:
        return (params - self.mean) / self.scale

    def inverse(self, z: np.ndarray) -> np.ndarray:
        return z * self.scale + self.mean


class Autoencoder(nn.Module):
    """67-15-10-3-10-15-67; tanh hidden layers and a linear output (3.4.2), or all linear."""

    def __init__(self, layers=LAYERS, activation: str = "tanh"):
        super().__init__()
        if activation not in ("tanh", "linear"):
            raise ValueError(f"activation must be 'tanh' or 'linear', got {activation!r}")
        act = nn.Tanh if activation == "tanh" else nn.Identity
        k = layers.index(min(layers))
        enc, dec = [], []
        for i in range(len(layers) - 1):
            part = enc if i < k else dec
            part.append(nn.Linear(layers[i], layers[i + 1]))
            if i < len(layers) - 2:
                part.append(act())
        self.encoder, self.decoder = nn.Sequential(*enc), nn.Sequential(*dec)

    def forward(self, x):
        return self.decoder(self.encoder(x))


@dataclass
class LatentSpace:
    """A fitted latent space: ``encode`` (n, P) -> (n, 3) and ``decode`` (n, 3) -> (n, P), in real DMP
    parameters."""

    kind: str
    standardiser: Standardiser
    model: object

    def encode(self, params) -> np.ndarray:
        z = self.standardiser(np.asarray(params, dtype=np.float64))
        if self.kind == "pca":
            return self.model.transform(z)
        with torch.no_grad():
            return self.model.encoder(torch.as_tensor(z, dtype=torch.float32)).double().numpy()

    def decode(self, latent) -> np.ndarray:
        latent = np.asarray(latent, dtype=np.float64)
        if self.kind == "pca":
            z = self.model.inverse_transform(latent)
        else:
            with torch.no_grad():
                z = self.model.decoder(torch.as_tensor(latent, dtype=torch.float32)).double().numpy()
        return self.standardiser.inverse(z)


def fit_pca(train: np.ndarray, n_components: int = 3) -> LatentSpace:
    from sklearn.decomposition import PCA

    st = Standardiser(train)
    return LatentSpace("pca", st, PCA(n_components=n_components).fit(st(train)))


def fit_autoencoder(train: np.ndarray, val: np.ndarray, activation: str = "tanh", *, epochs: int, patience: int,
                    lr: float = 1e-3, batch_size: int = 128, seed: int = 0) -> LatentSpace:
    """Adam on the mean squared error of standardised parameters, at most ``epochs``, stopped when
    the validation error has not improved for ``patience``; the best-validation weights. (The
    experiments' epochs and patience: dmptools.experiments.configs.Latent.)"""
    st = Standardiser(train)
    torch.manual_seed(seed)
    model = Autoencoder(activation=activation)
    x, xv = torch.as_tensor(st(train), dtype=torch.float32), torch.as_tensor(st(val), dtype=torch.float32)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    gen = torch.Generator().manual_seed(seed)
    best, best_state, since = np.inf, None, 0
    for _ in range(epochs):
        model.train()
        for idx in torch.randperm(len(x), generator=gen).split(batch_size):
            loss = ((model(x[idx]) - x[idx]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        with torch.no_grad():
            v = float(((model(xv) - xv) ** 2).mean())
        if v < best:
            best, best_state, since = v, {k: t.clone() for k, t in model.state_dict().items()}, 0
        else:
            since += 1
            if since >= patience:
                break
    model.load_state_dict(best_state)
    return LatentSpace(f"ae-{activation}", st, model.eval())


def reproduction_errors(spec: DMP, params: np.ndarray, reproduced: np.ndarray) -> np.ndarray:
    """(3.32) per DMP: mean over the original's samples of |y_reproduced - y_original| (rad)."""
    tau = params[:, spec.tau_index]
    n = np.maximum(np.round(tau / spec.dt).astype(int) + 1, 2)
    reproduced = reproduced.copy()
    reproduced[:, spec.tau_index] = np.maximum(reproduced[:, spec.tau_index], 1e-3)
    y0 = spec.rollout(params, int(n.max()))
    y1 = spec.rollout(reproduced, int(n.max()))
    mask = np.arange(y0.shape[1])[None, :] < n[:, None]
    return np.where(mask, np.linalg.norm(y1 - y0, axis=2), 0).sum(1) / n


def load_latent_spaces(folder) -> dict[str, LatentSpace]:
    """The spaces written by ``throw-rl latent`` (ae-tanh.pt, ae-linear.pt, pca.npz), validated."""
    from pathlib import Path

    from sklearn.decomposition import PCA

    folder = Path(folder)
    spaces = {}
    for act in ("tanh", "linear"):
        path = folder / f"ae-{act}.pt"
        if not path.is_file():
            raise FileNotFoundError(f"no {path.name} in {folder}: run `dmptools throw-rl latent` first")
        saved = torch.load(path, map_location="cpu", weights_only=True)
        model = Autoencoder(activation=act)
        model.load_state_dict(saved["state_dict"])
        st = Standardiser.__new__(Standardiser)
        st.mean, st.scale = saved["mean"].numpy(), saved["scale"].numpy()
        spaces[f"ae-{act}"] = LatentSpace(f"ae-{act}", st, model.eval())
    path = folder / "pca.npz"
    if not path.is_file():
        raise FileNotFoundError(f"no pca.npz in {folder}: run `dmptools throw-rl latent` first")
    with np.load(path, allow_pickle=False) as z:
        pca = PCA(n_components=z["components"].shape[0])
        pca.components_, pca.mean_ = z["components"], z["pca_mean"]
        pca.explained_variance_ = z["explained_variance"]
        pca.n_components_ = z["components"].shape[0]
        st = Standardiser.__new__(Standardiser)
        st.mean, st.scale = z["mean"], z["scale"]
    spaces["pca"] = LatentSpace("pca", st, pca)
    return spaces
