"""Files are written atomically with the permissions open() would give them."""

from __future__ import annotations

import os

import pytest
from typer.testing import CliRunner

from dmptools.cli import app
from dmptools.fileio import atomic_file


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
