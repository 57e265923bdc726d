"""Checkpoints: only tensors and plain data, written atomically, validated on load.

A checkpoint is a dict, saved with ``torch.save`` and read with ``torch.load(weights_only=True)``
(no pickled objects can run code):

==============  ===========================================================================
key             value
==============  ===========================================================================
format          "dmptools-checkpoint"
version         1
model, head     network name and head ("dmp" / "aldmp")
image_size      training input size, px
spec            the primitive spec as a dict (``DMP.to_dict()``)
state_dict      the network's weights and head buffers (standardisation, tau floor)
epoch           epochs completed
optimizer       Adam's state (last.pt only)
state           loop state: phase, best validation loss and epoch, epochs since the best
metrics         the rows of metrics.csv so far (last.pt only)
==============  ===========================================================================
"""

from __future__ import annotations

import os
import pickle
import zipfile
from pathlib import Path

import torch

from dmptools.fileio import atomic_file

FORMAT = "dmptools-checkpoint"
VERSION = 1


class CheckpointError(ValueError):
    """A checkpoint that is missing, unreadable, foreign, of another version or of another model."""


def save_checkpoint(path: str | os.PathLike, content: dict) -> Path:
    """Writes ``content`` (plus format and version) atomically."""
    path = Path(path)
    with atomic_file(path) as f:
        torch.save({"format": FORMAT, "version": VERSION, **content}, f)
    return path


def load_tensors(path: Path, what: str, error: type[Exception]):
    """What a file written by torch.save holds, read without unpickling anything but tensors and
    plain data (weights_only); ``error`` naming the file for anything else."""
    if not zipfile.is_zipfile(path):  # torch.save writes a zip archive
        raise error(f"{path} is not a readable {what} (not a torch archive: corrupted, truncated or another kind "
                    "of file)")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as e:
        raise error(f"{path} holds objects other than tensors and plain data: refused, nothing of it was "
                    "unpickled") from e
    except (RuntimeError, EOFError, OSError, zipfile.BadZipFile, ValueError, KeyError, AttributeError) as e:
        raise error(f"{path} is not a readable {what} (corrupted or truncated?): "
                    f"{str(e).splitlines()[0] if str(e) else type(e).__name__}") from e


def load_checkpoint(path: str | os.PathLike, expect: dict | None = None) -> dict:
    """Reads and validates a checkpoint; ``expect`` maps keys (model, head, image_size, spec) to
    the values they must have. Raises CheckpointError naming the file and the problem."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path}")
    ckpt = load_tensors(path, "checkpoint", CheckpointError)
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a dmptools checkpoint")
    if ckpt.get("version") != VERSION:
        raise CheckpointError(f"{path} is checkpoint format version {ckpt.get('version')!r}; "
                              f"this dmptools reads version {VERSION}")
    for key in ("model", "head", "image_size", "spec", "state_dict", "epoch"):
        if key not in ckpt:
            raise CheckpointError(f"{path} lacks {key!r}")
    for key, value in (expect or {}).items():
        if ckpt.get(key) != value:
            raise CheckpointError(f"{path} is for {key} = {_short(ckpt.get(key))}, expected {_short(value)}")
    return ckpt


def load_weights(model: torch.nn.Module, ckpt: dict, path: str | os.PathLike, name: str | None = None
                 ) -> torch.nn.Module:
    """``ckpt["state_dict"]`` into ``model`` after checking it holds exactly the model's tensors,
    of the model's shapes, all finite: CheckpointError naming the file and what differs instead of
    a load_state_dict traceback (or a network that answers NaN)."""
    own, saved = model.state_dict(), ckpt["state_dict"]
    if not isinstance(saved, dict) or not all(isinstance(v, torch.Tensor) for v in saved.values()):
        raise CheckpointError(f"{path}: state_dict is not a mapping of names to tensors")
    missing, extra = sorted(set(own) - set(saved)), sorted(set(saved) - set(own))
    shapes = [f"{k} {tuple(saved[k].shape)} (the model's is {tuple(v.shape)})" for k, v in own.items()
              if k in saved and saved[k].shape != v.shape]
    if missing or extra or shapes:
        parts = [f"{len(missing)} tensors missing ({', '.join(missing[:3])}{', ...' if len(missing) > 3 else ''})"
                 if missing else "", f"{len(extra)} unknown ({', '.join(extra[:3])}{', ...' if len(extra) > 3 else ''})"
                 if extra else "", f"shapes differ: {'; '.join(shapes[:2])}{'; ...' if len(shapes) > 2 else ''}"
                 if shapes else ""]
        raise CheckpointError(f"{path} holds the weights of another network than "
                              f"{name or type(model).__name__}: "
                              + ", ".join(p for p in parts if p))
    bad = [k for k, v in saved.items() if v.is_floating_point() and not bool(torch.isfinite(v).all())]
    if bad:
        raise CheckpointError(f"{path} holds NaN or inf weights ({', '.join(bad[:3])}{', ...' if len(bad) > 3 else ''})"
                              ": a diverged training? it answers nothing usable")
    model.load_state_dict(saved)
    return model


def _short(value) -> str:
    text = repr(value)
    return text if len(text) < 120 else text[:117] + "..."
