"""Bad input to the learning commands, one row per case: the command line, the files it is given,
the exit code and the message it must print. Every case ends in a clear error (no traceback, no
exception escaping the command), and the folder the command ran in holds afterwards exactly the
files and folders it held before: nothing half-written, nothing lost, no empty output folder.
Gigantic sizes are declared, never allocated."""

from __future__ import annotations

import json
import os
import pickle
import re
import shutil
import struct
import subprocess
import sys
import zipfile
import zlib
from pathlib import Path

import cv2
import numpy as np
import numpy.lib.format as npformat
import pytest
import torch
from typer.testing import CliRunner

from dmptools.cli import app
from dmptools.digits import DigitSettings, generate_digits
from dmptools.evaluation import legibility
from dmptools.experiments.configs import Latent
from dmptools.experiments.throwing import latent_experiment
from dmptools.throwing.dataset import generate_dataset
from dmptools.training import train
from dmptools.training.config import TrainConfig


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A digit dataset, a run trained on it, a throwing dataset and its latent spaces."""
    root = tmp_path_factory.mktemp("inputs")
    generate_digits(DigitSettings(n_per_digit=4, seed=2)).save(root / "d.npz")
    train(TrainConfig(data=str(root / "d.npz"), model="cimednet", epochs=1, threads=1), root / "run")
    generate_dataset(per_metre=4).save(root / "t.npz")
    latent_experiment(root / "t.npz", root / "lat", Latent(epochs=2, patience=2))
    return root


def _png_header(width: int, height: int) -> bytes:
    """A PNG whose header declares width x height (its pixels are never there)."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(b"\x00" * 16)) + chunk(b"IEND", b""))


def _huge_npz(path: Path, source: Path) -> None:
    """The dataset ``source`` with an images.npy whose header declares a 4 TB array."""
    with np.load(source) as src, zipfile.ZipFile(path, "w") as z:
        for name in src.files:
            with z.open(f"{name}.npy", "w") as f:
                if name == "images":
                    npformat.write_array_header_1_0(f, {"descr": "<f4", "fortran_order": False,
                                                        "shape": (10**6, 1000, 1000)})
                else:
                    npformat.write_array(f, src[name])


def _edit_weights(path: Path, fn) -> None:
    ckpt = torch.load(path, weights_only=True)
    ckpt["state_dict"] = {k: fn(v) for k, v in ckpt["state_dict"].items()}
    torch.save(ckpt, path)


def _grow(v: torch.Tensor) -> torch.Tensor:
    return torch.zeros(v.shape[0] + 1, *v.shape[1:]) if v.ndim == 2 else v


def _setup(case: str, w: Path) -> None:
    """Makes the damaged files a case reads, inside the working folder ``w``."""
    if case == "huge-npz":
        _huge_npz(w / "huge.npz", w / "d.npz")
    elif case == "config-png":
        shutil.copy(w / "x.png", w / "config.png")
    elif case == "noisy-blank":
        rng = np.random.default_rng(0)
        cv2.imwrite(str(w / "noisy.png"), np.clip(200 + rng.normal(0, 6, (60, 60)), 0, 255).astype(np.uint8))
    elif case == "hdr":  # a Radiance header declaring 9000 x 9000 px: OpenCV would decode it before any check
        (w / "big.hdr").write_bytes(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 9000 +X 9000\n")
    elif case == "linked-output":
        (w / "precious.txt").write_text("keep me")
        (w / "gpr-out").mkdir()
        (w / "gpr-out" / "gpr.json").symlink_to(w / "precious.txt")
    elif case == "arm-field":
        with np.load(w / "t.npz") as z:
            arrays = {k: z[k] for k in z.files}
        doc = json.loads(arrays["manifest"].tobytes())
        doc["arm"]["elbow_colour"] = "red"
        np.savez(w / "t.npz", **{**arrays, "manifest": np.frombuffer(json.dumps(doc).encode(), np.uint8)})
    elif case == "linked-prediction":
        (w / "precious.txt").write_text("keep me")
        (w / "p").mkdir()
        (w / "p" / "x.csv").symlink_to(w / "precious.txt")
    elif case == "giant-png":
        (w / "giant.png").write_bytes(_png_header(100_000, 100_000))
    elif case == "blank-png":
        cv2.imwrite(str(w / "blank.png"), np.full((60, 60), 255, np.uint8))
    elif case == "other-arch":
        _edit_weights(w / "run" / "best.pt", _grow)
    elif case == "nan-weights":
        _edit_weights(w / "run" / "best.pt", lambda v: v * float("nan") if v.is_floating_point() else v)
    elif case == "huge-scale":  # finite weights, a head that maps every output 1e12 times too far
        ckpt = torch.load(w / "run" / "best.pt", weights_only=True)
        (key,) = [k for k in ckpt["state_dict"] if k.endswith("head.scale")]
        ckpt["state_dict"][key] = ckpt["state_dict"][key] * 1e12
        torch.save(ckpt, w / "run" / "best.pt")
    elif case == "ae-pickle":
        (w / "lat" / "ae-tanh.pt").write_bytes(pickle.dumps({"state_dict": 1}))
    elif case == "ae-shape":
        _edit_weights(w / "lat" / "ae-tanh.pt", _grow)
    elif case == "pca-truncated":
        b = (w / "lat" / "pca.npz").read_bytes()
        (w / "lat" / "pca.npz").write_bytes(b[: len(b) // 2])
    elif case == "pca-no-components":
        with np.load(w / "lat" / "pca.npz") as z:
            arrays = {k: z[k] for k in z.files if k != "components"}
        np.savez(w / "lat" / "pca.npz", **arrays)
    elif case == "no-spec":
        doc = json.loads((w / "run" / "config.json").read_text())
        del doc["model"]["spec"]
        (w / "run" / "config.json").write_text(json.dumps(doc))
    elif case == "bad-options":
        doc = json.loads((w / "run" / "config.json").read_text())
        doc["options"]["speed"] = 2
        (w / "run" / "config.json").write_text(json.dumps(doc))
    elif case == "latent-v2":
        with np.load(w / "lat" / "pca.npz") as z:
            arrays = {k: z[k] for k in z.files}
        doc = {**json.loads(arrays["manifest"].tobytes()), "version": 2}
        np.savez(w / "lat" / "pca.npz", **{**arrays, "manifest": np.frombuffer(json.dumps(doc).encode(), np.uint8)})


RL = ["throw-rl", "rl", "--data", "t.npz", "--latent", "lat", "--out", "rl-out", "--runs", "1", "--max-rollouts", "2"]
GPR = ["throw-rl", "gpr", "--latent", "lat", "--out", "gpr-out"]
# id: (command line, damaged files to make, exit code, message pattern)
CASES = {
    "train --out ''": (["train", "--data", "d.npz", "--model", "cimednet", "--out", ""], None, 2, "it is empty"),
    "gen-data --out ''": (["gen-data", "digits", "--out", "", "--n-per-digit", "1"], None, 2, "it is empty"),
    "predict --out ''": (["eval", "predict", "x.png", "--run", "run", "--out", ""], None, 2, "it is empty"),
    "throw-rl --out ''": (["throw-rl", "latent", "--data", "t.npz", "--out", ""], None, 2, "it is empty"),
    "reproduce --out ''": (["reproduce", "--out", "", "--scale", "test"], None, 2, "it is empty"),
    "n-per-digit 1e12": (["gen-data", "digits", "--out", "x.npz", "--n-per-digit", str(10**12)], None, 2,
                         "n_per_digit must be a whole number from 1 to 1,000,000"),
    "image of 8000 px a side": (["gen-data", "digits", "--out", "x.npz", "--n-per-digit", "100000", "--image-size",
                                 "8000"], None, 2, r"would take about .* more than the .* of memory available"),
    "background beyond 8192 px": (["gen-data", "digits", "--out", "x.npz", "--n-per-digit", "1", "--background",
                                   str(10**7)], None, 2, "background must be a whole number of pixels from 1 to 8,192"),
    "only-split that keeps nothing": (["gen-data", "digits", "--out", "x.npz", "--n-per-digit", "1", "--only-split",
                                       "val"], None, 2, "keeps none of the 10 samples"),
    "throwing grid too large": (["gen-data", "throwing", "--out", "x.npz", "--per-metre", "900"], None, 2,
                                "4,860,000 throws would take about"),
    "throwing grid beyond bound": (["gen-data", "throwing", "--out", "x.npz", "--per-metre", str(10**8)], None, 2,
                                   "per_metre must be a whole number from 1 to 1,000"),
    "eval --sizes huge": (["eval", "run", "run", "--data", "d.npz", "--sizes", str(10**7)], None, 2,
                          "sizes must be a whole number of pixels from 16 to 8,192"),
    "dataset declaring 4 TB": (["eval", "run", "run", "--data", "huge.npz"], "huge-npz", 1,
                               r"images declares shape \(1000000, 1000, 1000\) \(3.6 TiB\) but holds 0 B"),
    "train on a dataset declaring 4 TB": (["train", "--data", "huge.npz", "--model", "cimednet", "--out", "r"],
                                          "huge-npz", 1, "images declares shape"),
    "PNG declaring 100000 px": (["eval", "predict", "giant.png", "--run", "run", "--out", "p"], "giant-png", 1,
                                "100000 x 100000 px: dmptools reads images of at most 8192 px"),
    "blank page": (["eval", "predict", "blank.png", "--run", "run", "--out", "p"], "blank-png", 1, "is blank"),
    "weights of another network": (["eval", "run", "run", "--data", "d.npz"], "other-arch", 1,
                                   "holds the weights of another network than the cimednet"),
    "NaN weights": (["eval", "predict", "x.png", "--run", "run", "--out", "p"], "nan-weights", 1,
                    "holds NaN or inf weights"),
    "standardisation scale x 1e12": (["eval", "run", "run", "--data", "d.npz"], "huge-scale", 1,
                                     r"writes \d+ of \d+ paths farther than 100 image sides \(4,000 px\) from its "
                                     r"40 px image, up to .*e\+1\d px: its weights or the standardisation of its head"),
    "predict with a standardisation scale x 1e12": (["eval", "predict", "x.png", "--run", "run", "--out", "p"],
                                                    "huge-scale", 1, r"writes 1 of 1 paths farther than 100 image"),
    "predict --duration 1e9": (["eval", "predict", "x.png", "--run", "run", "--out", "p", "--duration", "1e9"], None,
                               1, "--duration must be positive and at most 60 s"),
    "run config without its spec": (["eval", "run", "run", "--data", "d.npz"], "no-spec", 1,
                                    "config.json: model lacks 'spec'"),
    "run config with unknown options": (["eval", "run", "run", "--data", "d.npz"], "bad-options", 1,
                                        r"config.json holds invalid options: unknown training options \['speed'\]"),
    "lr 1e400": (["train", "--data", "d.npz", "--model", "cimednet", "--out", "r", "--lr", "1e400"], None, 2,
                 "lr must be positive and finite"),
    "autoencoder file of pickled objects": (GPR, "ae-pickle", 1, "ae-tanh.pt is not a readable autoencoder file"),
    "autoencoder of another shape": (GPR, "ae-shape", 1, "ae-tanh.pt holds the weights of another network"),
    "truncated PCA file": (GPR, "pca-truncated", 1, "pca.npz is not a readable PCA file"),
    "PCA file without components": (GPR, "pca-no-components", 1, "pca.npz lacks 'components'"),
    "latent space of a newer version": (GPR, "latent-v2", 1, "latent-space format version 2"),
    "bad autoencoder with two workers": (RL + ["--jobs", "2"], "ae-pickle", 1, "ae-tanh.pt is not a readable"),
    "predict --out . over its input": (["eval", "predict", "x.png", "--run", "run", "--out", "."], None, 1,
                                       r"the output x.png is an input image: choose another --out"),
    "predict into a run directory": (["eval", "predict", "config.png", "--run", "run", "--out", "run"], "config-png", 1,
                                     r"run/config.json exists and is not an output of eval predict"),
    "noisy blank page": (["eval", "predict", "noisy.png", "--run", "run", "--out", "p"], "noisy-blank", 1,
                         "noisy.png is blank: smoothed over 1.5 px"),
    "HDR image": (["eval", "predict", "big.hdr", "--run", "run", "--out", "p"], "hdr", 1,
                  r"big.hdr is not a readable image \(PNG, JPEG"),
    "--preview ''": (["gen-data", "digits", "--out", "x.npz", "--n-per-digit", "1", "--preview", ""], None, 2,
                     "it is empty"),
    "an output file that is a symbolic link": (GPR, "linked-output", 1, r"gpr.json is a symlink"),
    "throwing dataset with an unknown arm field": (["throw-rl", "latent", "--data", "t.npz", "--out", "o"], "arm-field",
                                                   1, r"t.npz: the manifest's arm is invalid: .*elbow_colour"),
    "a prediction output that is a symbolic link": (["eval", "predict", "x.png", "--run", "run", "--out", "p"],
                                                    "linked-prediction", 1, r"p/x.csv is a symbolic link"),
    "the same run twice": (["eval", "compare", "run", "./run", "--data", "d.npz", "--out", "c"], None, 1,
                           "compare: run given more than once; compare different runs"),
    "digit dataset given to throw-rl rl": (["throw-rl", "rl", "--data", "d.npz", "--latent", "lat", "--out", "o",
                                            "--runs", "1", "--max-rollouts", "2", "--jobs", "2"], None, 1,
                                           "holds format 'dmptools-digits', expected 'dmptools-throwing'"),
}


def _listing(folder: Path) -> dict[str, bytes | None]:
    """Every file's bytes and every folder (None) under ``folder``: a refusal leaves no empty --out."""
    return {str(p.relative_to(folder)): p.read_bytes() if p.is_file() else None for p in sorted(folder.rglob("*"))}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_is_refused_clearly_and_loses_nothing(files, tmp_path, monkeypatch, case):
    args, damage, code, message = CASES[case]
    for name in ("d.npz", "t.npz"):
        shutil.copy(files / name, tmp_path / name)
    for name in ("run", "lat"):
        shutil.copytree(files / name, tmp_path / name)
    digit = np.full((60, 60), 255, np.uint8)
    digit[15:45, 28:32] = 0
    cv2.imwrite(str(tmp_path / "x.png"), digit)
    if damage:
        _setup(damage, tmp_path)
    before = _listing(tmp_path)
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(app, args)
    assert isinstance(result.exception, SystemExit), f"{case}: {result.exception!r} escaped"
    assert result.exit_code == code, result.output
    text = " ".join(result.output.replace("│", " ").split())  # Typer's error box wraps long lines
    assert re.search(message, text), text
    assert "Traceback" not in result.output
    assert _listing(tmp_path) == before, f"{case} changed or left files"


def test_an_unexpected_error_is_one_line_unless_debug_asks(tmp_path):
    """The net under every command: an error no command expected still ends in one line and exit
    code 1; DMPTOOLS_DEBUG=1 gives the traceback."""
    code = ("import dmptools.cli as c, typer\n"
            "@c.app.command('boom')\n"
            "def boom():\n    raise KeyError('x')\n"
            "c.main()\n")
    out = subprocess.run([sys.executable, "-c", code, "boom"], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 1 and "Traceback" not in out.stderr
    assert out.stderr.strip().splitlines() == ["error: KeyError: 'x' (an unexpected error; DMPTOOLS_DEBUG=1 shows its "
                                               "traceback)"]
    out = subprocess.run([sys.executable, "-c", code, "boom"], capture_output=True, text=True, cwd=tmp_path,
                         env={**os.environ, "DMPTOOLS_DEBUG": "1"})
    assert out.returncode != 0 and "Traceback" in out.stderr


def test_a_full_disk_when_the_preview_is_written_is_one_line_and_keeps_the_old_preview(tmp_path, monkeypatch):
    """ENOSPC while the preview is written (after the dataset): one line naming the file, exit 1,
    the dataset written and the preview that was there kept."""
    import errno

    import dmptools.digits.preview as preview

    def full(data, path):
        raise OSError(errno.ENOSPC, "No space left on device")

    (tmp_path / "p.png").write_bytes(b"old preview")
    monkeypatch.setattr(preview, "write_preview", full)
    r = CliRunner().invoke(app, ["gen-data", "digits", "--n-per-digit", "1", "--out", str(tmp_path / "x.npz"),
                                 "--preview", str(tmp_path / "p.png")])
    assert r.exit_code == 1 and isinstance(r.exception, SystemExit)
    assert f"cannot write {tmp_path / 'p.png'}: No space left on device (the dataset was written)" in r.output
    assert "Traceback" not in r.output
    assert (tmp_path / "x.npz").is_file() and (tmp_path / "p.png").read_bytes() == b"old preview"


# Every command that writes, on a disk that fills up at its first write: one line naming the
# problem, exit 1, no temporary file left, and every file that was there before unchanged. GPR
# fits one model with one restart, and eval trains a small legibility judge (its cache is its
# first write): what is tested is the write, not the work before it (over a minute each in full).
FULL_DISK = {
    "gen-data digits": ["gen-data", "digits", "--n-per-digit", "1", "--out", "d.npz"],
    "gen-data throwing": ["gen-data", "throwing", "--per-metre", "2", "--out", "t.npz"],
    "train": ["train", "--data", "d.npz", "--model", "cimednet", "--epochs", "1", "--out", "run2"],
    "eval run": ["eval", "run", "run", "--data", "d.npz"],
    "eval compare": ["eval", "compare", "run", "run-b", "--data", "d.npz", "--out", "cmp"],
    "eval predict": ["eval", "predict", "x.png", "--run", "run", "--out", "p"],
    "throw-rl latent": ["throw-rl", "latent", "--data", "t.npz", "--out", "lat", "--epochs", "2"],
    "throw-rl gpr": GPR + ["--restarts", "1", "--model", "shared"],
}


@pytest.mark.parametrize("case", list(FULL_DISK))
def test_a_full_disk_is_one_line_and_keeps_every_old_file(files, tmp_path, monkeypatch, case):
    import errno

    import dmptools.fileio

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    for name in ("d.npz", "t.npz"):
        shutil.copy(files / name, tmp_path / name)
    for name in ("run", "lat"):
        shutil.copytree(files / name, tmp_path / name)
    shutil.copytree(files / "run", tmp_path / "run-b")
    digit = np.full((60, 60), 255, np.uint8)
    digit[15:45, 28:32] = 0
    cv2.imwrite(str(tmp_path / "x.png"), digit)
    before = _listing(tmp_path)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(dmptools.fileio.os, "fsync", full)
    monkeypatch.setattr(legibility, "JUDGE", {**legibility.JUDGE, "n_per_digit": 60, "epochs": 6})
    result = CliRunner().invoke(app, FULL_DISK[case])
    assert isinstance(result.exception, SystemExit), f"{case}: {result.exception!r} escaped"
    assert result.exit_code == 1, result.output
    text = " ".join(result.output.replace("│", " ").split())
    assert "No space left on device" in text and "Traceback" not in result.output, text
    after = _listing(tmp_path)
    assert not [p for p in after if p.endswith(".tmp")], f"{case} left temporaries"
    assert {k: after.get(k) for k in before} == before, f"{case} changed a file that was there"
