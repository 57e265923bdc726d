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
    if len(train) < 2 or len(val) < 1:
        raise ValueError(f"an autoencoder needs at least 2 training and 1 validation DMPs, got {len(train)} and "
                         f"{len(val)}")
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


FORMAT, VERSION = "dmptools-latent-space", 1  # in every file of a latent-space folder
FILES = ("ae-tanh.pt", "ae-linear.pt", "pca.npz")


class LatentError(ValueError):
    """A latent-space file that is missing, unreadable, foreign, of another version or of another shape."""


def latent_space_files(spaces: dict[str, LatentSpace]) -> dict[str, bytes]:
    """The files of a latent-space folder (ae-tanh.pt, ae-linear.pt: tensors only; pca.npz), each
    with the format and its version, for ``load_latent_spaces``."""
    import io
    import json

    files = {}
    for k in ("ae-tanh", "ae-linear"):
        s, b = spaces[k], io.BytesIO()
        torch.save({"format": FORMAT, "version": VERSION, "kind": k, "state_dict": s.model.state_dict(),
                    "mean": torch.as_tensor(s.standardiser.mean), "scale": torch.as_tensor(s.standardiser.scale)}, b)
        files[f"{k}.pt"] = b.getvalue()
    pca, b = spaces["pca"], io.BytesIO()
    manifest = np.frombuffer(json.dumps({"format": FORMAT, "version": VERSION, "kind": "pca"}).encode(), np.uint8)
    np.savez(b, manifest=manifest, components=pca.model.components_, pca_mean=pca.model.mean_,
             mean=pca.standardiser.mean, scale=pca.standardiser.scale,
             explained_variance=pca.model.explained_variance_)
    files["pca.npz"] = b.getvalue()
    return files


def _header(path, doc: dict | None, kind: str) -> None:
    """Format and version. A file without them was written before the format had a version: it
    is read (as version 0) with the same checks of its values."""
    if doc is None:
        return
    if doc.get("format") != FORMAT:
        raise LatentError(f"{path} is not a dmptools latent-space file (format {doc.get('format')!r})")
    if doc.get("version") != VERSION:
        raise LatentError(f"{path} is latent-space format version {doc.get('version')!r}; this dmptools reads "
                          f"version {VERSION}: rerun `dmptools throw-rl latent`")
    if doc.get("kind") != kind:
        raise LatentError(f"{path} holds the {doc.get('kind')!r} space, expected {kind!r}")


def _standardiser(path, mean, scale, n: int) -> Standardiser:
    st = Standardiser.__new__(Standardiser)
    for name, a in (("mean", mean), ("scale", scale)):
        if a.shape != (n,) or not np.isfinite(a).all():
            raise LatentError(f"{path}: {name} must be {n} finite numbers, got shape {a.shape}"
                              f"{'' if a.shape != (n,) else ' with NaN or inf'}")
    if (scale <= 0).any():
        raise LatentError(f"{path}: scale must be positive (a standard deviation per parameter)")
    st.mean, st.scale = np.asarray(mean, np.float64), np.asarray(scale, np.float64)
    return st


def _load_autoencoder(path, act: str) -> LatentSpace:
    from dmptools.training.checkpoint import CheckpointError, load_tensors, load_weights

    saved = load_tensors(path, "autoencoder file", LatentError)
    if not isinstance(saved, dict):
        raise LatentError(f"{path} is not a dmptools latent-space file")
    _header(path, saved if "format" in saved or "version" in saved else None, f"ae-{act}")
    for key in ("state_dict", "mean", "scale"):
        if not isinstance(saved.get(key), (dict, torch.Tensor)):
            raise LatentError(f"{path} lacks {key!r}")
    try:
        model = load_weights(Autoencoder(activation=act), saved, path, "the 67-15-10-3-10-15-67 autoencoder")
    except CheckpointError as e:
        raise LatentError(str(e)) from None
    n = LAYERS[0]
    st = _standardiser(path, saved["mean"].double().numpy(), saved["scale"].double().numpy(), n)
    return LatentSpace(f"ae-{act}", st, model.eval())


def _load_pca(path) -> LatentSpace:
    import zipfile

    from sklearn.decomposition import PCA

    from dmptools.fileio import parse_json

    n = LAYERS[0]
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError, KeyError) as e:
        raise LatentError(f"{path} is not a readable PCA file (corrupted or truncated?)") from e
    doc = None
    if "manifest" in arrays:
        m = arrays.pop("manifest")
        try:
            doc = parse_json(m.tobytes(), str(path)) if m.dtype == np.uint8 else None
        except ValueError as e:
            raise LatentError(f"{path}: its manifest is not readable: {e}") from None
        if not isinstance(doc, dict):
            raise LatentError(f"{path}: its manifest is not a JSON object")
    _header(path, doc, "pca")
    for key in ("components", "pca_mean", "mean", "scale", "explained_variance"):
        if key not in arrays:
            raise LatentError(f"{path} lacks {key!r}")
        if arrays[key].dtype.kind != "f" or not np.isfinite(arrays[key]).all():
            raise LatentError(f"{path}: {key} must be finite floating-point numbers")
    comp = arrays["components"]
    if comp.ndim != 2 or comp.shape[1] != n or not 1 <= comp.shape[0] <= n:
        raise LatentError(f"{path}: components must be (k, {n}) with 1 <= k <= {n}, got shape {comp.shape}")
    k = comp.shape[0]
    if arrays["pca_mean"].shape != (n,) or arrays["explained_variance"].shape != (k,):
        raise LatentError(f"{path}: pca_mean must be ({n},) and explained_variance ({k},), got "
                          f"{arrays['pca_mean'].shape} and {arrays['explained_variance'].shape}")
    pca = PCA(n_components=k)
    pca.components_, pca.mean_ = comp, arrays["pca_mean"]
    pca.explained_variance_, pca.n_components_ = arrays["explained_variance"], k
    return LatentSpace("pca", _standardiser(path, arrays["mean"], arrays["scale"], n), pca)


def load_latent_spaces(folder) -> dict[str, LatentSpace]:
    """The spaces written by ``throw-rl latent`` (ae-tanh.pt, ae-linear.pt, pca.npz), each
    validated (format, version, tensors and shapes, finite values): LatentError names the file and
    the problem."""
    from pathlib import Path

    folder = Path(folder)
    if not folder.is_dir():
        raise LatentError(f"{folder} is not a folder written by `dmptools throw-rl latent`")
    for name in FILES:
        if not (folder / name).is_file():
            raise LatentError(f"no {name} in {folder}: run `dmptools throw-rl latent` first")
    spaces = {f"ae-{act}": _load_autoencoder(folder / f"ae-{act}.pt", act) for act in ("tanh", "linear")}
    spaces["pca"] = _load_pca(folder / "pca.npz")
    return spaces
