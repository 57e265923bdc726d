"""The image-to-motion encoder-decoder networks of section 2.4.

Each body maps grey images (B, 1, H, W) to P raw outputs (B, P); :class:`MotionNet` adds the
:class:`~dmptools.nets.head.ParameterHead` that turns them into real DMP or AL-DMP parameters.
Hidden layers use ReLU. The two convolutional layers that CIMEDNet, CIMEDNet+ and VIMEDNet start
with are exactly the digit classifier's ``features`` (conv 5x5 -> 10, max pool, ReLU, conv 5x5 ->
20, max pool, ReLU), so all of them can start from a trained classifier (Table 2.1).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from dmptools.nets.classifier import classifier_features, feature_size
from dmptools.nets.head import ParameterHead


def mlp(sizes: Sequence[int]) -> nn.Sequential:
    """Fully connected layers of the given sizes, ReLU between them, the last one linear."""
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(a, b))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class IMEDNet(nn.Module):
    """Fully connected: H*W -> 1500 -> 1300 -> 1000 -> 600 -> 200 -> 20 -> 35 -> P (2.4.1, Fig. 2.3)."""

    HIDDEN = (1500, 1300, 1000, 600, 200, 20, 35)

    def __init__(self, n_out: int, image_size: int = 40):
        super().__init__()
        self.layers = nn.Sequential(nn.Flatten(), mlp((image_size * image_size, *self.HIDDEN, n_out)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.layers(x)


class CIMEDNet(nn.Module):
    """Convolutional encoder, dropout 0.5, then fully connected layers (2.4.2).

    ``fc_encoder=True`` is Fig. 2.5 (600 -> 200 -> 20 -> 35 -> P; the network of the later
    experiments); ``False`` is the fully convolutional encoder of Fig. 2.4 (20 -> 35 -> P). The
    first fully connected layer's size depends on the input size: one network per image size.
    """

    def __init__(self, n_out: int, image_size: int = 40, fc_encoder: bool = True, dropout: float = 0.5):
        super().__init__()
        side = feature_size(image_size)
        if side < 1:
            raise ValueError(f"CIMEDNet needs images of at least 16 x 16 px, got {image_size}")
        hidden = (600, 200, 20, 35) if fc_encoder else (20, 35)
        self.features = classifier_features()
        self.decoder = nn.Sequential(nn.Dropout(dropout), nn.Flatten(), mlp((20 * side * side, *hidden, n_out)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.decoder(self.features(x))


class GlobalMaxPool(nn.Module):
    """(B, C, H, W) -> (B, C): the maximum of each channel, whatever H and W are (2.4.3)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.amax(x, dim=(2, 3))


class CIMEDNetPlus(nn.Module):
    """CIMEDNet+ (Fig. 2.6): the two classifier convolutions, global max pooling (the 20-neuron
    latent space), then 35 -> P. Takes images of any size of at least 16 x 16 px."""

    def __init__(self, n_out: int):
        super().__init__()
        self.features = classifier_features()
        self.decoder = nn.Sequential(GlobalMaxPool(), mlp((20, 35, n_out)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.decoder(self.features(x))


class VIMEDNet(nn.Module):
    """VIMEDNet (Fig. 2.7): four convolutions each followed by max pooling, global max pooling to
    a 35-neuron bottleneck, and three fully connected layers 35 -> ``wide`` -> 45 -> P.

    The dissertation gives the parameter count (642,260 with 55 outputs, 46 more with 56, so the
    last hidden layer has 45 neurons) but no channel widths. The default puts the parameters in
    the decoder: the classifier's two convolutions, then 20 -> 22 and 22 -> 35 maps (5x5,
    zero-padded so that 40 px inputs still reach the global pool), and a 7458-neuron decoder layer:
    exactly 642,260 parameters, about 12 M multiply-adds per 80 x 80 image. A conv-heavy design of
    the same count (``channels=(32, 176, 250)``, ``wide=282``, ``kernel_sizes=(5, 5, 3, 3)``) costs far more
    (docs/training.md has both measured).
    """

    def __init__(self, n_out: int, channels: Sequence[int] = (10, 20, 22), wide: int = 7458,
                 kernel_sizes: Sequence[int] = (5, 5, 5, 5)):
        super().__init__()
        c1, c2, c3 = channels
        k1, k2, k3, k4 = kernel_sizes
        self.features = nn.Sequential(
            nn.Conv2d(1, c1, k1), nn.MaxPool2d(2), nn.ReLU(),
            nn.Conv2d(c1, c2, k2), nn.MaxPool2d(2), nn.ReLU(),
        )
        self.trunk = nn.Sequential(
            nn.Conv2d(c2, c3, k3, padding=k3 // 2), nn.MaxPool2d(2, ceil_mode=True), nn.ReLU(),
            nn.Conv2d(c3, 35, k4, padding=k4 // 2), nn.MaxPool2d(2, ceil_mode=True), nn.ReLU(),
        )
        self.decoder = nn.Sequential(GlobalMaxPool(), mlp((35, wide, 45, n_out)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.decoder(self.trunk(self.features(x)))


class MotionNet(nn.Module):
    """An encoder-decoder body and its parameter head: images -> real primitive parameters.

    forward(images (B, H, W) or (B, 1, H, W), float) -> params (B, P). ``features`` is the body's
    classifier-compatible convolutional part (None for IMEDNet).
    """

    def __init__(self, name: str, body: nn.Module, head: ParameterHead, image_size: int, variable_size: bool):
        super().__init__()
        self.name, self.image_size, self.variable_size = name, image_size, variable_size
        self.body, self.head = body, head

    @property
    def features(self) -> nn.Sequential | None:
        return getattr(self.body, "features", None)

    def check_images(self, x: torch.Tensor) -> torch.Tensor:
        if x.dim() == 3:
            x = x.unsqueeze(1)
        if x.dim() != 4 or x.shape[1] != 1:
            raise ValueError(f"images must have shape (B, H, W) or (B, 1, H, W), got {tuple(x.shape)}")
        h, w = x.shape[-2:]
        if not self.variable_size and (h, w) != (self.image_size, self.image_size):
            raise ValueError(f"{self.name} takes {self.image_size} x {self.image_size} px images "
                             f"(its input size is fixed), got {h} x {w}")
        if self.variable_size and min(h, w) < 16:
            raise ValueError(f"{self.name} needs images of at least 16 x 16 px, got {h} x {w}")
        return x

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.head(self.body(self.check_images(images)))
