"""CNN digit classifier whose convolutional layers are pretrained for the CIMEDNet encoders.

Architecture of section 2.4.2, training settings of section 2.5.2 (SGD, lr 0.01, momentum 0.5,
batch 64, NLL loss, 10 epochs).
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import torch
from torch import nn


def classifier_features() -> nn.Sequential:
    """Conv 5x5 -> 10 maps, max pool 2x2, ReLU, conv 5x5 -> 20 maps, max pool 2x2, ReLU (2.4.2):
    shared by the classifier and the CIMEDNet / CIMEDNet+ / VIMEDNet encoders."""
    return nn.Sequential(
        nn.Conv2d(1, 10, kernel_size=5), nn.MaxPool2d(2), nn.ReLU(),
        nn.Conv2d(10, 20, kernel_size=5), nn.MaxPool2d(2), nn.ReLU(),
    )


def feature_size(side: int) -> int:
    """Side of the features' maps for an input side: ((H - 4) // 2 - 4) // 2."""
    return ((side - 4) // 2 - 4) // 2


class DigitClassifier(nn.Module):
    """Grey image (B, 1, H, W) or (B, H, W) -> log-probabilities of the 10 digits (B, 10).

    ``features`` (conv 5x5 -> 10 maps, max pool 2x2, ReLU, conv 5x5 -> 20 maps, max pool 2x2, ReLU)
    maps (B, 1, H, W) to (B, 20, H', W'), H' = ((H - 4) // 2 - 4) // 2, i.e. (B, 20, 7, 7) at 40x40.
    It is a separate ``nn.Sequential`` so that its pretrained weights can be copied into the first
    layers of a CIMEDNet encoder, e.g. ``encoder[:6].load_state_dict(clf.features.state_dict())``
    or ``copy.deepcopy(clf.features)``. ``head`` (dropout 0.5, flatten, FC 320, ReLU, FC 50, ReLU,
    FC 10, log-softmax) is discarded then.
    """

    def __init__(self, image_size: int | tuple[int, int] = 40, n_classes: int = 10, dropout: float = 0.5):
        super().__init__()
        h, w = (image_size, image_size) if isinstance(image_size, int) else image_size
        fh, fw = feature_size(h), feature_size(w)
        if fh < 1 or fw < 1:
            raise ValueError(f"image_size must be at least 16 x 16 px, got {h} x {w}")
        self.image_size = (h, w)
        self.features = classifier_features()
        self.head = nn.Sequential(
            nn.Dropout(dropout), nn.Flatten(),
            nn.Linear(20 * fh * fw, 320), nn.ReLU(),
            nn.Linear(320, 50), nn.ReLU(),
            nn.Linear(50, n_classes), nn.LogSoftmax(dim=1),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, H, W) or (B, 1, H, W) -> log-probabilities (B, n_classes)."""
        if x.dim() == 3:
            x = x.unsqueeze(1)
        return self.head(self.features(x))


def _check(images: np.ndarray, labels: np.ndarray | None = None) -> tuple[torch.Tensor, torch.Tensor | None]:
    images = np.asarray(images)
    shape = None if labels is None else np.asarray(labels).shape
    if images.ndim != 3 or shape not in (None, images.shape[:1]):
        raise ValueError(f"expected images (B, H, W) and labels (B,), got {images.shape} and {shape}")
    return (torch.as_tensor(images, dtype=torch.float32),
            None if labels is None else torch.as_tensor(np.asarray(labels), dtype=torch.int64))


def train_classifier(images: np.ndarray, labels: np.ndarray, epochs: int = 10, batch_size: int = 64,
                     lr: float = 0.01, momentum: float = 0.5, seed: int = 0,
                     progress: Callable[[int, float], None] | None = None,
                     device: str | torch.device = "cpu") -> DigitClassifier:
    """Trains a DigitClassifier on images (B, H, W) float32 and labels (B,) in 0..9.

    SGD with momentum on the NLL loss, reshuffled every epoch. Deterministic for a seed on a given
    machine and thread count: calls ``torch.manual_seed(seed)`` (initial weights, dropout) and
    shuffles with its own ``torch.Generator``. ``progress(epoch, mean_loss)`` is called after each
    epoch (epoch counted from 1). Returns the model on ``device``, in eval mode.
    """
    x, y = _check(images, labels)
    if len(y) == 0 or y.min() < 0 or y.max() > 9:
        raise ValueError("labels must be a non-empty array of digits 0..9")
    torch.manual_seed(seed)
    model = DigitClassifier(tuple(x.shape[1:])).to(device)
    opt = torch.optim.SGD(model.parameters(), lr=lr, momentum=momentum)
    gen = torch.Generator().manual_seed(seed)
    for epoch in range(1, epochs + 1):
        model.train()
        total = 0.0
        for idx in torch.randperm(len(y), generator=gen).split(batch_size):
            xb, yb = x[idx].to(device), y[idx].to(device)
            loss = nn.functional.nll_loss(model(xb), yb)
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        if progress is not None:
            progress(epoch, total / len(y))
    return model.eval()


@torch.no_grad()
def predict(model: nn.Module, images: np.ndarray, batch_size: int = 512) -> np.ndarray:
    """The most probable digit (B,) int64 of each image (B, H, W); eval mode."""
    x, _ = _check(images)
    was_training = model.training
    model.eval()
    device = next(model.parameters()).device
    out = [model(xb.to(device)).argmax(1).cpu() for xb in x.split(batch_size)]
    model.train(was_training)
    return torch.cat(out).numpy() if out else np.zeros(0, np.int64)  # no batches for no images


def accuracy(model: nn.Module, images: np.ndarray, labels: np.ndarray, batch_size: int = 512) -> float:
    """Fraction of images (B, H, W) whose most probable class equals labels (B,); eval mode."""
    _, y = _check(images, labels)
    if len(y) == 0:
        raise ValueError("accuracy of an empty set")
    return float((predict(model, images, batch_size) == y.numpy()).mean())
