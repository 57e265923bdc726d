"""``dmptools eval predict``: image files in, executable movements out.

For each image: the predicted trajectory as CSV (``t, x, y, vx, vy, ax, ay``: seconds, and pixels
of the network input, x = column, y = row, per second and per second squared; for a network trained on
backgrounds in the digit frame, pixels of a digit image, as the JSON's ``frame`` says; with a
sheet, metres in the sheet frame of dmptools.export.sheet, at the robot's rate and inside its
limits), the primitive as JSON (``spec`` loads with ``DMP.from_dict`` / ``ALDMP.from_dict``,
``params`` in its layout), an overlay PNG and, when asked, a ROS 2 bag (MCAP).
"""

from __future__ import annotations

import io
import json
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from dmptools.evaluation import figures
from dmptools.evaluation.evaluate import (MAX_ROLLOUT_S, EvaluationError, check_plausible, refined_params,
                                          rollout_samples)
from dmptools.evaluation.images import find_sheet, network_input, read_grey
from dmptools.evaluation.refine import RefineSettings
from dmptools.export.sheet import Limits, Sheet, check_options, robot_trajectory
from dmptools.fileio import atomic_file
from dmptools.primitives import DMP
from dmptools.training.pretrained import load_pretrained
from dmptools.training.run import load_run

PRIMITIVE_FORMAT = "dmptools-primitive"


def trajectory(spec, params: np.ndarray, duration: float, dt: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """t (n,), y (n, d): a DMP over its own tau (the movement ``dmptools eval`` scores); a
    normalized AL-DMP over ``duration`` seconds with the quintic schedule of 2.1.5."""
    if isinstance(spec, DMP):
        n = int(rollout_samples(spec, params))
        return np.arange(n) * spec.dt, spec.rollout(params, n)
    t, y, _, _ = spec.execute(params, duration, dt)
    return t, y


def _settings(run) -> dict:
    return run.config.get("dataset", {}).get("manifest", {}).get("settings", {})


def sheet_size(run) -> int:
    """The side a found sheet is warped to: the digit size the network was trained on (for a
    network trained on digits pasted onto backgrounds, the digits' size, not the background's)."""
    if not run.model.variable_size:
        return run.model.image_size
    return int(_settings(run).get("image_size", run.model.image_size))


OUTPUTS = (".csv", ".json", ".png", ".mcap")


def _is_prediction(path: Path) -> bool:
    """Whether ``path`` is a primitive JSON that ``eval predict`` wrote."""
    try:
        with open(path, "rb") as f:
            head = f.read(4096)
        return f'"format": "{PRIMITIVE_FORMAT}"'.encode() in head
    except OSError:
        return False


def _check_outputs(out: Path, images: Sequence, stems: list[str]) -> None:
    """Refuses, before any work, outputs that would replace an input image or a file that is not
    an earlier prediction of the same name (a run's config.json, a photo in ``--out``): files of
    ``<stem>`` are replaced only where ``<stem>.json`` is a prediction of ``eval predict``."""
    inputs = {Path(p).resolve() for p in images}
    for stem in stems:
        paths = [out / f"{stem}{ext}" for ext in OUTPUTS]
        for p in paths:
            if p.resolve() in inputs:
                raise EvaluationError(f"the output {p} is an input image: choose another --out")
            if p.is_symlink():
                raise EvaluationError(f"{p} is a symbolic link: remove it or choose another --out (a prediction "
                                      "is written as a regular file)")
        existing = [p for p in paths if p.exists()]
        if existing and not _is_prediction(out / f"{stem}.json"):
            raise EvaluationError(f"{existing[0]} exists and is not an output of eval predict: choose another --out "
                                  "or remove it")


def predict_images(run_dir: str | os.PathLike | None, images: Sequence[str | os.PathLike], out: str | os.PathLike,
                   sheet: bool = False, duration: float = 3.0, paper: Sheet | None = None, rate: float | None = None,
                   limits: Limits = Limits(), mcap: bool = False, refine_on_ink: bool | None = None,
                   refined: RefineSettings = RefineSettings()) -> list[dict]:
    """Predicts a movement for every image file; writes ``<stem>.csv``, ``<stem>.json``,
    ``<stem>.png`` (and ``<stem>.mcap``) into ``out``. ``run_dir`` None: the shipped model.
    ``paper``, ``rate`` and ``limits``: the movement on a sheet, at a rate (Hz, default the
    primitive's own), slowed to the limits (dmptools.export.sheet). ``refine_on_ink``: each
    movement fitted to its image's ink with ``refined`` (dmptools.evaluation.refine); None: where
    the network writes in its input's pixels (not one trained on backgrounds, which writes in the
    digit's own frame). Every image is read and checked, and every movement made, before anything
    is written."""
    if not images:
        raise EvaluationError("no image files given")
    if not (np.isfinite(duration) and 0 < duration <= MAX_ROLLOUT_S):
        raise EvaluationError(f"--duration must be positive and at most {MAX_ROLLOUT_S:g} s, got {duration}")
    check_options(paper, rate, limits)
    if mcap:
        if paper is None:
            raise EvaluationError("a ROS 2 bag (--mcap) holds metres: give the sheet (--paper) too")
        from dmptools.export.rosbag import write_bag  # fails now, before any work, where mcap is not installed
    run = load_pretrained() if run_dir is None else load_run(run_dir)
    if refine_on_ink is None:
        refine_on_ink = run.frame != "digit"
    elif refine_on_ink and run.frame == "digit":
        raise EvaluationError("this network was trained on digits pasted onto backgrounds and writes in the digit's "
                              "own frame: its movements cannot be refined on the input's ink")
    size = run.model.image_size
    inputs = []
    for path in images:
        grey = read_grey(path)
        inputs.append(find_sheet(grey, sheet_size(run))[0] if sheet else
                      network_input(grey, size, run.model.variable_size))
    stems = [Path(p).stem for p in images]
    if len(set(stems)) != len(stems):
        raise EvaluationError("two images have the same name: their outputs would overwrite each other")
    out = Path(out)
    _check_outputs(out, images, stems)
    digit = run.frame == "digit"
    side = int(_settings(run).get("image_size", run.model.image_size)) if digit else sheet_size(run)
    params = [run.predict(x[None])[0] for x in inputs]
    movements = [trajectory(run.spec, p, duration) for p in params]
    check_plausible(run, [y for _, y in movements], max(side, *(max(x.shape) for x in inputs)))
    if refine_on_ink:  # of movements that are plausible: a broken network is named as such first
        params = [refined_params(run, p[None], x[None], refined)[0] for p, x in zip(params, inputs)]
        movements = [trajectory(run.spec, p, duration) for p in params]
    pages = [(side, side) if digit else (x.shape[1], x.shape[0]) for x in inputs]
    robot = [robot_trajectory(t, y, page, paper, rate, limits) for (t, y), page in zip(movements, pages)]
    out.mkdir(parents=True, exist_ok=True)
    results = []
    for path, stem, x, p, (_, y), page, r in zip(images, stems, inputs, params, movements, pages, robot):
        frame = (f"pixels of a {side} x {side} digit image (the digit's own frame, wherever it is in the input)"
                 if digit else f"pixels of the {page[0]} x {page[1]} network input")
        buf = io.StringIO()
        np.savetxt(buf, r.columns(), delimiter=",", header="t,x,y,vx,vy,ax,ay", comments="", fmt="%.9g")
        doc = {"format": PRIMITIVE_FORMAT, "version": 2, "image": str(path),
               "run": "pretrained" if run_dir is None else str(run_dir),
               "frame": r.frame if paper else f"{frame}, x = column, y = row (down)",
               "sheet": sheet, "refined": refined.to_dict() if refine_on_ink else None,
               "spec": run.spec.to_dict(), "params": p.tolist(),
               "duration_s": float(r.t[-1]), "robot": {**r.summary(), "page_px": list(page), "limits": {
                   "max_speed_m_per_s": limits.max_speed, "max_accel_m_per_s2": limits.max_accel,
                   "on_limit": "slow" if limits.slow else "error"},
                   **({"paper_m": [paper.width, paper.height]} if paper else {})}}
        for name, content in ((f"{stem}.csv", buf.getvalue().encode()),
                              (f"{stem}.json", (json.dumps(doc, indent=2) + "\n").encode())):
            with atomic_file(out / name) as f:
                f.write(content)
        if mcap:
            write_bag(out / f"{stem}.mcap", r)
        canvas = np.zeros((side, side), np.float32) if digit else x  # a digit-frame movement on a blank digit page
        figures.write_png(figures.overlay_tile(canvas, None, y, tile=max(160, 4 * max(canvas.shape))),
                          out / f"{stem}.png")
        results.append({"image": str(path), "csv": str(out / f"{stem}.csv"), "n_points": len(r.t),
                        "duration_s": float(r.t[-1]), "time_scale": r.time_scale, "unit": r.unit,
                        "peak_speed": r.peak_speed, "peak_accel": r.peak_accel})
    return results
