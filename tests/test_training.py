"""Training: every loss learns, H2 of Table 2.2, resume, background compositing, checkpoints, runs."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import torch

from dmptools.digits import DigitSettings, generate_digits, load_dataset
from dmptools.training import (CheckpointError, RunError, TrainConfig, TrainingData, load_checkpoint, load_run,
                               save_checkpoint, train, translate_params)


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """60 s-MNIST digits per class (420 train / 90 validation / 90 test)."""
    path = tmp_path_factory.mktemp("data") / "small.npz"
    generate_digits(DigitSettings(n_per_digit=60, seed=11)).save(path)
    return path


@pytest.fixture(scope="module")
def with_background(tmp_path_factory):
    """Digits 0, 6, 8, 9 pasted onto 56 px backgrounds (the AL-DMP digits, as in 2.5.1.3)."""
    path = tmp_path_factory.mktemp("data") / "bg.npz"
    generate_digits(DigitSettings(digits=(0, 6, 8, 9), n_per_digit=25, background=56, seed=2)).save(path)
    return path


class Payload:
    """An arbitrary object: unpickling it would run code of this module."""

    def __reduce__(self):
        return (print, ("unpickled!",))


def rows(run) -> list[dict]:
    with open(run / "metrics.csv") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("head,loss", [("dmp", "parameter"), ("dmp", "trajectory"), ("aldmp", "parameter"),
                                       ("aldmp", "path")])
def test_every_loss_lowers_the_validation_loss(small, tmp_path, head, loss):
    cfg = TrainConfig(data=str(small), model="cimednet", head=head, loss=loss, epochs=10, threads=1, lr=2e-3)
    summary = train(cfg, tmp_path / "run")
    r = rows(tmp_path / "run")
    assert [int(x["epoch"]) for x in r] == list(range(1, 11)) and {x["phase"] for x in r} == {loss}
    first, best = float(r[0]["val_loss"]), summary["best_val_loss"]
    assert best < 0.8 * first, (first, best)
    assert float(r[-1]["val_error_px"]) < float(r[0]["val_error_px"])
    for name in ("config.json", "metrics.csv", "last.pt", "best.pt", "loss.png", "summary.json"):
        assert (tmp_path / "run" / name).stat().st_size > 0


def test_trajectory_finetuning_beats_the_parameter_loss(tmp_path):
    """H2 (Table 2.2) as the dissertation measures it: parameter pretraining then the trajectory loss
    (2.36) gives a lower DTW error on the test digits than the parameter loss (2.35) alone, for the
    same total epochs and seed; paired over the same test digits."""
    from scipy import stats

    from dmptools.digits import load_dataset
    from dmptools.evaluation import evaluate
    from dmptools.training import load_run

    data = tmp_path / "h2.npz"
    generate_digits(DigitSettings(n_per_digit=100, seed=0)).save(data)
    errors = {}
    for pre, loss in ((0, "parameter"), (20, "trajectory")):
        cfg = TrainConfig(data=str(data), model="cimednet", loss=loss, epochs=40, pretrain_epochs=pre, threads=1)
        train(cfg, tmp_path / loss)
        errors[loss] = evaluate(load_run(tmp_path / loss), load_dataset(data), "test", threads=1).errors
    assert errors["trajectory"].mean() < 0.85 * errors["parameter"].mean(), {k: v.mean() for k, v in errors.items()}
    assert stats.wilcoxon(errors["trajectory"], errors["parameter"], alternative="less").pvalue < 0.001


def _interrupt_after(epoch):
    def progress(row, state):
        if row["epoch"] == epoch:
            raise KeyboardInterrupt

    return progress


def _assert_same_weights(a, b):
    sa, sb = torch.load(a, weights_only=True)["state_dict"], torch.load(b, weights_only=True)["state_dict"]
    assert sa.keys() == sb.keys()
    for k in sa:
        assert torch.equal(sa[k], sb[k]), k


def test_resume_equals_uninterrupted_training(with_background, tmp_path):
    """Killed after epoch 3 (pretraining done, one optimizer reset behind it), resumed: the same
    weights and metrics as the run that never stopped, with backgrounds composited every epoch."""
    cfg = TrainConfig(data=str(with_background), model="vimednet", head="aldmp", loss="path", epochs=5,
                      pretrain_epochs=2, reset_every=2, threads=1)
    train(cfg, tmp_path / "whole")
    with pytest.raises(KeyboardInterrupt):
        train(cfg, tmp_path / "killed", progress=_interrupt_after(3))
    assert len(rows(tmp_path / "killed")) == 3
    with pytest.raises(RunError, match="already holds a run"):
        train(cfg, tmp_path / "killed")
    with pytest.raises(RunError, match="differ"):
        train(TrainConfig(**{**cfg.to_dict(), "lr": 1e-3}), tmp_path / "killed", resume=True)
    with pytest.raises(RunError, match="target_frame"):  # with a background the frame is the task
        train(TrainConfig(**{**cfg.to_dict(), "target_frame": "image"}), tmp_path / "killed", resume=True)
    train(None, tmp_path / "killed", resume=True)
    _assert_same_weights(tmp_path / "whole" / "last.pt", tmp_path / "killed" / "last.pt")
    _assert_same_weights(tmp_path / "whole" / "best.pt", tmp_path / "killed" / "best.pt")
    strip = lambda rs: [{k: v for k, v in r.items() if k != "seconds"} for r in rs]
    assert strip(rows(tmp_path / "whole")) == strip(rows(tmp_path / "killed"))


def test_resume_with_dropout_and_classifier(small, tmp_path):
    cfg = TrainConfig(data=str(small), model="cimednet", epochs=3, conv_init="classifier", classifier_epochs=1,
                      freeze_conv=True, threads=1)
    train(cfg, tmp_path / "whole")
    with pytest.raises(KeyboardInterrupt):
        train(cfg, tmp_path / "killed", progress=_interrupt_after(1))
    # a run recorded before target_frame existed reads as the image frame, which without a
    # background is no difference: resuming it with the full options works
    path = tmp_path / "killed" / "config.json"
    doc = json.loads(path.read_text())
    del doc["options"]["target_frame"], doc["samples"]["frame"]
    path.write_text(json.dumps(doc))
    train(cfg, tmp_path / "killed", resume=True)
    _assert_same_weights(tmp_path / "whole" / "last.pt", tmp_path / "killed" / "last.pt")
    # frozen: the convolutions are the classifier's, untouched by training
    first = torch.load(tmp_path / "whole" / "best.pt", weights_only=True)["state_dict"]
    last = torch.load(tmp_path / "whole" / "last.pt", weights_only=True)["state_dict"]
    assert torch.equal(first["body.features.0.weight"], last["body.features.0.weight"])
    assert json.loads((tmp_path / "whole" / "config.json").read_text())["classifier_val_accuracy"] is not None


def test_backgrounds_are_composited_afresh_and_targets_follow(with_background):
    data = load_dataset(with_background)
    td = TrainingData(data, "dmp", seed=0, frame="image")
    assert td.composites
    e1, e2 = td.train_epoch(1), td.train_epoch(2)
    assert not torch.equal(e1.images, e2.images)
    assert torch.equal(e1.images, td.train_epoch(1).images)  # seeded by epoch
    spec = data.dmp_spec
    for split in (e1, e2):
        y = spec.rollout(split.params.double().numpy(), split.points.shape[1])
        err = np.linalg.norm(y - split.points.numpy(), axis=2).max(1)  # 301 samples each: no padding
        assert err.max() < 1.6  # the stored fits, translated with their digit
        # the digit sits where its trajectory is: the image is bright along the pen path
        for b in range(3):
            x, r = np.round(split.points[b].numpy()).astype(int).T
            inside = (x >= 0) & (x < 56) & (r >= 0) & (r < 56)
            assert inside.all()
            assert split.images[b].numpy()[r, x].mean() > 0.5


def test_digit_frame_targets_stay_with_the_digit_shape(with_background):
    """The dissertation's task (2.5.1.3): one target per digit shape, wherever it was pasted."""
    data = load_dataset(with_background)
    td = TrainingData(data, "dmp", seed=0)  # frame="digit" is the default
    e1, e2 = td.train_epoch(1), td.train_epoch(2)
    assert not torch.equal(e1.images, e2.images)
    assert torch.equal(e1.params, e2.params) and torch.equal(e1.points, e2.points)
    spec, side = data.dmp_spec, data.digit_images.shape[1]
    for split in (e1, td.val):
        y = spec.rollout(split.params.double().numpy(), split.points.shape[1])
        assert np.linalg.norm(y - split.points.numpy(), axis=2).max() < 1.6
        for b in range(3):  # the pen runs over the ink of the digit image itself
            x, r = np.round(split.points[b].numpy()).astype(int).T
            assert ((x >= 0) & (x < side) & (r >= 0) & (r < side)).all()
            assert data.digit_images[split.index[b]][r, x].mean() > 0.5
    image = TrainingData(data, "dmp", seed=0, frame="image").val
    o = torch.as_tensor(data.digit_offsets[td.val.index], dtype=torch.float32)
    assert torch.allclose(image.points, td.val.points + o[:, None, :], atol=1e-4)
    with pytest.raises(ValueError, match="frame must be 'digit' or 'image'"):
        TrainingData(data, "dmp", frame="page")


def test_translate_params_moves_the_movement():
    from dmptools import ALDMP, DMP

    rng = np.random.default_rng(0)
    for spec in (DMP(), ALDMP()):
        p = rng.normal(0, 10, (3, spec.n_params))
        if isinstance(spec, DMP):
            p[:, spec.tau_index] = 3.0
        o = rng.normal(0, 5, (3, 2))
        q = translate_params(p, o, spec)
        if isinstance(spec, DMP):
            ya, yb = spec.rollout(p, 301), spec.rollout(q, 301)
        else:
            grid = np.linspace(0, 1, 200)
            ya, yb = spec.rollout(p, grid), spec.rollout(q, grid)
        assert np.allclose(yb - ya, o[:, None, :], atol=1e-8)


def test_aldmp_head_leaves_out_samples_it_cannot_represent(small, tmp_path):
    data = load_dataset(small)
    td = TrainingData(data, "aldmp", max_fit_error=1.0)
    bad = np.flatnonzero((data.aldmp_error > 1.0) & (data.split != 2))
    assert len(bad) > 0 and np.array_equal(np.sort(td.excluded), bad)
    assert set(np.unique(data.labels[bad])) == {4}  # the cusp of the 4 (docs/datasets.md)
    assert not set(td.train_index) & set(bad)
    msgs = []
    train(TrainConfig(data=str(small), model="cimednet-plus", head="aldmp", epochs=1, threads=1), tmp_path / "r",
          log=msgs.append)
    assert any("left out" in m and "4:" in m for m in msgs)
    assert json.loads((tmp_path / "r" / "excluded.json").read_text())["indices"] == bad.tolist()
    assert json.loads((tmp_path / "r" / "config.json").read_text())["excluded"]["count"] == len(bad)


def test_load_run_predicts_and_validates(small, tmp_path):
    run_dir = tmp_path / "run"
    train(TrainConfig(data=str(small), model="cimednet", epochs=2, threads=1), run_dir)
    run = load_run(run_dir)
    data = load_dataset(small)
    test = data.indices("test")[:5]
    p = run.predict(data.images[test])
    assert p.shape == (5, 55) and p.dtype == np.float64 and np.isfinite(p).all()
    with torch.no_grad():
        ref = run.model(torch.as_tensor(data.images[test])).double().numpy()
    assert np.array_equal(p, ref)
    assert run.spec.n_params == 55 and run.options.model == "cimednet"
    with pytest.raises(ValueError, match="40 x 40"):
        run.predict(np.zeros((2, 80, 80), np.float32))
    with pytest.raises(ValueError, match="NaN"):
        run.predict(np.full((1, 40, 40), np.nan))
    # a checkpoint of another network in this run's place is refused
    other = tmp_path / "other"
    train(TrainConfig(data=str(small), model="cimednet-fc", epochs=1, threads=1), other)
    (run_dir / "best.pt").write_bytes((other / "best.pt").read_bytes())
    with pytest.raises(CheckpointError, match="model = 'cimednet-fc', expected 'cimednet'"):
        load_run(run_dir)


def test_bad_checkpoints_get_clear_errors(small, tmp_path):
    run_dir = tmp_path / "run"
    train(TrainConfig(data=str(small), model="cimednet-plus", epochs=1, threads=1), run_dir)
    good = (run_dir / "last.pt").read_bytes()
    load_checkpoint(run_dir / "last.pt")
    cases = {
        "truncated.pt": (good[: len(good) // 2], "not a readable checkpoint"),
        "random.pt": (np.random.default_rng(0).bytes(4096), "not a readable checkpoint"),
        "empty.pt": (b"", "not a readable checkpoint"),
    }
    for name, (content, message) in cases.items():
        (tmp_path / name).write_bytes(content)
        with pytest.raises(CheckpointError, match=message):
            load_checkpoint(tmp_path / name)
    torch.save({"format": "dmptools-checkpoint", "payload": Payload()}, tmp_path / "pickled.pt")
    with pytest.raises(CheckpointError, match="refused"):
        load_checkpoint(tmp_path / "pickled.pt")
    torch.save({"format": "something else"}, tmp_path / "foreign.pt")
    with pytest.raises(CheckpointError, match="not a dmptools checkpoint"):
        load_checkpoint(tmp_path / "foreign.pt")
    ckpt = load_checkpoint(run_dir / "last.pt")
    ckpt.pop("format"), ckpt.pop("version")
    save_checkpoint(tmp_path / "ok.pt", ckpt)
    for key, value, message in (("version", 2, "version 2"), ("head", "aldmp", "head = 'aldmp'"),
                                ("image_size", 80, "image_size = 80")):
        torch.save({**load_checkpoint(tmp_path / "ok.pt"), key: value}, tmp_path / "bad.pt")
        with pytest.raises(CheckpointError, match=message):
            load_checkpoint(tmp_path / "bad.pt", {"head": "dmp", "image_size": 40})
    with pytest.raises(CheckpointError, match="no checkpoint"):
        load_checkpoint(tmp_path / "missing.pt")


def test_options_are_validated():
    with pytest.raises(ValueError, match="does not go with"):
        TrainConfig(data="x", model="cimednet", head="dmp", loss="path")
    with pytest.raises(ValueError, match="unknown model"):
        TrainConfig(data="x", model="lenet")
    with pytest.raises(ValueError, match="pretrain_epochs"):
        TrainConfig(data="x", model="cimednet", epochs=5, pretrain_epochs=6)
    with pytest.raises(ValueError, match="no convolutional"):
        TrainConfig(data="x", model="imednet", conv_init="classifier")
    with pytest.raises(ValueError, match="lr"):
        TrainConfig(data="x", model="cimednet", lr=float("nan"))
    assert TrainConfig(data="x", model="cimednet", head="aldmp").loss == "path"


def test_run_directory_is_checked_before_the_work(small, tmp_path):
    (tmp_path / "file").write_text("x")
    cfg = TrainConfig(data=str(small), model="cimednet", epochs=1)
    with pytest.raises(RunError, match="not a directory"):
        train(cfg, tmp_path / "file")
    with pytest.raises(RunError, match="no config.json"):
        train(cfg, tmp_path / "nothing", resume=True)
    with pytest.raises(FileNotFoundError):
        train(TrainConfig(data=str(tmp_path / "missing.npz"), model="cimednet"), tmp_path / "r")


def test_resume_of_a_run_killed_in_its_first_epoch(small, tmp_path):
    cfg = TrainConfig(data=str(small), model="cimednet-plus", epochs=2, threads=1)
    train(cfg, tmp_path / "whole")
    with pytest.raises(KeyboardInterrupt):
        train(cfg, tmp_path / "killed", progress=_interrupt_after(1))
    for name in ("last.pt", "best.pt", "metrics.csv"):  # as if killed before the first epoch ended
        (tmp_path / "killed" / name).unlink()
    train(None, tmp_path / "killed", resume=True)
    _assert_same_weights(tmp_path / "whole" / "last.pt", tmp_path / "killed" / "last.pt")
    (tmp_path / "killed" / "last.pt").unlink()  # best.pt kept: resuming would overwrite a trained run
    with pytest.raises(RunError, match="holds best.pt but no last.pt"):
        train(None, tmp_path / "killed", resume=True)
    assert (tmp_path / "killed" / "best.pt").is_file()
    (tmp_path / "killed" / "config.json").write_text("{ not json")
    with pytest.raises(RunError, match="not readable JSON"):
        train(None, tmp_path / "killed", resume=True)
    with pytest.raises(RunError, match="not readable JSON"):
        load_run(tmp_path / "killed")


def test_a_run_recorded_with_more_threads_than_this_machine_allows_still_loads():
    """threads is the machine's: a run trained on a 64-core server (threads=64) is read back here
    with this machine's bound instead of refused."""
    from dmptools.parallel import max_parallel

    cfg = TrainConfig(data="d.npz", model="cimednet").to_dict()
    loaded = TrainConfig.from_stored({**cfg, "threads": 10 * max_parallel()})
    assert loaded.threads == max_parallel() and loaded.model == "cimednet"
    with pytest.raises(ValueError, match="threads"):
        TrainConfig(**{**cfg, "threads": 10 * max_parallel()})
