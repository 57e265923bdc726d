"""Files are written atomically with the permissions open() would give them."""

from __future__ import annotations

import os

import pytest
from typer.testing import CliRunner

from dmptools.cli import app
from dmptools.fileio import atomic_file


def _text(output: str) -> str:
    """Typer's error box as plain words (it wraps long messages)."""
    return " ".join(output.replace("│", " ").split())


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_written_files_honour_the_umask(tmp_path, umask, mode):
    old = os.umask(umask)
    try:
        with atomic_file(tmp_path / "f.bin") as f:
            f.write(b"x")
        plain = tmp_path / "plain.bin"
        plain.write_bytes(b"x")
    finally:
        os.umask(old)
    assert (tmp_path / "f.bin").stat().st_mode & 0o777 == mode == plain.stat().st_mode & 0o777
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temporary left


def test_a_failed_write_keeps_the_old_file(tmp_path):
    target = tmp_path / "f.bin"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError):
        with atomic_file(target) as f:
            f.write(b"half")
            raise RuntimeError("killed")
    assert target.read_bytes() == b"old" and len(list(tmp_path.iterdir())) == 1


@pytest.mark.parametrize("command", [["gen-data", "digits"], ["gen-data", "throwing"]])
def test_a_negative_seed_is_a_clear_error(tmp_path, command):
    r = CliRunner().invoke(app, [*command, "--seed", "-1", "--out", str(tmp_path / "x.npz")])
    assert r.exit_code == 2 and "--seed" in r.output and "Traceback" not in r.output
    assert not (tmp_path / "x.npz").exists()


@pytest.mark.parametrize("make, message", [
    (lambda d: d / "sub", "is a directory"),
    (lambda d: d / "link.npz", "is a symlink"),
    (lambda d: "", "it is empty"),  # an empty --out names nothing (Typer would make it the current folder)
    (lambda d: d / "ro" / "x.npz", "not writable"),
])
def test_bad_destinations_are_refused_before_the_work(tmp_path, make, message):
    (tmp_path / "sub").mkdir()
    (tmp_path / "target.npz").write_bytes(b"keep")
    (tmp_path / "link.npz").symlink_to(tmp_path / "target.npz")
    (tmp_path / "ro").mkdir()
    (tmp_path / "ro").chmod(0o500)
    if os.geteuid() == 0 and message == "not writable":
        pytest.skip("root writes anywhere")
    r = CliRunner().invoke(app, ["gen-data", "digits", "--n-per-digit", "1", "--out", str(make(tmp_path))])
    assert r.exit_code == 2 and message in _text(r.output) and "Traceback" not in r.output
    assert (tmp_path / "target.npz").read_bytes() == b"keep" and (tmp_path / "link.npz").is_symlink()


def test_a_preview_must_be_png(tmp_path):
    r = CliRunner().invoke(app, ["gen-data", "digits", "--n-per-digit", "1", "--out", str(tmp_path / "d.npz"),
                                 "--preview", str(tmp_path / "p.jpg")])
    assert r.exit_code == 2 and "give a .png path" in _text(r.output) and not (tmp_path / "d.npz").exists()


def test_a_preview_may_not_replace_the_dataset(tmp_path):
    (tmp_path / "x.png").write_bytes(b"an older file")
    r = CliRunner().invoke(app, ["gen-data", "digits", "--n-per-digit", "1", "--out", str(tmp_path / "x.png"),
                                 "--preview", str(tmp_path / "x.png")])
    assert r.exit_code == 2 and "would replace the dataset" in _text(r.output)
    assert (tmp_path / "x.png").read_bytes() == b"an older file"


_WRITER = """
import signal, sys, time
from dmptools.fileio import atomic_file, clean_exit_on_signals
signal.signal(signal.SIGHUP, signal.SIG_DFL)  # as from a terminal, even if the suite runs under nohup
clean_exit_on_signals()
with atomic_file(sys.argv[1]) as f:
    f.write(b"new, half written")
    f.flush()
    print("writing", flush=True)
    time.sleep(60)
"""


def _start_writer(target):
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-c", _WRITER, str(target)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline() == "writing\n"
    return proc


def _temporaries(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGHUP"])
def test_a_terminated_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path, sig):
    import signal

    target = tmp_path / "d.npz"
    target.write_bytes(b"old")
    proc = _start_writer(target)
    assert len(_temporaries(tmp_path)) == 1
    proc.send_signal(getattr(signal, sig))
    assert proc.wait(timeout=30) == 128 + getattr(signal, sig)
    assert target.read_bytes() == b"old" and _temporaries(tmp_path) == []


def test_after_kill_9_the_next_write_removes_the_dead_writers_temporary(tmp_path):
    target = tmp_path / "d.npz"
    target.write_bytes(b"old")
    proc = _start_writer(target)
    proc.kill()
    proc.wait(timeout=30)
    left = _temporaries(tmp_path)
    assert len(left) == 1 and target.read_bytes() == b"old"  # nothing can clean up after SIGKILL ...
    alive = _start_writer(target)  # ... a writer still at work keeps its file ...
    other = tmp_path / ".d.npz.other.npz.tmp"  # ... and files that are not this target's temporaries stay
    other.write_bytes(b"x")
    try:
        with atomic_file(target) as f:  # ... but the next write removes the dead one's
            f.write(b"new")
        assert target.read_bytes() == b"new"
        assert left[0] not in _temporaries(tmp_path) and len(_temporaries(tmp_path)) == 2
    finally:
        alive.kill()
        alive.wait(timeout=30)


def test_a_full_disk_is_one_line_and_keeps_the_old_file(tmp_path, monkeypatch):
    import errno

    import dmptools.fileio

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    target = tmp_path / "d.npz"
    target.write_bytes(b"old")
    monkeypatch.setattr(dmptools.fileio.os, "fsync", full)
    r = CliRunner().invoke(app, ["gen-data", "digits", "--n-per-digit", "1", "--out", str(target)])
    assert r.exit_code == 1 and "No space left on device" in _text(r.output) and "Traceback" not in r.output
    assert target.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["d.npz"]


def test_temporaries_of_other_hosts_and_fresh_old_ones_are_left_alone(tmp_path):
    import time

    target = tmp_path / "d.npz"
    other_host = tmp_path / ".d.npz.1@elsewhere.abcdefgh.tmp"  # pid 1 may be dead there: not ours to judge
    fresh_old, stale_old = tmp_path / ".d.npz.abcdefgh.tmp", tmp_path / ".d.npz.ijklmnop.tmp"
    for p in (other_host, fresh_old, stale_old):
        p.write_bytes(b"x")
    hours_ago = time.time() - 7200
    os.utime(stale_old, (hours_ago, hours_ago))
    with atomic_file(target) as f:
        f.write(b"new")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["d.npz", other_host.name, fresh_old.name])


def test_json_nested_thousands_deep_or_too_big_is_an_error_naming_the_file(tmp_path):
    """Manifests, run configs, step markers and a-MNIST files are parsed with limits: a hostile
    document is refused with the file's name, never a RecursionError (issue 21)."""
    import json

    import numpy as np

    from dmptools.digits.amnist import read_trajectory
    from dmptools.digits.dataset import DatasetError, load_dataset
    from dmptools.experiments.runner import finished
    from dmptools.fileio import parse_json
    from dmptools.training.rundir import RunError, read_run_config

    deep = "[" * 200_000 + "]" * 200_000
    with pytest.raises(ValueError, match="x.json: its JSON is nested too deep"):
        parse_json(deep, "x.json")
    with pytest.raises(ValueError, match="more than the 10"):
        parse_json("[" + "1," * 10 + "1]", "y.json", limit=10)
    assert parse_json(b'{"a": [1, 2]}', "z.json") == {"a": [1, 2]}
    np.savez(tmp_path / "d.npz", manifest=np.frombuffer(deep.encode(), dtype=np.uint8))
    with pytest.raises(DatasetError, match="its manifest.*nested too deep"):
        load_dataset(tmp_path / "d.npz")
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "config.json").write_text(deep)
    with pytest.raises(RunError, match="config.json: its JSON is nested too deep"):
        read_run_config(tmp_path / "run")
    (tmp_path / "step").mkdir()
    (tmp_path / "step" / "step.json").write_text(deep)
    assert finished(tmp_path / "step", "key") is None  # redone, not a crash
    (tmp_path / "t.json").write_text(json.dumps({"Path": deep[1:-1], "Image number": 1, "Image shape": 3}))
    with pytest.raises(ValueError, match=r"t.json: field 'Path' is not a list .*its JSON is nested too deep"):
        read_trajectory(tmp_path / "t.json")
