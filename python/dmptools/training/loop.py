"""The training procedure of section 2.5.2 and the run directory it writes.

Adam (lr 5e-4, batch 128), optimizer state reset every 500 epochs and at the switch from
parameter pretraining to the trajectory / path loss, early stopping when the best validation
loss of the final loss has not improved for 60 epochs, the best-validation weights kept.

Every random draw of an epoch (shuffling, dropout, background compositing) comes from a
generator seeded by (seed, epoch), so a run resumed from ``last.pt`` continues exactly as the
uninterrupted run would have.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from collections.abc import Callable
from contextlib import ExitStack
from pathlib import Path

import numpy as np
import torch

import dmptools
from dmptools import nets
from dmptools.digits.dataset import load_dataset
from dmptools.fileio import file_sha256, folder_lock, write_atomic
from dmptools.training.checkpoint import CheckpointError, load_checkpoint, load_weights, save_checkpoint
from dmptools.training.config import TrainConfig
from dmptools.training.data import TrainingData
from dmptools.training.distributed import World, setup, teardown
from dmptools.training.losses import sample_errors_px, sample_losses
from dmptools.training.rundir import (RUN_FORMAT, RUN_VERSION, RunError, check_run_dir, plain,
                                       read_run_config, write_metrics)

RUNTIME_OPTIONS = ("device", "threads")  # may differ on resume: they do not change what is computed


def _seed(*keys: int) -> int:
    return int(np.random.SeedSequence([k & 0xFFFFFFFF for k in keys]).generate_state(1)[0])


def weights_digest(model: torch.nn.Module) -> int:
    """A 63-bit digest of every weight and buffer: equal digests mean equal weights."""
    h = hashlib.sha256()
    for name, t in model.state_dict().items():
        h.update(name.encode())
        h.update(t.detach().cpu().contiguous().numpy().tobytes())
    return int.from_bytes(h.digest()[:8], "little") >> 1


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise RunError(f"--device {name}: no CUDA device is available")
    return torch.device(name)


class _Loop:
    """State of one training run; ``run()`` does the epochs."""

    def __init__(self, config: TrainConfig | None, out: Path, resume: bool, world: World, device: torch.device,
                 log: Callable[[str], None]):
        self.out, self.world, self.device, self.log = out, world, device, log
        stored = read_run_config(out) if resume else None
        if stored is not None:
            try:
                saved = TrainConfig.from_stored(stored["options"])
            except (TypeError, ValueError) as e:
                raise RunError(f"{out / 'config.json'} holds invalid options: {e}") from e
            if config is not None:
                background = stored.get("samples", {}).get("composited_each_epoch")
                diff = [k for k, v in config.to_dict().items() if k not in RUNTIME_OPTIONS and saved.to_dict()[k] != v
                        and (background or k != "target_frame")]  # the frame means nothing without a background
                if diff:
                    raise RunError(f"--resume: options {diff} differ from those {out} was started with")
                saved = TrainConfig.from_dict({**saved.to_dict(), **{k: getattr(config, k) for k in RUNTIME_OPTIONS}})
            config = saved
        if config is None:
            raise RunError("a new run needs a TrainConfig")
        self.config = config
        if config.threads:
            torch.set_num_threads(config.threads)
        path = Path(config.data)
        if not path.is_file():
            raise FileNotFoundError(f"no dataset file at {path}")
        self.dataset_sha = file_sha256(path)
        if stored is not None and stored["dataset"]["sha256"] != self.dataset_sha:
            raise RunError(f"the dataset {path} changed since {out} was started (sha256 differs)")
        dataset = load_dataset(path)
        self.data = TrainingData(dataset, config.head, config.max_fit_error, config.seed, config.target_frame)
        self.spec = self.data.spec
        torch.manual_seed(_seed(config.seed, 0, 1))
        self.model = nets.build(config.model, config.head, self.data.image_size, self.spec).to(device)
        self.expect = {"model": config.model, "head": config.head, "image_size": self.data.image_size,
                       "spec": plain(self.spec.to_dict())}
        self.rows: list[dict] = []
        self.state = {"phase": None, "best": math.inf, "best_epoch": 0, "since_best": 0, "finished": False,
                      "best_error_px": math.nan}
        self.epoch = 0
        if stored is not None and (out / "last.pt").is_file():  # else killed before its first epoch ended
            ckpt = load_checkpoint(out / "last.pt", self.expect)
            load_weights(self.model, ckpt, out / "last.pt", f"the {config.model} of the run")
            self.epoch, self.state, self.rows = int(ckpt["epoch"]), dict(ckpt["state"]), list(ckpt["metrics"])
            self._optimizer_state = ckpt["optimizer"]
            done = self.state["finished"] or self.epoch >= config.epochs
            log(f"{out} is complete ({self.epoch} epochs): nothing to resume" if done else
                f"resuming {out} after epoch {self.epoch} of at most {config.epochs}")
        else:
            if stored is not None:
                if (out / "best.pt").exists():  # trained once: starting over would overwrite its best weights
                    raise RunError(f"cannot resume {out}: it holds best.pt but no last.pt, the checkpoint a run "
                                   "resumes from; train into another --out, or remove the run to start it over")
                log(f"{out} has no last.pt (stopped in its first epoch): training it from epoch 1")
            self._optimizer_state = None
            self.model.head.fit(self.data.train.params.double())
            if config.conv_init == "classifier":
                self._init_from_classifier(dataset)
            if world.main:
                self._write_config(dataset.manifest)
        if config.freeze_conv:
            for p in self.model.features.parameters():
                p.requires_grad_(False)
        if len(self.data.excluded):
            log(f"left out {len(self.data.excluded)} training / validation samples whose stored AL-DMP fit error "
                f"exceeds {config.max_fit_error} px (by digit: {self.data.excluded_labels}); listed in excluded.json")
        self.val = self.data.val.to(device)
        self.ddp = self.model
        if world.size > 1:
            self.ddp = torch.nn.parallel.DistributedDataParallel(
                self.model, device_ids=[device.index] if device.type == "cuda" else None)

    def _init_from_classifier(self, dataset) -> None:
        index = self.data.train_index
        images = dataset.images[index] if dataset.digit_images is None else dataset.digit_images[index]
        clf = nets.train_classifier(images, dataset.labels[index], epochs=self.config.classifier_epochs,
                                    seed=self.config.seed, device=self.device)
        self.model.features.load_state_dict(clf.features.state_dict())
        val = self.data.val_index
        val_images = dataset.images[val] if dataset.digit_images is None else dataset.digit_images[val]
        self.classifier_accuracy = nets.accuracy(clf, val_images, dataset.labels[val])
        self.log(f"convolutions from a digit classifier ({self.config.classifier_epochs} epochs, "
                 f"validation accuracy {100 * self.classifier_accuracy:.1f} %)")

    def _write_config(self, manifest: dict) -> None:
        c = self.config
        doc = {
            "format": RUN_FORMAT, "version": RUN_VERSION, "options": c.to_dict(),
            "dataset": {"path": str(Path(c.data).resolve()), "sha256": self.dataset_sha, "manifest": manifest},
            "model": {**self.expect, "n_parameters": nets.n_trainable(self.model),
                      "published_parameters": nets.PUBLISHED_PARAMETERS[c.model]},
            "samples": {"train": len(self.data.train), "val": len(self.data.val),
                        "composited_each_epoch": self.data.composites,
                        "frame": c.target_frame if self.data.composites else "image"},
            "excluded": {"max_fit_error_px": c.max_fit_error if c.head == "aldmp" else None,
                         "count": len(self.data.excluded), "by_digit": self.data.excluded_labels},
            "classifier_val_accuracy": getattr(self, "classifier_accuracy", None),
            "world_size": self.world.size, "dmptools": dmptools.__version__, "torch": torch.__version__,
        }
        write_atomic(self.out / "config.json", json.dumps(doc, indent=2) + "\n")
        write_atomic(self.out / "excluded.json", json.dumps({"indices": self.data.excluded.tolist()}) + "\n")

    def _optimizer(self) -> torch.optim.Optimizer:
        return torch.optim.Adam([p for p in self.model.parameters() if p.requires_grad], lr=self.config.lr)

    def _batches(self, n: int, epoch: int) -> list[torch.Tensor]:
        perm = torch.randperm(n, generator=torch.Generator().manual_seed(_seed(self.config.seed, epoch, 2)))
        batches = list(perm.split(self.config.batch_size))
        if len(batches) > 1 and len(batches[-1]) < self.world.size:  # every rank needs a sample
            batches[-2:] = [torch.cat(batches[-2:])]
        if len(batches[0]) < self.world.size:
            raise RunError(f"{n} training samples cannot be shared by {self.world.size} processes")
        return batches

    def _train_epoch(self, epoch: int, kind: str, opt: torch.optim.Optimizer) -> float:
        c = self.config
        split = self.data.train_epoch(epoch)
        torch.manual_seed(_seed(c.seed, epoch, 3, self.world.rank))  # dropout masks
        self.model.train()
        total, count = 0.0, 0
        for idx in self._batches(len(split), epoch):
            batch = split.take(self.world.shard(idx)).to(self.device)
            params = self.ddp(batch.images)
            if not torch.isfinite(params).all():  # the losses would refuse them with a message about their input
                raise RunError(f"epoch {epoch}: the network's outputs are not finite; lower --lr")
            losses = sample_losses(kind, params, batch, self.spec, self.model.head, c.parameter_space)
            loss = losses.sum() * (self.world.size / len(idx))  # DDP averages: the global batch mean
            if not torch.isfinite(loss):
                raise RunError(f"epoch {epoch}: the {kind} loss is {loss.item()}; lower --lr")
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total, count = total + float(losses.detach().sum()), count + len(batch)
        total, count = self.world.sum(total, count)
        return total / count

    @torch.no_grad()
    def _validate(self, kind: str) -> tuple[float, float]:
        self.model.eval()
        losses, errors = [], []
        for idx in torch.arange(len(self.val)).split(512):
            batch = self.val.take(idx)
            params = self.model(batch.images)
            losses.append(sample_losses(kind, params, batch, self.spec, self.model.head, self.config.parameter_space))
            errors.append(sample_errors_px(params, batch, self.spec))
        self.model.train()
        return float(torch.cat(losses).mean()), float(torch.cat(errors).mean())

    def _checkpoint(self, kind: str, opt: torch.optim.Optimizer | None = None) -> dict:
        content = {**self.expect, "kind": kind, "state_dict": self.model.state_dict(), "epoch": self.epoch,
                   "state": dict(self.state)}
        if opt is not None:
            content.update(optimizer=opt.state_dict(), metrics=list(self.rows))
        return content

    def run(self, progress: Callable[[dict, dict], None] | None) -> dict:
        c, start = self.config, time.perf_counter()
        opt = self._optimizer()
        if self._optimizer_state is not None:
            opt.load_state_dict(self._optimizer_state)
        stopped = "early stop" if self.state["finished"] else "max epochs"
        summary_path = self.out / "summary.json"
        if (self.state["finished"] or self.epoch >= c.epochs) and summary_path.is_file():
            return json.loads(summary_path.read_text())  # a finished run: nothing to do
        while self.epoch < c.epochs and not self.state["finished"]:
            epoch, t0 = self.epoch + 1, time.perf_counter()
            kind = c.phase_loss(epoch)
            if kind != self.state["phase"]:  # a new loss: new optimizer, new best
                self.state.update(phase=kind, best=math.inf, best_epoch=0, since_best=0)
                opt = self._optimizer()
            elif (epoch - 1) % c.reset_every == 0:
                opt = self._optimizer()
            train_loss = self._train_epoch(epoch, kind, opt)
            val_loss, val_error = self._validate(kind)
            self.epoch = epoch
            improved = val_loss < self.state["best"]
            if improved:
                self.state.update(best=val_loss, best_epoch=epoch, since_best=0, best_error_px=val_error)
            else:
                self.state["since_best"] += 1
            if kind == c.loss and self.state["since_best"] >= c.patience:
                self.state["finished"], stopped = True, "early stop"
            row = {"epoch": epoch, "phase": kind, "train_loss": train_loss, "val_loss": val_loss,
                   "val_error_px": val_error, "lr": opt.param_groups[0]["lr"], "seconds": time.perf_counter() - t0}
            self.rows.append(row)
            if self.world.main:
                if improved:
                    save_checkpoint(self.out / "best.pt", self._checkpoint("best"))
                save_checkpoint(self.out / "last.pt", self._checkpoint("last", opt))
                write_metrics(self.out / "metrics.csv", self.rows)
                if epoch % 25 == 0:
                    self._plot()
            if progress is not None:
                progress(row, {**self.state, "epochs": c.epochs})
        digests = self.world.gather(weights_digest(self.model))
        if len(set(digests)) != 1:
            raise RuntimeError(f"the processes ended with different weights: {digests}")
        summary = {"epochs_run": self.epoch, "stopped": stopped, "best_epoch": self.state["best_epoch"],
                   "best_val_loss": self.state["best"], "best_val_error_px": self.state["best_error_px"],
                   "world_size": self.world.size, "last_weights_digest_by_rank": digests,
                   "seconds": time.perf_counter() - start}
        if self.world.main:
            self._plot()
            write_atomic(self.out / "summary.json", json.dumps(summary, indent=2) + "\n")
        return summary

    def _plot(self) -> None:
        from dmptools.training.plots import write_loss_plot

        write_loss_plot(self.rows, self.out / "loss.png", f"{self.config.model}, {self.config.head} head")


def train(config: TrainConfig | None, out: str | os.PathLike, resume: bool = False,
          progress: Callable[[dict, dict], None] | None = None, log: Callable[[str], None] | None = None) -> dict:
    """Trains ``config`` into the run directory ``out`` (or continues it with ``resume=True``,
    where ``config`` may be None: the run's own options are used). Returns the summary.

    ``progress(row, state)`` is called after every epoch with the metrics row and the loop
    state; ``log`` receives one-line messages. Under torchrun every process calls this; only
    rank 0 writes.
    """
    out = Path(out)
    device = pick_device(config.device if config is not None else "auto")
    world = setup(device)
    device = torch.device(world.device)
    existed = out.exists()
    try:
        with ExitStack() as stack:
            if world.main:  # one writer per run directory, held to the end
                check_run_dir(out, resume)
                stack.enter_context(folder_lock(out, "training", RunError))
                if not existed:  # a run refused before its first file leaves no folder behind
                    stack.callback(_remove_if_unused, out)
            loop = _Loop(config, out, resume, world, device, log if (log and world.main) else (lambda _msg: None))
            summary = loop.run(progress if world.main else None)
            world.barrier()  # rank 0 has written the run; no process leaves while another still talks
        return {**summary, "rank": world.rank}
    except CheckpointError as e:
        raise RunError(str(e)) from e
    finally:
        teardown(world)


def _remove_if_unused(out: Path) -> None:
    """The run directory this call created, when it holds nothing but the lock file."""
    try:
        if [p.name for p in out.iterdir()] == [".lock"]:
            (out / ".lock").unlink()
            out.rmdir()
    except OSError:
        pass
