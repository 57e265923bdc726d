"""Bad input, one table per entry point: every case is refused with an error that says what is wrong,
and nothing already on disk is lost."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dmptools.digits import DatasetError, DigitSettings, generate_digits, load_dataset
from dmptools.fileio import write_npz_atomic


@pytest.fixture(scope="module")
def small():
    return generate_digits(DigitSettings(n_per_digit=2, seed=5))


def _arrays(data) -> dict:
    return {n: np.array(getattr(data, n)) for n in data.ARRAYS}


def _manifest(m: dict) -> np.ndarray:
    return np.frombuffer(json.dumps(m).encode(), np.uint8)


def _set(name, fn):
    """A case that replaces array ``name`` by fn(its value)."""
    return lambda arrays, manifest: ({**arrays, name: fn(arrays[name])}, manifest)


def _at(index, value):
    def fn(a):
        a = a.copy()
        a[index] = value
        return a
    return fn


def _manifest_without(key):
    return lambda arrays, manifest: (arrays, {k: v for k, v in manifest.items() if k != key})


def _manifest_with(key, value):
    return lambda arrays, manifest: (arrays, {**manifest, key: value})


DATASET_CASES = {
    "NaN in images": (_set("images", _at((0, 3, 3), np.nan)), "images holds NaN or inf"),
    "inf in path_s": (_set("path_s", _at(5, np.inf)), "path_s holds NaN or inf"),
    "NaN in path_dy": (_set("path_dy", _at((2, 1), np.nan)), "path_dy holds NaN or inf"),
    "inf in path_ddy": (_set("path_ddy", _at((2, 0), -np.inf)), "path_ddy holds NaN or inf"),
    "NaN in dmp_error": (_set("dmp_error", _at(1, np.nan)), "dmp_error holds NaN or inf"),
    "negative aldmp_error": (_set("aldmp_error", _at(1, -1.0)), "aldmp_error holds negative errors"),
    "negative tau": (_set("dmp_params", _at((3, 50), -0.5)), r"tau <= 0 \(sample 3\)"),
    "zero tau": (_set("dmp_params", _at((0, 50), 0.0)), r"tau <= 0 \(sample 0\)"),
    "labels of shape (B, 1)": (_set("labels", lambda a: a[:, None]), r"labels has shape \(20, 1\)"),
    "decreasing path_s": (_set("path_s", lambda a: np.concatenate([a[:1], a[1:50][::-1], a[50:]])),
                          "path_s decreases within a sample"),
    "path_s not from 0": (_set("path_s", _at(0, 0.01)), "does not start at 0"),
    "path_s beyond 1": (_set("path_s", lambda a: a * 1.5), r"leaves \[0, 1\]"),
    "label 10": (_set("labels", _at(0, 10)), "digits 0..9"),
    "manifest without dt": (_manifest_without("dt"), "dt must be a positive number, got None"),
    "dt as text": (_manifest_with("dt", "0.01"), "dt must be a positive number"),
    "negative dt": (_manifest_with("dt", -0.01), "dt must be a positive number"),
    "manifest without dmp_spec": (_manifest_without("dmp_spec"), "the manifest has no dmp_spec"),
    "bad spec": (_manifest_with("dmp_spec", {"kind": "DMP", "alpha_z": -1}), "dmp_spec is invalid: alpha_z"),
    "unknown spec field": (_manifest_with("dmp_spec", {"kind": "DMP", "speed": 2}), "unknown DMP fields"),
    "spec of the other kind": (_manifest_with("aldmp_spec", {"kind": "DMP"}), "describes a DMP, not a ALDMP"),
    "spec dt other than the sampling": (_manifest_with("dmp_spec", {"kind": "DMP", "dt": 0.02}),
                                        r"dmp_spec has dt = 0.02, but the trajectories are sampled at dt = 0.01"),
}


@pytest.mark.parametrize("case", list(DATASET_CASES))
def test_a_dataset_with_wrong_values_does_not_load(tmp_path, small, case):
    change, message = DATASET_CASES[case]
    arrays, manifest = change(_arrays(small), json.loads(json.dumps(small.manifest)))
    path = write_npz_atomic(tmp_path / "bad.npz", {**arrays, "manifest": _manifest(manifest)})
    with pytest.raises(DatasetError, match=message) as e:
        load_dataset(path)
    assert str(path) in str(e.value)  # the message names the file


FILE_CASES = {
    "empty": (lambda good: b"", "it is empty"),
    "a .npy array": (lambda good: b"\x93NUMPY\x01\x00" + bytes(100), "single .npy array"),
    "random bytes": (lambda good: bytes(np.random.default_rng(0).integers(0, 256, 4000, dtype=np.uint8)),
                     "not an .npz"),
    "text": (lambda good: b"images,labels\n1,2\n", "not an .npz"),
    "truncated": (lambda good: good[: len(good) // 3], "not a readable"),
    "corrupted compressed data": (lambda good: good[:300] + bytes(b ^ 0x5A for b in good[300:2300]) + good[2300:],
                                  "not a readable"),
}


@pytest.mark.parametrize("case", list(FILE_CASES))
def test_a_file_that_is_no_dataset_gets_a_dataset_error_naming_it(tmp_path, small, case):
    make, message = FILE_CASES[case]
    good = small.save(tmp_path / "good.npz").read_bytes()
    path = tmp_path / "bad.npz"
    path.write_bytes(make(good))
    with pytest.raises(DatasetError, match=message) as e:
        load_dataset(path)
    assert str(path) in str(e.value) and "pickled" not in str(e.value)


def test_a_real_npy_file_is_named_as_such(tmp_path):
    np.save(tmp_path / "x.npy", np.zeros(3))
    with pytest.raises(DatasetError, match="single .npy array"):
        load_dataset(tmp_path / "x.npy")


def _squeeze(text: str) -> str:
    """Text without whitespace or box lines: Rich wraps error boxes inside words."""
    return "".join(text.replace("│", "").split())


def _amnist_source(tmp_path, images: bytes | None = None, files: dict | None = None):
    """A folder shaped like a-MNIST: images.npz (given bytes, or two valid images) and trajectories."""
    import io

    src = tmp_path / "amnist"
    (src / "trajectories").mkdir(parents=True)
    if images is None:
        buf = io.BytesIO()
        np.savez(buf, index=np.array([7, 8]), labels=np.array([3, 5]), images=np.zeros((2, 28, 28), np.uint8))
        images = buf.getvalue()
    (src / "images.npz").write_bytes(images)
    for name, text in (files or {}).items():
        (src / "trajectories" / name).write_text(text)
    return src


_TRAJECTORY = json.dumps({"Image number": 7, "Image shape": 3,
                          "Path": ", ".join(f"[{5 + i}, {6 + i % 3}, {20 * i}]" for i in range(30))})

AMNIST_CASES = {
    "truncated images.npz": (
        lambda p: _amnist_source(p, images=b"PK\x03\x04 truncated", files={"image_7.json": _TRAJECTORY}),
        "images.npz: not a readable a-MNIST image file",
    ),
    "no trajectory files": (lambda p: _amnist_source(p), "holds no image_<number>.json trajectory files"),
    "a file named image_x.json": (
        lambda p: _amnist_source(p, files={"image_7.json": _TRAJECTORY, "image_x.json": "{}"}),
        "image_x.json: a-MNIST trajectory files are named image_<number>.json",
    ),
    "a file that is not JSON": (
        lambda p: _amnist_source(p, files={"image_7.json": "[1, 2"}),
        "image_7.json: not an a-MNIST trajectory file",
    ),
    "no such folder": (lambda p: p / "nowhere", "does not look like the a-MNIST folder"),
}


@pytest.mark.parametrize("case", list(AMNIST_CASES))
def test_gen_data_amnist_says_what_is_wrong_with_the_source(tmp_path, case):
    from typer.testing import CliRunner

    from dmptools.cli import app

    make, message = AMNIST_CASES[case]
    out = tmp_path / "out.npz"
    out.write_bytes(b"keep")
    r = CliRunner().invoke(app, ["gen-data", "amnist", "--source", str(make(tmp_path)), "--out", str(out)])
    assert r.exit_code == 2 and _squeeze(message) in _squeeze(r.output) and "Traceback" not in r.output, r.output
    assert out.read_bytes() == b"keep"


@pytest.mark.parametrize("flags, message", [
    (["--split-by", "copy"], "split_by='copy' is only for train_digits_only"),
    (["--split-by", "sample", "--train-digits-only"], "split_by must be one of source, copy"),
    (["--timing", "fast"], "timing must be one of human, common"),
])
def test_gen_data_amnist_refuses_bad_choices_before_reading(tmp_path, flags, message):
    from typer.testing import CliRunner

    from dmptools.cli import app

    out = tmp_path / "out.npz"
    src = _amnist_source(tmp_path, files={"image_7.json": _TRAJECTORY})
    r = CliRunner().invoke(app, ["gen-data", "amnist", "--source", str(src), "--out", str(out), *flags])
    assert r.exit_code == 2 and _squeeze(message) in _squeeze(r.output) and "Traceback" not in r.output, r.output
    assert not out.exists()


@pytest.mark.parametrize("scale", [1e300, 1e-300])
def test_an_aldmp_fit_of_a_path_beyond_double_range_says_so(scale):
    from dmptools import ALDMP

    t = np.linspace(0, 1, 50)
    path = np.stack([np.cos(3 * t), np.sin(2 * t)], 1) * scale
    with pytest.raises(ValueError, match=r"paths\[0\] spans .* a fit squares distances.*rescale it"):
        ALDMP().fit(path[None])
    ALDMP().fit(path[None] / scale * 1e100)  # large but representable: fitted


def test_too_few_trajectory_samples_are_refused_before_drawing():
    with pytest.raises(ValueError, match="n_samples must be at least 14"):
        DigitSettings(n_samples=13)


@pytest.mark.parametrize("field, value, message", [
    ("n_per_digit", True, "n_per_digit must be a whole number"),
    ("n_per_digit", 2.5, "n_per_digit must be a whole number"),
    ("image_size", 9000, "image_size must be a whole number of pixels from 16 to 8,192"),
    ("background", 10**6, "background must be a whole number of pixels"),
])
def test_digit_settings_refuse_counts_and_sizes_beyond_bounds(field, value, message):
    with pytest.raises(ValueError, match=message):
        DigitSettings(**{field: value})
