"""The writing model shipped inside the package: it loads without training, weighs at most 3 MB,
is the model its card measures, and exports to ONNX (docs/model-card.md)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from dmptools.cli import app
from dmptools.evaluation.report import evaluate_run
from dmptools.training import RunError
from dmptools.training.pretrained import FILES, MAX_BYTES, PRETRAINED, load_pretrained, pretrained_path

SOURCE = Path(__file__).resolve().parents[2] / "shared" / "data" / "amnist"
needs_amnist = pytest.mark.skipif(not (SOURCE / "images.npz").is_file(), reason="a-MNIST not available")
CARD_HELD_OUT_PX = 1.316  # docs/model-card.md: the held-out real digits, from the pretrained-model experiment


def test_the_shipped_model_loads_and_weighs_at_most_3_mb():
    run = load_pretrained()
    assert run.model.name == "cimednet" and run.frame == "image" and run.config["options"]["loss"] == "trajectory"
    assert sum((pretrained_path() / f).stat().st_size for f in FILES) <= MAX_BYTES
    assert not any(str(v).startswith("/") for v in (run.config["options"]["data"], run.config["dataset"]["path"]))
    with pytest.raises(RunError, match=f"no pretrained model 'nope'.*{PRETRAINED}"):
        load_pretrained("nope")


@needs_amnist
def test_the_shipped_model_is_the_one_its_card_measures(tmp_path):
    """The held-out real a-MNIST digits, scored as the benchmark scores them: the card's number."""
    from dmptools.experiments import steps
    from dmptools.experiments.realwriting import amnist_test_step

    step = amnist_test_step({"amnist": SOURCE})
    steps.amnist(step.config, tmp_path)  # the benchmark's dataset, as reproduce makes it
    s = evaluate_run(pretrained_path(), tmp_path / "data.npz", "test", legible=False, threads=1, out=tmp_path / "eval")
    held = s["real_handwriting"]["groups"]["held-out"]
    assert held["n"] == 4160 and held["network"]["mean"] == pytest.approx(CARD_HELD_OUT_PX, abs=0.002)
    assert held["baseline_over_network"] > 1.2  # it reads the image: better than the class template


def test_the_shipped_model_exports_to_onnx(tmp_path):
    ort = pytest.importorskip("onnxruntime")
    out = tmp_path / "writer.onnx"
    res = CliRunner().invoke(app, ["export", "--onnx", str(out)])
    assert res.exit_code == 0, res.output
    doc = json.loads(out.with_suffix(".json").read_text())
    assert doc["model"] == "cimednet" and doc["input"]["size"] == "40 x 40 px" and doc["output"]["shape"] == [
        "batch", 55]
    x = np.random.default_rng(1).random((4, 40, 40), dtype=np.float32)
    got = ort.InferenceSession(out.read_bytes()).run(["params"], {"images": x})[0]
    with torch.no_grad():
        want = load_pretrained().model(torch.from_numpy(x)).numpy()
    assert np.abs(got - want).max() <= 1e-5 * np.abs(want).max()  # float32: the weights reach 1e4-1e5
    spec = load_pretrained().spec
    paths = [spec.rollout(p.astype(np.float64), 320) for p in (got, want)]
    assert np.abs(paths[0] - paths[1]).max() < 1e-3  # px: the same movements
