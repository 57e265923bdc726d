"""The writing model shipped inside the package, so that ``dmptools eval predict IMAGE`` answers
without any training: CIMEDNet trained with the trajectory loss on the natural-handwriting family
(the project's recipe for real handwriting, docs/model-card.md).

It is a run directory like any other (``config.json`` and ``best.pt``), made by ``dmptools
reproduce --scale reduced --only pretrained-model`` (its ``package-model`` step calls
:func:`package_run`), and read with :func:`load_pretrained`.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from dmptools.fileio import file_sha256, write_atomic
from dmptools.training.rundir import RunError
from dmptools.training.run import Run, load_run

PRETRAINED = "natural-cimednet"
MODELS = Path(__file__).resolve().parent.parent / "models"
FILES = ("config.json", "best.pt")
MAX_BYTES = 3_000_000  # what a model in the package may weigh (issue 24)


def pretrained_path(name: str = PRETRAINED) -> Path:
    """The run directory of the shipped model ``name``."""
    path = MODELS / name
    if not (path / "config.json").is_file():
        shipped = sorted(p.name for p in MODELS.iterdir() if p.is_dir()) if MODELS.is_dir() else []
        raise RunError(f"no pretrained model {name!r} in this installation (it has: {', '.join(shipped) or 'none'})")
    return path


def load_pretrained(name: str = PRETRAINED) -> Run:
    """The shipped model, ready to ``.predict(images)``: ``load_run(pretrained_path(name))``."""
    return load_run(pretrained_path(name))


def _relative(path: str) -> str:
    """A dataset path of a reproduction step as "step/file": the package holds no machine's paths."""
    p = Path(path)
    return f"{p.parent.name}/{p.name}"


def package_run(run: str | os.PathLike, out: str | os.PathLike) -> dict[str, str]:
    """Copies a finished run's best weights and its config (dataset paths made relative) into
    ``out``: the files a shipped model consists of. Returns {file: sha256}."""
    run, out = Path(run), Path(out)
    config = load_run(run).config  # refuses a run whose config or weights do not load
    config["options"]["data"] = _relative(config["options"]["data"])
    config["dataset"]["path"] = _relative(config["dataset"]["path"])
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / "config.json", json.dumps(config, indent=2) + "\n")
    write_atomic(out / "best.pt", (run / "best.pt").read_bytes())
    size = sum((out / f).stat().st_size for f in FILES)
    if size > MAX_BYTES:
        raise RunError(f"the model weighs {size:,} bytes, more than the {MAX_BYTES:,} a shipped model may")
    return {f: file_sha256(out / f) for f in FILES}
