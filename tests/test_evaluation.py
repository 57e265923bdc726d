"""`dmptools eval`: reports, statistics against scipy.stats, legibility, sizes, predictions from files."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy import stats
from typer.testing import CliRunner

from dmptools import ALDMP, DMP
from dmptools.cli import app
from dmptools.digits import DigitSettings, generate_digits, load_dataset
from dmptools.digits.backgrounds import background_bank
from dmptools.evaluation import (EvaluationError, anova_tukey, compare_runs, dtw_distance, evaluate, evaluate_run,
                                 resample_arc_length, summarize, t_test)
from dmptools.evaluation import legibility
from dmptools.evaluation.evaluate import predicted_paths, rollout_samples
from dmptools.evaluation.images import ImageError, find_sheet, ink_on_dark, network_input, read_grey
from dmptools.evaluation.predict import predict_images
from dmptools.training import TrainConfig, load_run, train


@pytest.fixture(scope="module")
def small_classifier():
    """A quicker legibility judge for the tests (the real one is tested in test_legibility.py)."""
    saved = dict(legibility.JUDGE)
    legibility.JUDGE.update(n_per_digit=60, epochs=6)
    yield
    legibility.JUDGE.clear()
    legibility.JUDGE.update(saved)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two cimednet runs and a vimednet run on 12 digits per class (and the dataset)."""
    root = tmp_path_factory.mktemp("eval")
    data = root / "digits.npz"
    generate_digits(DigitSettings(n_per_digit=20, seed=9)).save(data)
    out = {}
    for name, cfg in {"a": dict(model="cimednet", epochs=2), "b": dict(model="cimednet", epochs=3),
                      "v": dict(model="vimednet", epochs=1)}.items():
        train(TrainConfig(data=str(data), threads=1, **cfg), root / name)
        out[name] = root / name
    return data, out


def test_evaluate_run_writes_the_report(runs, small_classifier):
    data_path, r = runs
    summary = evaluate_run(r["a"], data_path, "test", threads=1)
    out = r["a"] / "eval" / "digits"
    with open(out / "errors.csv") as f:
        rows = list(csv.DictReader(f))
    data = load_dataset(data_path)
    test = data.indices("test")
    assert [int(x["index"]) for x in rows] == test.tolist()
    errors = np.array([float(x["dtw_error_px"]) for x in rows])
    assert np.all(errors > 0) and np.array_equal([int(x["label"]) for x in rows], data.labels[test])
    s = json.loads((out / "summary.json").read_text())
    assert s["errors"]["overall"]["mean"] == pytest.approx(errors.mean(), abs=1e-6)
    assert s["errors"]["overall"]["std"] == pytest.approx(errors.std(ddof=1), abs=1e-6)
    assert set(s["errors"]["by_label"]) == {str(k) for k in range(10)}
    assert 0.0 <= s["legibility"]["predicted"] <= 1.0 and s["legibility"]["test"] > 0.7
    report = (out / "report.md").read_text()
    assert f"{errors.mean():.3f} ± {errors.std(ddof=1):.3f}" in report and "overlay.png" in report
    img = cv2.imread(str(out / "overlay.png"))
    per_digit = min(4, int(np.bincount(data.labels[test]).max()))
    assert img.shape == (10 * 160, per_digit * 160, 3)
    # the DTW error of a sample is that of its prediction against its trajectory, recomputed here
    run = load_run(r["a"])
    j = int(test[0])
    params = run.predict(data.images[j : j + 1])
    y = run.spec.rollout(params, int(rollout_samples(run.spec, params)[0]))[0]  # its whole movement
    direct = dtw_distance(resample_arc_length(y), resample_arc_length(data.trajectories[j]))
    assert errors[0] == pytest.approx(direct, rel=1e-5)
    assert summary["out"] == str(out)


def test_sizes_for_variable_input_networks(runs, small_classifier):
    data_path, r = runs
    s = evaluate_run(r["v"], data_path, "test", sizes=(60, 120), legible=False, threads=1)
    assert set(s["sizes"]) == {"60", "120"}
    with open(r["v"] / "eval" / "digits" / "sizes.csv") as f:
        rows = list(csv.DictReader(f))
    n = len(load_dataset(data_path).indices("test"))
    assert len(rows) == 2 * n and {int(x["size"]) for x in rows} == {60, 120}
    assert cv2.imread(str(r["v"] / "eval" / "digits" / "sizes.png")).shape[0] == 2 * 160
    with pytest.raises(EvaluationError, match="fixed input size"):
        evaluate(load_run(r["a"]), load_dataset(data_path), size=80)


def test_composited_targets_follow_the_digits(runs):
    data_path, r = runs
    ev = evaluate(load_run(r["v"]), load_dataset(data_path), size=100)
    assert ev.images.shape[1:] == (100, 100)
    for img, t in zip(ev.images[:5], ev.targets[:5]):
        x, y = np.round(t).astype(int).T
        assert img[y, x].mean() > 0.5  # the pen path lies on the pasted digit's ink


def test_background_runs_write_in_the_digit_frame(tmp_path):
    """Trained on digits pasted onto backgrounds (target_frame "digit", the default), a network's
    movements and the test targets are in the digit image's own pixels at every size; overlays
    draw them where the digit was pasted. Runs recorded before the option are in the image frame."""
    data = tmp_path / "bg.npz"
    generate_digits(DigitSettings(digits=(0, 8), n_per_digit=10, background=56, seed=4)).save(data)
    train(TrainConfig(data=str(data), model="cimednet-plus", epochs=1, threads=1), tmp_path / "run")
    run = load_run(tmp_path / "run")
    assert run.frame == "digit"
    dataset = load_dataset(data)
    ev = evaluate(run, dataset, size=100)
    assert ev.frame == "digit" and ev.images.shape[1:] == (100, 100)
    for i, j in enumerate(ev.index[:4]):
        assert np.allclose(ev.targets[i], dataset.trajectories[j] - dataset.digit_offsets[j])
        x, y = np.round(ev.drawn(i)[0]).astype(int).T
        assert ev.images[i][y, x].mean() > 0.5  # drawn on the pasted digit's ink
    config = json.loads((tmp_path / "run" / "config.json").read_text())
    del config["options"]["target_frame"], config["samples"]["frame"]
    (tmp_path / "run" / "config.json").write_text(json.dumps(config))
    old = evaluate(load_run(tmp_path / "run"), dataset, size=100)  # the same composites, image frame
    assert old.frame == "image"
    for i in range(4):
        assert np.allclose(old.targets[i], ev.targets[i] + ev.offsets[i])
        assert np.allclose(old.targets[i] - old.offsets[i], ev.targets[i])


def test_statistics_agree_with_scipy():
    rng = np.random.default_rng(0)
    a, b, c = rng.normal(1.0, 0.2, 50), rng.normal(1.2, 0.3, 60), rng.normal(1.1, 0.2, 40)
    t = t_test(a, b)
    ref = stats.ttest_ind(a, b)
    assert t["t"] == pytest.approx(ref.statistic) and t["p"] == pytest.approx(ref.pvalue) and t["df"] == 108
    res = anova_tukey({"a": a, "b": b, "c": c})
    f = stats.f_oneway(a, b, c)
    assert res["F"] == pytest.approx(f.statistic) and res["p"] == pytest.approx(f.pvalue)
    assert (res["df_between"], res["df_within"]) == (2, 147)
    hsd = stats.tukey_hsd(a, b, c)
    ab = next(p for p in res["pairs"] if (p["a"], p["b"]) == ("a", "b"))
    assert ab["p"] == pytest.approx(hsd.pvalue[0, 1]) and ab["mean_difference"] == pytest.approx(a.mean() - b.mean())
    s = summarize(np.r_[a, b], np.r_[np.zeros(50), np.ones(60)])
    assert s["by_label"]["1"]["mean"] == pytest.approx(b.mean()) and s["overall"]["n"] == 110
    with pytest.raises(ValueError, match="three groups"):
        anova_tukey({"a": a, "b": b})
    with pytest.raises(ValueError, match="non-empty"):
        summarize([])


def _nested_f(x, full, reduced):
    """F and p of the nested least-squares models (dummy-coded): an independent route to ANOVA."""
    rss = lambda X: ((x - X @ np.linalg.lstsq(X, x, rcond=None)[0]) ** 2).sum()
    df1, df2 = full.shape[1] - reduced.shape[1], len(x) - full.shape[1]
    f = (rss(reduced) - rss(full)) / df1 / (rss(full) / df2)
    return f, stats.f.sf(f, df1, df2)


def test_paired_and_two_way_tests_agree_with_least_squares():
    from dmptools.evaluation.stats import paired_t_test, two_way_anova

    rng = np.random.default_rng(1)
    a, b = rng.normal(1.0, 0.3, 5), rng.normal(0.0, 0.1, 5)
    r = paired_t_test(a + b, a)
    ref = stats.ttest_rel(a + b, a)
    assert (r["t"], r["p"], r["df"]) == (pytest.approx(ref.statistic), pytest.approx(ref.pvalue), 4)
    # 2 x 3 levels, 3 replicates: a real effect of A and of the interaction, none of B
    fa, fb = np.repeat([0, 1], 9), np.tile(np.repeat([0, 1, 2], 3), 2)
    x = 1.5 * fa + 1.0 * ((fa == 1) & (fb == 2)) + rng.normal(0, 0.3, 18)
    res = two_way_anova(x, fa, fb)
    one = np.ones((18, 1))
    A = np.where(fa == 1, 1.0, -1.0)[:, None]  # sum-to-zero coding: each term tested given all others
    B = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, -1.0]])[fb]
    AB = A * B
    full = np.hstack([one, A, B, AB])
    for key, reduced in (("a", np.hstack([one, B, AB])), ("b", np.hstack([one, A, AB])),
                         ("interaction", np.hstack([one, A, B]))):
        f, p = _nested_f(x, full, reduced)
        assert res[key]["F"] == pytest.approx(f) and res[key]["p"] == pytest.approx(p)
    assert res["a"]["p"] < 0.001 and res["interaction"]["df"] == 2 and res["df_error"] == 12
    with pytest.raises(ValueError, match="balanced design"):
        two_way_anova(x[:-1], fa[:-1], fb[:-1])
    with pytest.raises(ValueError, match="same length"):
        paired_t_test(a, b[:4])


def test_repeated_measures_anova_agrees_with_least_squares_and_holm():
    """Groups measured on the same items: F of the groups given the items (nested least squares),
    Holm's step-down on the paired t-tests."""
    from dmptools.evaluation.stats import paired_t_test, repeated_anova

    rng = np.random.default_rng(2)
    item = rng.normal(0, 1.0, 12)  # a large item effect that a one-way ANOVA would count as noise
    groups = {"a": item + rng.normal(0, 0.1, 12), "b": item + 0.15 + rng.normal(0, 0.1, 12),
              "c": item + 0.02 + rng.normal(0, 0.1, 12)}
    res = repeated_anova(groups)
    x = np.concatenate(list(groups.values()))
    g, i = np.repeat(np.arange(3), 12), np.tile(np.arange(12), 3)
    items = np.eye(12)[i]
    full = np.hstack([items, np.eye(3)[g][:, 1:]])
    f, p = _nested_f(x, full, items)
    assert (res["F"], res["p"], res["df_between"], res["df_within"]) == (pytest.approx(f), pytest.approx(p), 2, 22)
    assert res["p"] < 0.01 and stats.f_oneway(*groups.values()).pvalue > 0.05  # pairing is what finds it
    raw = {(q["a"], q["b"]): paired_t_test(groups[q["a"]], groups[q["b"]])["p"] for q in res["pairs"]}
    ordered = sorted(raw.values())
    holm = np.maximum.accumulate([min(1.0, (3 - k) * q) for k, q in enumerate(ordered)])
    assert sorted(q["p"] for q in res["pairs"]) == pytest.approx(list(holm))
    with pytest.raises(ValueError, match="at least|>= 3 groups"):
        repeated_anova({"a": [1.0, 2.0], "b": [1.0, 2.0]})


def test_compare_two_and_three_runs(runs, tmp_path):
    """The runs' errors are on the same samples: paired tests by default, the dissertation's
    independent-sample tests on request."""
    data_path, r = runs
    two = compare_runs([r["a"], r["b"]], data_path, out=tmp_path / "two", threads=1)
    ea = evaluate(load_run(r["a"]), load_dataset(data_path)).errors
    eb = evaluate(load_run(r["b"]), load_dataset(data_path)).errors
    assert two["test"]["t"] == pytest.approx(stats.ttest_rel(ea, eb).statistic)
    md = (tmp_path / "two" / "compare.md").read_text()
    assert f"Paired t-test (the same samples): t({len(ea) - 1}) = " in md
    unpaired = compare_runs([r["a"], r["b"]], data_path, out=tmp_path / "two-u", threads=1, paired=False)
    assert unpaired["test"]["t"] == pytest.approx(stats.ttest_ind(ea, eb).statistic)
    assert f"t({len(ea) + len(eb) - 2}) = " in (tmp_path / "two-u" / "compare.md").read_text()
    three = compare_runs([r["a"], r["b"], r["v"]], data_path, out=tmp_path / "three", threads=1)
    assert len(three["test"]["pairs"]) == 3 and "Holm" in (tmp_path / "three" / "compare.md").read_text()
    doc = json.loads((tmp_path / "three" / "compare.json").read_text())["test"]
    assert doc["df_between"] == 2 and doc["df_within"] == 2 * (len(ea) - 1)
    three_u = compare_runs([r["a"], r["b"], r["v"]], data_path, out=tmp_path / "three-u", threads=1, paired=False)
    assert "Tukey" in (tmp_path / "three-u" / "compare.md").read_text() and three_u["test"]["df_between"] == 2
    with pytest.raises(EvaluationError, match="at least two"):
        compare_runs([r["a"]], data_path, out=tmp_path / "one")


def test_bad_inputs_give_clear_errors(runs, tmp_path, small_classifier):
    data_path, r = runs
    run = load_run(r["a"])
    bigger = tmp_path / "big.npz"
    generate_digits(DigitSettings(n_per_digit=3, image_size=48, seed=1)).save(bigger)
    with pytest.raises(EvaluationError, match="takes 40 x 40"):
        evaluate(run, load_dataset(bigger))
    al = tmp_path / "al"
    (al / "x").mkdir(parents=True)
    with pytest.raises(ValueError, match="no config.json"):
        evaluate_run(al / "x", data_path)
    train_only = tmp_path / "train-only.npz"
    generate_digits(DigitSettings(n_per_digit=10, only_split="train", seed=1)).save(train_only)
    with pytest.raises(EvaluationError, match="no 'test' samples"):
        evaluate_run(r["a"], train_only)
    assert not (r["a"] / "eval" / "train-only").exists()  # nothing left behind
    # a dataset whose DMPs integrate differently from the run's
    other = load_dataset(data_path)
    other.manifest = {**other.manifest, "dmp_spec": {**other.manifest["dmp_spec"], "alpha_z": 25.0, "beta_z": 6.25}}
    other.save(tmp_path / "other-spec.npz")
    with pytest.raises(EvaluationError, match="alpha_z"):
        evaluate_run(r["a"], tmp_path / "other-spec.npz")
    assert not (r["a"] / "eval" / "other-spec").exists()
    # a run whose model file is gone
    import shutil

    shutil.copytree(r["a"], tmp_path / "no-model", ignore=shutil.ignore_patterns("*.pt", "eval"))
    with pytest.raises(ValueError, match="no checkpoint"):
        evaluate_run(tmp_path / "no-model", data_path)
    assert not (tmp_path / "no-model" / "eval").exists()
    runner = CliRunner()
    res = runner.invoke(app, ["eval", str(r["a"]), "--data", str(tmp_path / "missing.npz")])
    assert res.exit_code == 1 and "no dataset file" in res.output
    res = runner.invoke(app, ["eval", str(tmp_path / "no-model"), "--data", str(data_path)])
    assert res.exit_code == 1 and "no checkpoint" in res.output


def test_cli_eval_and_compare(runs, tmp_path, small_classifier):
    data_path, r = runs
    runner = CliRunner()
    res = runner.invoke(app, ["eval", str(r["b"]), "--data", str(data_path), "--threads", "1"])
    assert res.exit_code == 0, res.output
    assert "DTW error" in res.output and (r["b"] / "eval" / "digits" / "report.md").is_file()
    res = runner.invoke(app, ["eval", "compare", str(r["a"]), str(r["b"]), "--data", str(data_path),
                              "--out", str(tmp_path / "cmp")])
    assert res.exit_code == 0, res.output
    assert "Paired t-test" in res.output and (tmp_path / "cmp" / "compare.json").is_file()


def _photo(digit_image: np.ndarray, size: int = 240, angle: float = 20.0) -> np.ndarray:
    """A grey photo: a textured test background and a rotated white sheet with a dark digit."""
    bg = (background_bank("test", size)[3] * 255).astype(np.uint8)
    side = size // 2
    sheet = np.full((side, side), 235, np.uint8)
    inner = side - side // 6
    dig = cv2.resize(digit_image, (inner, inner))
    o = (side - inner) // 2
    sheet[o : o + inner, o : o + inner] = np.clip(235 - dig * 220, 0, 255).astype(np.uint8)
    M = cv2.getRotationMatrix2D((side / 2, side / 2), angle, 1.0)
    M[:, 2] += [(size - side) / 2, (size - side) / 2]
    warped = cv2.warpAffine(sheet, M, (size, size), borderValue=0)
    mask = cv2.warpAffine(np.full_like(sheet, 255), M, (size, size), borderValue=0)
    return np.where(mask > 0, warped, bg)


def test_find_sheet_in_a_photo():
    data = generate_digits(DigitSettings(digits=(3,), n_per_digit=2, seed=1))
    photo = _photo(data.images[0]).astype(np.float32) / 255
    sheet, M = find_sheet(photo, 40)
    assert sheet.shape == (40, 40)
    # the warped sheet shows the digit where the dataset image has it
    ref = cv2.resize(data.images[0], (40, 40))
    inner = cv2.resize(sheet[3:37, 3:37], (40, 40))  # the sheet crop includes a margin
    assert np.corrcoef(inner.ravel(), ref.ravel())[0, 1] > 0.5
    with pytest.raises(ImageError, match="no sheet"):
        find_sheet(np.zeros((100, 100), np.float32), 40)


def test_a_photographed_digit_becomes_the_network_input_it_came_from():
    """Grey paper and dark ink of any size back to white ink on black paper at the network's size;
    a photo of a digit that fills only part of a wide page keeps its aspect."""
    from dmptools.evaluation.images import photograph

    digit = generate_digits(DigitSettings(digits=(4,), n_per_digit=1, seed=5)).images[0]
    rng = np.random.default_rng(0)
    for size in ((64, 64), (333, 333), (640, 640)):
        photo = photograph(digit, size, rng)
        assert photo.dtype == np.uint8 and photo.shape == size and np.median(photo) > 150  # light paper
        x = network_input(photo.astype(np.float32) / 255, 40, False)
        assert x.shape == (40, 40) and np.median(x) < 0.05 and x.max() == pytest.approx(1.0)
        assert np.corrcoef(x.ravel(), digit.ravel())[0, 1] > 0.9, size
    wide = network_input(photograph(digit, (100, 300), rng).astype(np.float32) / 255, 40, False)
    third = cv2.resize(digit, (14, 14), interpolation=cv2.INTER_AREA)  # the digit is a third of the page's width
    assert np.corrcoef(wide[13:27, 13:27].ravel(), third.ravel())[0, 1] > 0.8
    assert wide[:, :10].max() < 0.1 and wide[:, -10:].max() < 0.1


def test_predict_from_image_files(runs, tmp_path):
    data_path, r = runs
    data = generate_digits(DigitSettings(digits=(2,), n_per_digit=2, seed=3))
    files = {}
    for name, img in {"small": np.clip(255 - data.images[0] * 255, 0, 255),  # dark ink on white, 40 px
                      "wide": cv2.resize(np.clip(data.images[1] * 255, 0, 255), (90, 60)),  # white on dark
                      "photo": _photo(data.images[0])}.items():
        files[name] = tmp_path / f"{name}.png"
        cv2.imwrite(str(files[name]), img.astype(np.uint8))
    cv2.imwrite(str(tmp_path / "photo2.jpg"), _photo(data.images[1]))
    out = tmp_path / "pred"
    res = predict_images(r["a"], [files["small"], files["wide"]], out)
    assert len(res) == 2
    t_xy = np.loadtxt(out / "small.csv", delimiter=",", skiprows=1)
    doc = json.loads((out / "small.json").read_text())
    spec = DMP.from_dict(doc["spec"])
    y = spec.rollout(np.array(doc["params"]), len(t_xy))
    assert np.allclose(t_xy[:, 1:3], y, atol=1e-5) and t_xy[1, 0] == pytest.approx(0.01)
    assert cv2.imread(str(out / "small.png")) is not None
    sheet = predict_images(r["a"], [files["photo"], tmp_path / "photo2.jpg"], tmp_path / "sheet", sheet=True)
    assert sheet[0]["n_points"] > 10
    runner = CliRunner()
    res = runner.invoke(app, ["eval", "predict", "--run", str(r["v"]), str(files["wide"]), "--out",
                              str(tmp_path / "cli")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "cli" / "wide.json").is_file()
    # bad files: nothing written
    (tmp_path / "empty.png").write_bytes(b"")
    (tmp_path / "junk.png").write_bytes(b"not an image at all")
    for bad, message in ((tmp_path / "empty.png", "empty"), (tmp_path / "junk.png", "not a readable image"),
                         (tmp_path / "none.png", "no image file")):
        with pytest.raises(ImageError, match=message):
            predict_images(r["a"], [files["small"], bad], tmp_path / "bad")
    assert not (tmp_path / "bad").exists()
    res = runner.invoke(app, ["eval", "predict", "--run", str(tmp_path), str(files["small"])])
    assert res.exit_code == 1 and "no config.json" in res.output


def test_aldmp_runs_predict_with_the_quintic_schedule(tmp_path):
    from dmptools.evaluation.predict import trajectory

    spec = ALDMP()
    p = np.zeros(spec.n_params)
    p[spec.layout["g"]], p[spec.layout["y0"]] = [30, 30], [10, 10]
    t, y = trajectory(spec, p, duration=2.0)
    assert t[-1] == pytest.approx(2.0) and np.allclose(y[0], [10, 10]) and np.abs(y[-1] - [30, 30]).max() < 0.5


def test_image_conversion():
    img = np.full((30, 50), 0.9, np.float32)
    img[10:20, 20:30] = 0.1  # dark ink on light paper
    x = ink_on_dark(img)
    assert x[15, 25] == pytest.approx(0.9) and x[0, 0] == pytest.approx(0.1)
    sq = network_input(img, 40, variable_size=False)
    # padded with the paper's level, then paper 0 and ink 1 (grey paper and ink of a photo stretched)
    assert sq.shape == (40, 40) and sq[0, 0] == pytest.approx(0.0, abs=1e-6) and sq[20, 20] == pytest.approx(1.0)
    raw = network_input(img, 40, variable_size=False, levels=False)  # the levels as they are
    assert raw[0, 0] == pytest.approx(0.1, abs=1e-6) and raw[20, 20] == pytest.approx(0.9, abs=1e-6)
    assert network_input(img, 40, variable_size=True).shape == (30, 50)
    with pytest.raises(ImageError, match="no image file"):
        read_grey("/nonexistent.png")


def test_transparent_paper_is_white_and_a_blank_page_is_refused(tmp_path):
    """An RGBA image whose paper is transparent black (as drawing apps save it) reads as dark ink
    on white paper, not as a black page; a page of one grey level holds no writing."""
    import cv2

    rgba = np.zeros((40, 40, 4), np.uint8)
    rgba[10:30, 18:22] = (0, 0, 0, 255)  # opaque black ink, the rest transparent
    cv2.imwrite(str(tmp_path / "ink.png"), rgba)
    g = read_grey(tmp_path / "ink.png")
    assert g[0, 0] == pytest.approx(1.0) and g[20, 20] == pytest.approx(0.0)
    cv2.imwrite(str(tmp_path / "blank.png"), np.full((40, 40, 3), 200, np.uint8))
    with pytest.raises(ImageError, match="is blank"):
        read_grey(tmp_path / "blank.png")


def test_a_predicted_dmp_is_drawn_over_its_own_duration():
    """A network trained on 3 s writing and shown a 0.3 s human trajectory still writes its whole
    movement: the rollout follows the predicted tau alone, never the test trajectory's length."""
    from types import SimpleNamespace

    spec = DMP()
    t = np.linspace(0, 1, 301)[:, None]
    demo = np.hstack([5 + 30 * t, 5 + 10 * np.sin(3 * t)])
    p = spec.fit(demo[None])[0]
    slow, absurd, broken = p.copy(), p.copy(), p.copy()
    slow[spec.tau_index] = 12.0
    absurd[spec.tau_index] = 1e9  # a guard on memory: cut at MAX_ROLLOUT_S
    broken[spec.tau_index] = np.nan
    params = np.stack([p, slow, absurd, broken])
    assert rollout_samples(spec, params).tolist() == [301, 1201, 6001, 2]
    paths = predicted_paths(SimpleNamespace(spec=spec), params[:3])  # a NaN tau has no rollout to draw
    assert [len(x) for x in paths] == [301, 1201, 6001]
    assert np.abs(paths[0] - demo).max() < 1.0
    # every path is the same as its rollout alone, whatever it was batched with
    np.testing.assert_array_equal(paths[1], spec.rollout(slow, 1201))


AMNIST = Path(__file__).resolve().parents[2] / "shared" / "data" / "amnist"


@pytest.mark.skipif(not (AMNIST / "images.npz").is_file(), reason="a-MNIST not available")
def test_the_real_handwriting_benchmark(runs, tmp_path, small_classifier):
    """On a gen-data amnist file: both groups, the template's error per sample in errors.csv (the
    DTW of its template path), the paired Wilcoxon test on those columns, the ceiling as the judge's
    read of the people's trajectories; the dissertation's augmented a-MNIST gets no benchmark."""
    from dmptools.digits.amnist import import_amnist
    from dmptools.evaluation.baseline import class_templates, template_paths
    from dmptools.evaluation.evaluate import dtw_errors

    _, r = runs
    data = import_amnist(AMNIST, copies=1)
    data.save(tmp_path / "a.npz")
    s = evaluate_run(r["a"], tmp_path / "a.npz", threads=1, out=tmp_path / "ev", judge_cache=tmp_path / "judge.pt")
    b = s["real_handwriting"]
    held, train = b["groups"]["held-out"], b["groups"]["3-and-5"]
    assert held["n"] == 4160 and abs(train["n"] - 156) <= 2
    with open(tmp_path / "ev" / "errors.csv") as f:
        rows = list(csv.DictReader(f))
    net = np.array([float(x["dtw_error_px"]) for x in rows])
    base = np.array([float(x["template_dtw_error_px"]) for x in rows])
    labels = np.array([int(x["label"]) for x in rows])
    mask = ~np.isin(labels, (3, 5))
    assert held["baseline"]["mean"] == pytest.approx(base[mask].mean(), abs=1e-5)
    assert held["baseline_over_network"] == pytest.approx(base[mask].mean() / net[mask].mean(), rel=1e-5)
    assert held["wilcoxon"]["p"] == pytest.approx(stats.wilcoxon(net[mask], base[mask]).pvalue, rel=1e-3)
    back = np.array([float(x["reversed_dtw_error_px"]) for x in rows])
    assert held["direction"]["other_way"] == pytest.approx((back[mask] < net[mask]).mean(), abs=1e-3)
    zeros = labels == 0
    assert b["direction_by_label"]["0"]["n"] == zeros.sum()
    j = [int(x["index"]) for x in rows[:3]]
    templates = class_templates(40)
    direct = dtw_errors(template_paths(templates, data.images[j], data.labels[j]), [data.trajectories[k] for k in j],
                        threads=1)
    np.testing.assert_allclose(base[:3], direct, atol=1e-5)
    ev = evaluate(load_run(r["a"]), data)  # the movements whose reversed DTW errors.csv holds
    backwards = dtw_errors([p[::-1] for p in ev.predicted[:3]], ev.targets[:3], threads=1)
    np.testing.assert_allclose(back[:3], backwards, atol=1e-5)
    judge = legibility.legibility_judge(tmp_path / "judge.pt")
    read = legibility.read_as(judge, [data.trajectories[k] for k in np.asarray([int(x["index"]) for x in rows])[mask]])
    assert held["ceiling"] == pytest.approx((read == labels[mask]).mean())
    assert "## Real handwriting (a-MNIST)" in (tmp_path / "ev" / "report.md").read_text()
    dissertation = import_amnist(AMNIST, copies=2, split_fractions=(0.7, 0.15, 0.15), train_digits_only=True)
    dissertation.save(tmp_path / "d.npz")
    s = evaluate_run(r["a"], tmp_path / "d.npz", legible=False, threads=1, out=tmp_path / "ev-d")
    assert "real_handwriting" not in s
    from dmptools.evaluation.realwriting import is_benchmark

    assert is_benchmark(data.manifest) and not is_benchmark(dissertation.manifest)
    retimed = {**data.manifest, "settings": {**data.manifest["settings"], "timing": "common"}}
    assert not is_benchmark(retimed)  # the benchmark scores the people's own timing


def test_the_benchmark_splits_by_writing_direction():
    """A movement written the other way round from the person's trajectory (reversed point order)
    is counted as such, by group and by digit, and the run's error is split over the two parts; a
    movement in the person's direction is never counted, however far off."""
    from dmptools.evaluation.evaluate import Evaluation, dtw_errors
    from dmptools.evaluation.realwriting import benchmark, direction_table, reversed_errors

    rng = np.random.default_rng(3)
    t = np.linspace(0, 2 * np.pi, 80)[:, None]
    labels = np.array([0, 0, 0, 0, 3, 3, 8, 8])
    targets = [np.hstack([20 + 8 * np.cos(t + a), 20 - 12 * np.sin(t + a)]) for a in rng.uniform(0, 0.5, 8)]
    flipped = np.array([True, False, True, False, True, False, False, False])
    predicted = [(y[::-1] if f else y) + rng.normal(0, 0.3, y.shape) for y, f in zip(targets, flipped)]
    predicted[7] = predicted[7] + [3.0, 0.0]  # far off, but the person's way
    ev = Evaluation(np.arange(8), labels, dtw_errors(predicted, targets, threads=1), predicted, targets,
                    np.zeros((8, 40, 40)), 40, np.zeros((8, 2)))
    backwards = reversed_errors(ev, threads=1)
    b = benchmark(ev, ev.errors.copy(), 1.0, backwards=backwards)
    held, train = b["groups"]["held-out"]["direction"], b["groups"]["3-and-5"]["direction"]
    assert held["n"] == 6 and held["other_way"] == pytest.approx(2 / 6)
    assert held["same_way_mean"] == pytest.approx(ev.errors[[1, 3, 6, 7]].mean())
    assert held["other_way_mean"] == pytest.approx(ev.errors[[0, 2]].mean())
    assert train["other_way"] == pytest.approx(0.5)
    by = b["direction_by_label"]
    assert by["0"]["other_way"] == pytest.approx(0.5) and by["8"]["other_way"] == 0.0
    assert by["8"]["other_way_mean"] is None and by["8"]["same_way_mean"] == pytest.approx(ev.errors[6:].mean())
    assert ev.errors[flipped].min() > 3 * backwards[flipped].max()  # a clear case, not a coin toss
    rows = direction_table(b)
    assert len(rows) == 2 + 2 + 3 and rows[-1].split("|")[5].strip() == "n/a"


def test_compare_md_keeps_its_tables_whole_for_any_run_name():
    """A '|' or a line break in a run's name (names come from folders) stays inside its cell."""
    from dmptools.evaluation.report import compare_md

    o = {"n": 3, "mean": 1.0, "std": 0.1}
    r = {"dataset": "/d/x.npz", "split": "test", "errors": {"a|b": o, "c\nd": o},
         "test": {"t": 2.0, "df": 2, "p": 0.2, "paired": True}}
    rows = [line for line in compare_md(r).splitlines() if line.startswith("|")]
    assert len(rows) == 4 and all(line.replace("\\|", "").count("|") == 4 for line in rows)
    assert "a\\|b" in rows[2] and "c d" in rows[3]
