"""The run directory's format, shared by the training loop that writes it and everything that
reads it (prediction, evaluation): config.json, metrics.csv and the checks on both."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from dmptools.fileio import parse_json, writable_dir, write_atomic

RUN_FORMAT = "dmptools-run"
RUN_VERSION = 1
METRICS = ("epoch", "phase", "train_loss", "val_loss", "val_error_px", "lr", "seconds")


class RunError(ValueError):
    """A run directory that cannot be written, resumed or read."""


def plain(value):
    """JSON round trip: tuples become lists, so stored and fresh values compare equal."""
    return json.loads(json.dumps(value))


def write_metrics(path: Path, rows: list[dict]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=METRICS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.9g}" if isinstance(v, float) else v) for k, v in r.items()})
    write_atomic(path, buf.getvalue())


def check_run_dir(out: Path, resume: bool) -> None:
    """Refuses an unusable --out before any work is done."""
    if str(out) in ("", "."):
        raise RunError("--out must name a run directory")
    if out.exists() and not out.is_dir():
        raise RunError(f"--out {out} exists and is not a directory")
    if resume:
        if not (out / "config.json").is_file():
            raise RunError(f"cannot resume {out}: it has no config.json")
    elif out.is_dir() and any((out / n).exists() for n in ("config.json", "last.pt", "best.pt")):
        raise RunError(f"{out} already holds a run: pass --resume to continue it, or choose another --out")
    writable_dir(out, RunError)


def read_run_config(run: Path) -> dict:
    """The run's config.json, checked for format and version."""
    path = run / "config.json"
    try:
        doc = parse_json(path.read_bytes(), str(path), RunError)
    except OSError as e:
        raise RunError(f"{path} is not readable JSON: {e}") from e
    if not isinstance(doc, dict) or doc.get("format") != RUN_FORMAT or doc.get("version") != RUN_VERSION:
        raise RunError(f"{path} is not a dmptools run of format version {RUN_VERSION}")
    for key in ("options", "dataset", "model"):
        if not isinstance(doc.get(key), dict):
            raise RunError(f"{path} lacks {key!r}")
    m = doc["model"]
    for key, ok, what in (("model", lambda v: isinstance(v, str), "a network name"),
                          ("head", lambda v: v in ("dmp", "aldmp"), "'dmp' or 'aldmp'"),
                          ("image_size", lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 16,
                           "a whole number of pixels >= 16"),
                          ("spec", lambda v: isinstance(v, dict), "a primitive spec (a JSON object)")):
        if key not in m:
            raise RunError(f"{path}: model lacks {key!r}")
        if not ok(m[key]):
            raise RunError(f"{path}: model.{key} must be {what}, got {str(m[key])[:80]!r}")
    return doc
