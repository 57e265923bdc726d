"""Refinement on the ink: a movement fitted to its image's ink (dmptools.evaluation.refine)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from dmptools.digits import DigitSettings, generate_digits
from dmptools.digits.amnist import import_amnist
from dmptools.evaluation.evaluate import (EvaluationError, digit_frame, dtw_errors, evaluate, predicted_paths,
                                          refined_params, rollout_samples)
from dmptools.evaluation import refine as refine_module
from dmptools.evaluation.refine import RefineSettings, _ink, chamfer, ink_distance, refine
from dmptools.evaluation.report import evaluate_run
from dmptools.training.pretrained import load_pretrained

SOURCE = Path(__file__).resolve().parents[2] / "shared" / "data" / "amnist"
needs_amnist = pytest.mark.skipif(not (SOURCE / "images.npz").is_file(), reason="a-MNIST not available")


@pytest.fixture(scope="module")
def digits():
    return generate_digits(DigitSettings(style="natural", one_way=True, n_per_digit=4, seed=11))


def _scale(params: np.ndarray) -> np.ndarray:
    return np.maximum(params.std(0), 1e-3 * np.abs(params.mean(0))).clip(1e-6)


def _perturbed(params: np.ndarray, scale: np.ndarray, keep: list[int], seed: int) -> np.ndarray:
    noise = np.random.default_rng(seed).normal(0.0, 0.6, params.shape) * scale
    noise[:, keep] = 0.0
    return params + noise


def _chamfer(spec, params, images, samples, settings) -> np.ndarray:
    ink, weights = _ink(images, settings.ink_level)
    n = int(samples.max())
    y = torch.as_tensor(spec.rollout(params, n))[:, ::settings.every]
    mask = (torch.arange(0, n, settings.every)[None] < torch.as_tensor(samples)[:, None]).float()
    return chamfer(y, mask, ink, weights, settings.softness).numpy()


def test_the_chamfer_distance_and_its_gradient_are_those_of_the_plain_definition():
    """Against the definition written out over every pair, in float64: padded path points and
    padded ink pixels never count as nearest, and the gradient flows only to the nearest partners."""
    rng = np.random.default_rng(5)
    b, s, k, soft = 3, 17, 11, 0.5
    path = torch.as_tensor(rng.uniform(0, 40, (b, s, 2)), dtype=torch.float32)
    ink = torch.as_tensor(rng.uniform(0, 40, (b, k, 2)), dtype=torch.float32)
    mask = torch.ones(b, s)
    mask[1, 12:] = 0.0
    weights = torch.as_tensor(rng.uniform(0.5, 1.0, (b, k)), dtype=torch.float32)
    weights[2, 7:] = 0.0
    ink[2, 7:] = path[2, 0]  # padding placed on a path point: it must still not be anyone's nearest ink

    def plain(y):
        d = torch.sqrt(((ink.double()[:, :, None] - y[:, None]) ** 2).sum(-1) + soft ** 2)  # (B, K, S)
        far = torch.tensor(float("inf"), dtype=torch.float64)
        to_path = torch.where(mask[:, None] > 0, d, far).min(2).values
        to_ink = torch.where(weights[:, :, None] > 0, d, far).min(1).values
        w, m = weights.double(), mask.double()
        return (w * to_path).sum(1) / w.sum(1) + (m * to_ink).sum(1) / m.sum(1)

    y = path.clone().requires_grad_(True)
    got = chamfer(y, mask, ink, weights, soft)
    got.sum().backward()
    ref = path.double().requires_grad_(True)
    want = plain(ref)
    want.sum().backward()
    assert torch.allclose(got.double(), want, rtol=1e-5)
    assert torch.allclose(y.grad.double(), ref.grad, atol=1e-5)
    assert (y.grad[1, 12:] == 0).all()  # padded path points get no gradient


def test_refinement_brings_a_spoilt_dmp_back_onto_its_digits_ink(digits, monkeypatch):
    """Weights, goal and start spoilt by noise of 0.6 standard deviations: fitted to the image's ink
    alone, the movement comes back most of the way to the trajectory that drew the image."""
    spec, true = digits.dmp_spec, digits.dmp_params
    scale = _scale(true)
    bad = _perturbed(true, scale, [spec.tau_index], seed=3)
    n = rollout_samples(spec, bad)
    settings = RefineSettings()
    good = refine(spec, bad, digits.images, scale, n, settings)
    assert np.array_equal(good[:, spec.tau_index], bad[:, spec.tau_index])  # tau kept: the same samples
    targets = digits.trajectories
    before = dtw_errors([spec.rollout(p[None], int(k))[0] for p, k in zip(bad, n)], targets)
    after = dtw_errors([spec.rollout(p[None], int(k))[0] for p, k in zip(good, n)], targets)
    assert after.mean() < 0.6 * before.mean()
    assert (after < before).mean() >= 0.8
    c0, c1 = (_chamfer(spec, p, digits.images, n, settings) for p in (bad, good))
    assert (c1 < c0).all()  # what it minimises went down for every digit
    # ink_distance is that distance, in chunks of movements of other lengths (the NumPy rollout above)
    monkeypatch.setattr(refine_module, "CHUNK", 7)
    assert np.allclose(ink_distance(spec, good, digits.images, n, settings), c1, rtol=1e-5)
    monkeypatch.undo()
    again = refine(spec, bad, digits.images, scale, n, settings)
    assert np.array_equal(again, good)  # deterministic


def test_refinement_fits_a_normalized_aldmp_too(digits):
    spec, true = digits.aldmp_spec, digits.aldmp_params
    scale = _scale(true)
    bad = _perturbed(true, scale, [], seed=4)
    good = refine(spec, bad, digits.images, scale)
    s = np.linspace(0.0, 1.0, 200)
    before = dtw_errors(list(spec.rollout(bad, s)), digits.trajectories)
    after = dtw_errors(list(spec.rollout(good, s)), digits.trajectories)
    assert after.mean() < 0.7 * before.mean()


def test_an_image_without_ink_keeps_its_movement_and_bad_input_is_refused(digits):
    spec, p = digits.dmp_spec, digits.dmp_params[:3]
    scale, n = _scale(digits.dmp_params), rollout_samples(spec, p)
    images = digits.images[:3].copy()
    images[1] = 0.4  # paper, no pixel at the ink level
    out = refine(spec, p, images, scale, n, RefineSettings(iterations=5))
    assert np.array_equal(out[1], p[1]) and not np.array_equal(out[0], p[0])
    with pytest.raises(ValueError, match="samples"):
        refine(spec, p, images, scale)
    with pytest.raises(ValueError, match="one per parameter row"):
        refine(spec, p, images[:2], scale, n)
    with pytest.raises(ValueError, match="params must have shape"):
        refine(spec, p[:, :-1], images, scale, n)
    bad = images.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        refine(spec, p, bad, scale, n)
    with pytest.raises(ValueError, match="scale"):
        refine(spec, p, images, -scale, n)
    for kw, match in (({"iterations": 0}, "iterations"), ({"every": 1.5}, "every"), ({"lr": float("nan")}, "lr"),
                      ({"penalty": -1.0}, "penalty"), ({"lr": True}, "lr"), ({"ink_level": 1.0}, "ink_level"),
                      ({"softness": 0}, "softness")):
        with pytest.raises(ValueError, match=match):
            RefineSettings(**kw)


def test_evaluation_refuses_refinement_on_images_with_backgrounds(tmp_path):
    data = generate_digits(DigitSettings(n_per_digit=2, background=60, seed=2))
    run = load_pretrained()
    with pytest.raises(EvaluationError, match="backgrounds"):
        evaluate(run, data, "train", refined=RefineSettings())
    # the sizes of eval --sizes are backgrounds too: refused before any work, nothing written
    out = tmp_path / "eval"
    with pytest.raises(EvaluationError, match="--sizes without it"):
        evaluate_run(tmp_path / "run", tmp_path / "data.npz", sizes=(80,), out=out, refined=RefineSettings())
    assert not out.exists()


@needs_amnist
def test_refined_movements_of_the_shipped_model_are_closer_to_the_real_test_3s_and_5s(tmp_path):
    """The real 3s and 5s of the test split (the digits refinement was tuned on, with generated
    ones; the held-out digits are measured in docs/evaluation.md): closer to the people's own
    trajectories by a fifth at least, and for most digits."""
    data = import_amnist(SOURCE, copies=1)
    run = load_pretrained()
    test = data.indices("test")
    index = test[np.isin(data.labels[test], [3, 5])][:60]
    images, targets = digit_frame(data, index)
    params = run.predict(images)
    refined = refined_params(run, params, images)
    before = dtw_errors(predicted_paths(run, params), targets)
    after = dtw_errors(predicted_paths(run, refined), targets)
    assert after.mean() < 0.8 * before.mean()
    assert (after < before).mean() >= 0.7


def test_eval_predict_refine_writes_the_refined_movement(tmp_path, digits):
    import cv2

    from dmptools.evaluation.predict import predict_images

    image = tmp_path / "digit.png"
    cv2.imwrite(str(image), np.uint8(255 * (1 - digits.images[7])))  # dark ink on light paper
    plain = predict_images(None, [image], tmp_path / "plain", refine_on_ink=False)
    refined = predict_images(None, [image], tmp_path / "refined")  # the default for the shipped model
    docs = [json.loads(Path(r[0]["csv"]).with_suffix(".json").read_text()) for r in (plain, refined)]
    assert docs[0]["refined"] is None and docs[1]["refined"] == RefineSettings().to_dict()
    assert docs[0]["params"] != docs[1]["params"]
    tau = load_pretrained().spec.tau_index
    assert docs[0]["params"][tau] == docs[1]["params"][tau]
