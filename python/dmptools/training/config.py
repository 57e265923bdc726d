"""Every option of a training run, with the dissertation's settings (2.5.2) as defaults."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from dmptools.limits import check_count
from dmptools.nets import NAMES
from dmptools.parallel import check_parallel, max_parallel

LOSSES = {"dmp": ("parameter", "trajectory"), "aldmp": ("parameter", "path")}
TARGET_FRAMES = ("digit", "image")
MAX_COUNT = 1_000_000  # epochs, batch size, patience: beyond any run, refused rather than started


@dataclass(frozen=True)
class TrainConfig:
    """Options of ``dmptools train``; recorded in the run's config.json."""

    data: str
    model: str
    head: str = "dmp"
    loss: str | None = None          # None: the physical loss of the head (trajectory / path)
    epochs: int = 1000               # maximum, pretraining epochs included
    pretrain_epochs: int = 0         # the first K epochs use the parameter loss (2.5.2)
    lr: float = 5e-4                 # Adam
    batch_size: int = 128            # the global batch: split across processes under torchrun
    reset_every: int = 500           # optimizer state reset every this many epochs
    patience: int = 60               # stop when the best validation loss is this many epochs old
    seed: int = 0
    conv_init: str = "random"        # "classifier": start the convolutions from a trained digit classifier
    freeze_conv: bool = False        # keep those convolutions fixed (Table 2.1, "frozen")
    classifier_epochs: int = 10      # SGD epochs of that classifier (2.5.2)
    max_fit_error: float = 1.0       # AL-DMP head: samples whose stored fit is worse (px) are left out
    parameter_space: str = "standardised"  # parameter loss on standardised ("standardised") or raw values
    target_frame: str = "digit"      # background datasets: targets in the pasted digit's own frame ("digit",
                                     # the dissertation's: one output per digit shape, wherever it lies) or
                                     # where the digit lies in the background image ("image")
    device: str = "auto"             # "auto": CUDA when present, else CPU
    threads: int = 0                 # torch CPU threads; 0 keeps torch's default

    def __post_init__(self):
        if self.model not in NAMES:
            raise ValueError(f"unknown model {self.model!r}; choose one of {', '.join(NAMES)}")
        if self.head not in LOSSES:
            raise ValueError(f"head must be 'dmp' or 'aldmp', got {self.head!r}")
        if self.loss is None:
            object.__setattr__(self, "loss", LOSSES[self.head][1])
        if self.loss not in LOSSES[self.head]:
            raise ValueError(f"loss {self.loss!r} does not go with the {self.head} head; choose "
                             f"{' or '.join(LOSSES[self.head])}")
        for name in ("epochs", "batch_size", "reset_every", "patience", "classifier_epochs"):
            check_count(name, getattr(self, name), MAX_COUNT)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be a whole number >= 0, got {self.seed!r}")
        if (isinstance(self.pretrain_epochs, bool) or not isinstance(self.pretrain_epochs, int)
                or not 0 <= self.pretrain_epochs <= self.epochs):
            raise ValueError(f"pretrain_epochs must be in 0..epochs ({self.epochs}), got {self.pretrain_epochs}")
        if self.pretrain_epochs and self.loss == "parameter":
            raise ValueError("pretraining with the parameter loss needs --loss trajectory or path to follow it")
        if isinstance(self.lr, bool) or not isinstance(self.lr, (int, float)) or not 0 < self.lr < float("inf"):
            raise ValueError(f"lr must be positive and finite, got {self.lr}")
        if self.conv_init not in ("random", "classifier"):
            raise ValueError(f"conv_init must be 'random' or 'classifier', got {self.conv_init!r}")
        if self.model == "imednet" and (self.conv_init != "random" or self.freeze_conv):
            raise ValueError("imednet has no convolutional layers to initialise or freeze")
        if self.freeze_conv and self.conv_init != "classifier":
            raise ValueError("--freeze-conv keeps pretrained convolutions: use it with --conv-init classifier")
        if isinstance(self.max_fit_error, bool) or not isinstance(self.max_fit_error, (int, float)) \
                or not self.max_fit_error > 0:
            raise ValueError(f"max_fit_error must be positive, got {self.max_fit_error}")
        if self.parameter_space not in ("standardised", "raw"):
            raise ValueError(f"parameter_space must be 'standardised' or 'raw', got {self.parameter_space!r}")
        if self.target_frame not in TARGET_FRAMES:
            raise ValueError(f"target_frame must be 'digit' or 'image', got {self.target_frame!r}")
        if self.device not in ("auto", "cpu", "cuda") and not self.device.startswith("cuda:"):
            raise ValueError(f"device must be auto, cpu or cuda[:N], got {self.device!r}")
        check_parallel("threads", self.threads, zero_ok=True)

    def phase_loss(self, epoch: int) -> str:
        """The loss of epoch ``epoch`` (counted from 1): parameter while pretraining, then ``loss``."""
        return "parameter" if epoch <= self.pretrain_epochs else self.loss

    @staticmethod
    def from_stored(d: dict) -> "TrainConfig":
        """The options of a recorded run: runs recorded before ``target_frame`` existed were
        trained in the image frame. The thread count is the machine's, not the run's: a run
        trained with 32 threads loads (and resumes) on a laptop, with as many as it allows."""
        d = {"target_frame": "image", **d}
        threads = d.get("threads")
        if isinstance(threads, int) and not isinstance(threads, bool) and threads > max_parallel():
            d["threads"] = max_parallel()
        return TrainConfig.from_dict(d)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @staticmethod
    def from_dict(d: dict) -> "TrainConfig":
        names = {f.name for f in dataclasses.fields(TrainConfig)}
        unknown = set(d) - names
        if unknown:
            raise ValueError(f"unknown training options {sorted(unknown)}")
        return TrainConfig(**d)
