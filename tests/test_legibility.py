"""The legibility judge and the class-template baseline of the real-handwriting benchmark."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dmptools.digits import DigitSettings, generate_digits
from dmptools.digits.amnist import import_amnist
from dmptools.evaluation import legibility
from dmptools.evaluation.baseline import ClassTemplates, class_templates, ink_box, template_paths, unit_square
from dmptools.evaluation.evaluate import dtw_errors

SOURCE = Path(__file__).resolve().parents[2] / "shared" / "data" / "amnist"
needs_amnist = pytest.mark.skipif(not (SOURCE / "images.npz").is_file(), reason="a-MNIST not available")


@pytest.fixture(scope="module")
def judge(tmp_path_factory):
    """The judge with its real settings (about a minute), through the cache as evaluations use it."""
    cache = tmp_path_factory.mktemp("judge") / "judge.pt"
    model = legibility.legibility_judge(cache)
    assert cache.is_file()
    return model, cache


def test_the_judge_reads_generated_digits_it_never_saw(judge):
    model, _ = judge
    for style in ("natural", "s-mnist"):
        data = generate_digits(DigitSettings(style=style, n_per_digit=30, seed=4242))
        # the natural family holds deformed digits that people would misread too (docs/datasets.md)
        floor = 0.9 if style == "natural" else 0.95
        assert (legibility.read_as(model, data.trajectories) == data.labels).mean() > floor, style


@needs_amnist
def test_the_judge_reads_nine_in_ten_of_the_peoples_own_held_out_trajectories(judge):
    """The human ceiling (issue 19's criterion: at least 90 %; 92.9-93.4 % measured over three judge
    seeds, docs/evaluation.md). The judge was trained on generated digits only: a-MNIST is only read here."""
    model, _ = judge
    data = import_amnist(SOURCE, copies=1)
    held_out = np.flatnonzero(~np.isin(data.labels, (3, 5)))
    read = legibility.read_as(model, [data.trajectories[j] for j in held_out])
    assert (read == data.labels[held_out]).mean() >= 0.90


def test_the_cached_judge_is_the_same_and_a_changed_setting_retrains_it(judge, monkeypatch, tmp_path):
    import shutil

    model, shared = judge
    cache = Path(shutil.copy(shared, tmp_path / "judge.pt"))  # the module's cache stays as it is
    again = legibility.legibility_judge(cache)
    for a, b in zip(model.state_dict().values(), again.state_dict().values()):
        assert np.array_equal(a.numpy(), b.numpy())
    calls = []
    monkeypatch.setattr(legibility, "train_judge", lambda: calls.append(1) or model)
    monkeypatch.setitem(legibility.JUDGE, "epochs", 1)
    legibility.legibility_judge(cache)
    assert calls == [1]  # the cache's settings no longer match
    cache.write_bytes(b"not a checkpoint")
    legibility.legibility_judge(cache)  # a damaged cache is rebuilt
    assert calls == [1, 1]


def test_a_scan_takes_out_position_and_size():
    """The judge reads shape only: a path moved and scaled renders the same scan."""
    data = generate_digits(DigitSettings(style="natural", digits=(2,), n_per_digit=2, seed=3))
    p = data.trajectories[0]
    a, b = legibility.scan_image(p), legibility.scan_image(3.0 * p + [100.0, -40.0])
    assert a.shape == (28, 28) and a.max() > 0.9
    assert np.abs(a - b).max() < 1e-3
    assert np.abs(a - legibility.scan_image(data.trajectories[1])).max() > 0.3  # another 2 is another scan
    with pytest.raises(ValueError, match="finite"):
        legibility.scan_image(np.full((5, 2), np.nan))


def test_the_class_template_knows_the_class_and_the_ink_box_but_not_the_shape():
    templates = class_templates(40)
    assert templates.paths.shape == (10, 200, 2) and 0.3 < templates.margin < 3.0
    assert templates.paths.min() >= 0 and templates.paths.max() <= 1  # means of paths in the unit square
    data = generate_digits(DigitSettings(style="natural", n_per_digit=8, seed=99))
    right = dtw_errors(template_paths(templates, data.images, data.labels), data.trajectories, threads=1)
    wrong = dtw_errors(template_paths(templates, data.images, (data.labels + 5) % 10), data.trajectories, threads=1)
    assert np.median(right) < 0.6 * np.median(wrong)
    # placed on the ink: within the image's ink box
    box = ink_box(data.images[0])
    path = template_paths(templates, data.images[:1], data.labels[:1])[0]
    assert np.all(path.min(0) >= box[:2] - 1e-9) and np.all(path.max(0) <= box[2:] + 1e-9)


def test_ink_box_and_unit_square_edge_cases():
    blank = np.zeros((30, 40), np.float32)
    assert ink_box(blank).tolist() == [0.0, 0.0, 39.0, 29.0]
    img = blank.copy()
    img[5:9, 10:21] = 1.0
    assert ink_box(img).tolist() == [10.0, 5.0, 20.0, 8.0]
    flat = unit_square(np.array([[1.0, 2.0], [3.0, 2.0]]))
    assert flat.tolist() == [[0.0, 0.5], [1.0, 0.5]]
    with pytest.raises(ValueError, match="digits 0..9"):
        template_paths(ClassTemplates(np.zeros((10, 200, 2)), 1.0, 40), img[None], np.array([12]))


def test_a_saved_judge_loads_without_pickle(judge):
    import torch

    _, cache = judge
    saved = torch.load(cache, map_location="cpu", weights_only=True)
    assert saved["meta"] == legibility.judge_settings()


@needs_amnist
def test_the_shipped_model_writes_photographed_real_digits_on_a_sheet_the_judge_reads(judge, tmp_path):
    """Issues 19 and 24: held-out real digits photographed as a phone would (dark ink on grey paper
    lit unevenly, blur, noise, any size from 64 to 640 px) and given to ``dmptools eval predict
    --paper 0.1x0.1 --rate 500`` with no run (the model shipped in the package, its movements refined
    on the ink as by default) come back in
    metres on the sheet at 500 Hz, as movements the judge reads as the digit, as often as from the
    clean images (scripts/photographed_digits.py measures all 4,160)."""
    import json

    import cv2
    from typer.testing import CliRunner

    from dmptools.cli import app
    from dmptools.evaluation.images import photograph
    from dmptools.evaluation.evaluate import refined_params
    from dmptools.evaluation.predict import trajectory
    from dmptools.training.pretrained import load_pretrained

    model, _ = judge
    run = load_pretrained()
    real = import_amnist(SOURCE, copies=1)
    rng = np.random.default_rng(7)
    held = np.flatnonzero(~np.isin(real.labels, (3, 5)))
    idx = np.sort(np.concatenate([rng.choice(held[real.labels[held] == d], 20, replace=False)
                                  for d in np.unique(real.labels[held])]))
    files = []
    for j in idx:
        h, w = (int(rng.integers(64, 641)),) * 2
        files.append(tmp_path / f"digit_{j}.{'jpg' if j % 2 else 'png'}")
        assert cv2.imwrite(str(files[-1]), photograph(real.images[j], (h, w), rng))
    res = CliRunner().invoke(app, ["eval", "predict", *map(str, files), "--out", str(tmp_path / "out"),
                                   "--paper", "0.1x0.1", "--rate", "500"])
    assert res.exit_code == 0, res.output
    photo = []
    for f in files:
        rows = np.loadtxt(tmp_path / "out" / f"{f.stem}.csv", delimiter=",", skiprows=1)
        robot = json.loads((tmp_path / "out" / f"{f.stem}.json").read_text())["robot"]
        assert robot["unit"] == "m" and np.allclose(np.diff(rows[:, 0]), 0.002)
        assert (rows[:, 1:3] >= -0.01).all() and (rows[:, 1:3] <= 0.11).all()  # on the sheet, give or take a pen
        s = robot["metres_per_px"]
        photo.append(np.column_stack([rows[:, 1] / s, (0.1 - rows[:, 2]) / s]))  # back to page pixels
    # what eval predict writes from the clean image: the network's movement refined on its ink
    params = run.predict(real.images[idx])
    params = refined_params(run, params, real.images[idx])
    clean = [trajectory(run.spec, p, 3.0)[1] for p in params]
    labels = real.labels[idx]
    read_photo = (legibility.read_as(model, photo) == labels).mean()
    read_clean = (legibility.read_as(model, clean) == labels).mean()
    assert read_photo >= 0.75 and read_photo >= read_clean - 0.08, (read_photo, read_clean)
    assert np.median(dtw_errors(photo, clean, threads=1)) < 0.3  # the photo gives the clean image's movement
