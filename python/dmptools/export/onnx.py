"""A trained network as ONNX (``dmptools export RUN --onnx FILE``), for runtimes without PyTorch
or dmptools: images in, the primitive's real parameters out. A JSON file beside it
(``FILE`` with the suffix ``.json``) says what goes in, what comes out and how to roll the
parameters out into a movement (docs/math.md has the equations it names).

The graph is the whole :class:`~dmptools.nets.MotionNet`, the parameter head included (the
standardisation and the tau floor), exported with PyTorch's ``torch.export``-based exporter
(``pip install "dmptools[onnx]"``: onnx, onnxscript; onnxruntime to run it).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import warnings
from pathlib import Path

import torch

from dmptools.fileio import write_atomic, writable_file
from dmptools.primitives import DMP
from dmptools.training.run import Run

FORMAT = "dmptools-onnx"
VERSION = 1
OPSET = 18
MAX_SIDE = 4096  # the largest image side a variable-size graph is exported for


class ExportError(ValueError):
    """A network that cannot be exported, or an output that cannot be written."""


def sidecar(path: str | os.PathLike) -> Path:
    """The JSON description written beside an ONNX file."""
    return Path(path).with_suffix(".json")


def _rollout(run: Run) -> dict:
    """How to turn ``params`` into a movement, in the terms of docs/math.md."""
    spec = run.spec
    layout = {k: [s.start, s.stop] for k, s in spec.layout.items()}
    if isinstance(spec, DMP):
        how = ("DMP (docs/math.md, 'DMP (2.1)-(2.3) and its discretisation'): tau dz = alpha_z (beta_z (g - y) - z) + "
               "F(x), tau dy = z, tau dx = -alpha_x x, F_l(x) = sum_k w_lk x psi_k(x) / sum_j psi_j(x), "
               "psi_k(x) = exp(-h_k (x - c_k)^2); explicit Euler with step dt from y = y0, z = 0, x = 1 for "
               "round(tau / dt) + 1 samples (the whole movement, as dmptools scores it); w row-major (d, N).")
    else:
        how = ("normalized AL-DMP (docs/math.md, 'Normalized AL-DMP (2.17)-(2.19)' and 'Execution on a time "
               "schedule'): z' = alpha_z (beta_z (g - y) - z) + F(x), y' = z, x' = -alpha_x x over s in [0, 1] "
               "from y = y0, z = dy0, x = 1; executed on s(t) = 10 u^3 - 15 u^4 + 6 u^5, u = t / T.")
    return {"equations": how, "layout": layout, "spec": spec.to_dict(),
            "python": "dmptools.primitives._Spec.from_dict(spec).rollout(params, n) or .execute(params, T, dt)"}


def describe(run: Run) -> dict:
    """The JSON description of an exported run."""
    m = run.model
    size = "any height and width of at least 16 px" if m.variable_size else f"{m.image_size} x {m.image_size} px"
    return {"format": FORMAT, "version": VERSION, "opset": OPSET, "model": m.name, "head": run.config["model"]["head"],
            "image_size": m.image_size, "variable_size": m.variable_size, "frame": run.frame,
            "input": {"name": "images", "shape": ["batch", "height", "width"], "dtype": "float32",
                      "size": size, "convention": "grey levels in [0, 1], white ink on black paper (the training "
                      "data's convention; dmptools.evaluation.images.network_input converts a photo or scan)"},
            "output": {"name": "params", "shape": ["batch", run.spec.n_params], "dtype": "float32",
                       "meaning": "the primitive's real parameters (pixels of the input image, tau in s)"},
            "rollout": _rollout(run)}


@contextlib.contextmanager
def _quiet():
    """The exporter's notices about packages dmptools does not use (torchvision) are not the user's business."""
    log = logging.getLogger("torch.onnx")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        log.setLevel(level)


def to_onnx(run: Run) -> bytes:
    """The serialised ONNX model of ``run``'s network (float32, batch of any size)."""
    from torch.export import Dim

    m = run.model.float().eval()
    side = m.image_size
    example = torch.zeros(2, side, side)
    batch = Dim("batch", min=1, max=1 << 20)
    dims = {0: batch}
    if m.variable_size:
        dims.update({1: Dim("height", min=16, max=MAX_SIDE), 2: Dim("width", min=16, max=MAX_SIDE)})
    try:
        with _quiet():
            program = torch.onnx.export(m, (example,), dynamo=True, input_names=["images"], output_names=["params"],
                                        dynamic_shapes={"images": dims}, opset_version=OPSET, verbose=False)
    except ImportError as e:
        raise ExportError('ONNX export needs the packages onnx and onnxscript: pip install "dmptools[onnx]"') from e
    return program.model_proto.SerializeToString()


def export_onnx(run: Run, path: str | os.PathLike) -> dict:
    """Writes ``path`` (the ONNX model) and its JSON description beside it, both atomically;
    both paths are checked before the export. Returns the description."""
    path = writable_file(path, ExportError)
    if path.suffix.lower() == ".json":
        raise ExportError(f"{path}: the ONNX file needs a suffix other than .json (its description is the .json)")
    writable_file(sidecar(path), ExportError)
    data = to_onnx(run)
    doc = {**describe(run), "run": str(run.path), "onnx": path.name, "onnx_sha256": hashlib.sha256(data).hexdigest()}
    write_atomic(path, data)
    write_atomic(sidecar(path), json.dumps(doc, indent=2) + "\n")
    return doc
