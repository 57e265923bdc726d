"""Atomic file writes: a killed run leaves the old file or the new one, never half a file."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO


def _umask() -> int:
    """The process umask (read by setting and restoring it: no file is created meanwhile)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def writable_file(path: str | os.PathLike, error: type[Exception] = ValueError) -> Path:
    """Checks, before any work, that ``path`` can be written as a regular file: not empty, not a
    folder, not a symlink or device (which a rename would replace), in a folder that exists or can
    be created and is writable. Raises ``error`` with a one-line reason."""
    if str(path) == "":
        raise error("the output path is empty")
    path = Path(path)
    if path.is_symlink() or (path.exists() and not path.is_file()):
        kind = "a symlink" if path.is_symlink() else "a directory" if path.is_dir() else "not a regular file"
        raise error(f"{path} is {kind}: give the path of a regular file")
    writable_dir(path.parent, error)
    return path


@contextmanager
def atomic_file(path: str | os.PathLike) -> Iterator[BinaryIO]:
    """Yields a binary file in ``path``'s folder; on success it is flushed, synced and renamed
    over ``path``, on any error it is removed. ``path`` must be a regular file or new
    (writable_file)."""
    path = writable_file(path, OSError)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600; a written file gets what open() gives
        with os.fdopen(fd, "wb") as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def writable_dir(path: str | os.PathLike, error: type[Exception] = ValueError) -> Path:
    """Creates the folder ``path`` if needed and checks that it can be written, before any work;
    raises ``error`` with a one-line reason otherwise."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise error(f"{path} exists and is not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise error(f"cannot create {path}: {e.strerror}") from e
    if not os.access(path, os.W_OK | os.X_OK):
        raise error(f"{path} is not writable")
    return path


def save_figure(fig, path: str | os.PathLike) -> Path:
    """A matplotlib figure written as PNG, atomically."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    with atomic_file(path) as f:
        f.write(buf.getvalue())
    return Path(path)
