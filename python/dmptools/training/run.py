"""A finished (or running) training run, loaded for prediction: ``load_run(RUN)``."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from dmptools import nets
from dmptools.primitives import ALDMP, DMP, _Spec
from dmptools.training.checkpoint import load_checkpoint, load_weights
from dmptools.training.config import TrainConfig
from dmptools.training.rundir import RunError, plain, read_run_config


@dataclass
class Run:
    """A trained network with its primitive spec and options.

    ``model`` holds the best-validation weights, in eval mode, on the CPU.
    """

    path: Path
    model: nets.MotionNet
    spec: DMP | ALDMP
    config: dict
    epoch: int

    @property
    def options(self) -> TrainConfig:
        return TrainConfig.from_stored(self.config["options"])

    @property
    def frame(self) -> str:
        """The frame of the run's movements: "digit" when trained on digits pasted onto backgrounds
        with targets in the digit's own frame (a digit image's pixels, wherever the digit is), else
        "image" (the pixels of its input)."""
        recorded = self.config.get("samples", {}).get("frame")
        if recorded is not None:
            return recorded
        composited = self.config.get("samples", {}).get("composited_each_epoch")
        return "digit" if composited and self.options.target_frame == "digit" else "image"

    @torch.no_grad()
    def predict(self, images, batch_size: int | None = None) -> np.ndarray:
        """Real parameters (B, P) float64 for images (B, H, W) in the dataset's convention
        (float, white digit on dark paper, the training size unless the network takes any size).
        ``batch_size`` None: 256 images of 40 x 40 px, fewer of larger ones (8 of 680 x 680)."""
        x = torch.as_tensor(np.asarray(images), dtype=torch.float32)
        if x.ndim == 2:
            x = x[None]
        if x.ndim != 3 or len(x) == 0:
            raise ValueError(f"images must have shape (B, H, W) with B >= 1, got {tuple(x.shape)}")
        if not torch.isfinite(x).all():
            raise ValueError("images hold NaN or inf")
        device = next(self.model.parameters()).device
        if batch_size is None:
            batch_size = max(1, min(256, 4_000_000 // (x.shape[1] * x.shape[2])))
        out = [self.model(chunk.to(device)).double().cpu() for chunk in x.split(batch_size)]
        return torch.cat(out).numpy()


def load_run(path: str | os.PathLike, which: str = "best") -> Run:
    """Loads the run directory ``path``: its config.json and ``best.pt`` (or ``last.pt``),
    validated against each other (model, head, image size, spec)."""
    path = Path(path)
    if which not in ("best", "last"):
        raise ValueError(f"which must be 'best' or 'last', got {which!r}")
    if not (path / "config.json").is_file():
        raise RunError(f"{path} is not a training run (no config.json)")
    config = read_run_config(path)
    try:
        TrainConfig.from_stored(config["options"])  # read by Run.options: checked here, naming the file
    except (TypeError, ValueError) as e:
        raise RunError(f"{path / 'config.json'} holds invalid options: {e}") from None
    m = config["model"]
    try:
        spec = _Spec.from_dict(m["spec"])
    except (ValueError, TypeError) as e:
        raise RunError(f"{path / 'config.json'}: model.spec is invalid: {e}") from None
    ckpt = load_checkpoint(path / f"{which}.pt", {"model": m["model"], "head": m["head"],
                                                  "image_size": m["image_size"], "spec": plain(m["spec"])})
    model = load_weights(nets.build(m["model"], m["head"], m["image_size"], spec), ckpt, path / f"{which}.pt",
                         f"the {m['model']} its run describes")
    return Run(path, model.eval(), spec, config, int(ckpt["epoch"]))
