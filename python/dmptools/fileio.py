"""Atomic file writes (a killed run leaves the old file or the new one, never half a file) and the
deterministic ``.npz`` container with a JSON manifest that every dmptools data file uses."""

from __future__ import annotations

import glob
import hashlib
import io
import json
import os
import re
import signal
import secrets
import socket
import time
import zipfile
import zlib
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO

import numpy as np

_ZIP_TIME = (1980, 1, 1, 0, 0, 0)  # fixed, so the same data gives the same bytes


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
    (writable_file). Temporary files that killed writers of the same target left behind are
    removed first; :func:`clean_exit_on_signals` makes SIGTERM and SIGHUP clean up too."""
    path = writable_file(path, OSError)
    _remove_stale_temporaries(path)
    fd, tmp = _create_temporary(path)
    try:
        with os.fdopen(fd, "wb") as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


_TEMPORARY = re.compile(r"(?:(?P<pid>\d+)(?:@(?P<host>[A-Za-z0-9-]+))?\.)?[A-Za-z0-9_]{8}\.tmp")  # after the prefix
_OLD_FORMAT_AGE = 3600.0  # s: a temporary without a writer's pid and host is stale after an hour


def _host() -> str:
    return re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname())[:40] or "host"


def _create_temporary(path: Path) -> tuple[int, str]:
    """A new ``.NAME.PID@HOST.XXXXXXXX.tmp`` beside ``path``, opened exclusively with mode 0666 so
    the kernel applies the umask as open() would (mkstemp makes 0600)."""
    for _ in range(100):
        tmp = str(path.parent / f"{_temporary_prefix(path)}{os.getpid()}@{_host()}.{secrets.token_hex(4)}.tmp")
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name beside {path}")


def _temporary_prefix(path: Path) -> str:
    return f".{path.name}."


def _remove_stale_temporaries(path: Path) -> None:
    """Removes ``.NAME.PID@HOST.XXXXXXXX.tmp`` files of this target whose writer, a process of this
    host, is gone (a writer on another host sharing the folder is never judged from here), and
    temporaries of older versions (no pid) once they are an hour old."""
    prefix = _temporary_prefix(path)
    for tmp in path.parent.glob(f"{glob.escape(prefix)}*.tmp"):
        m = _TEMPORARY.fullmatch(tmp.name[len(prefix):])
        if m is None:
            continue  # another target's file
        if m["pid"]:
            if (m["host"] or _host()) != _host() or _alive(int(m["pid"])):
                continue  # a writer elsewhere, or still at work
        else:
            try:
                if time.time() - tmp.stat().st_mtime < _OLD_FORMAT_AGE:
                    continue
            except FileNotFoundError:
                continue
        tmp.unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, OverflowError):  # no such process (or no such pid at all)
        return False
    except PermissionError:
        return True  # exists, owned by someone else
    return True


def clean_exit_on_signals() -> None:
    """SIGTERM and SIGHUP raise SystemExit(128 + signal) in the main thread instead of killing the
    process outright, so temporary files are removed as after Ctrl-C. A second signal kills at
    once (a cleanup that waits on workers cannot hold a run hostage), forked children get the
    default handlers back, and handlers set by someone else are left alone."""
    def _exit(signum, frame):
        signal.signal(signum, signal.SIG_DFL)
        raise SystemExit(128 + signum)

    mine = [sig for sig in (signal.SIGTERM, signal.SIGHUP) if signal.getsignal(sig) == signal.SIG_DFL]
    for sig in mine:
        signal.signal(sig, _exit)
    os.register_at_fork(after_in_child=lambda: [signal.signal(sig, signal.SIG_DFL) for sig in mine])


def file_sha256(path: str | os.PathLike) -> str:
    """The SHA-256 of a file's bytes, read in 4 MiB chunks: what a run or a report records of its data."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 22), b""):
            h.update(chunk)
    return h.hexdigest()


JSON_LIMIT = 64 << 20  # bytes of JSON one document of ours may hold (manifests and configs are kilobytes)


def parse_json(data: str | bytes, where: str, error: type[Exception] = ValueError, limit: int = JSON_LIMIT):
    """JSON read from a file, bounded: more than ``limit`` bytes, or nesting too deep for the parser
    (a hostile file of thousands of levels), is ``error`` naming ``where``, never a RecursionError."""
    if len(data) > limit:
        raise error(f"{where}: {len(data):,} bytes of JSON, more than the {limit:,} a dmptools file holds")
    try:
        return json.loads(data)
    except RecursionError:
        raise error(f"{where}: its JSON is nested too deep to read") from None
    except ValueError as e:  # JSONDecodeError and UnicodeDecodeError are ValueErrors
        raise error(f"{where} is not readable JSON: {e}") from None


def writable_dir(path: str | os.PathLike, error: type[Exception] = ValueError, files: tuple[str, ...] = ()) -> Path:
    """Creates the folder ``path`` if needed and checks that it can be written, and that each of
    the ``files`` it will hold can be written there (:func:`writable_file`), before any work;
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
    for name in files:
        writable_file(path / name, error)
    return path


@contextmanager
def output_dir(path: str | os.PathLike, error: type[Exception] = ValueError, files: tuple[str, ...] = ()
               ) -> Iterator[Path]:
    """The output folder of a command, created and checked by :func:`writable_dir` before any
    work; the folders this call created (``path`` and missing parents) are removed again if the
    work fails (a refused input, an interrupt) before anything was written into them, so a
    refusal leaves no empty ``--out``."""
    path = Path(path)
    created = [d for d in (path, *path.parents) if not d.exists()]  # deepest first
    try:
        writable_dir(path, error, files)
        yield path
    except BaseException:
        for d in created:
            if not d.is_dir() or d.is_symlink() or any(d.iterdir()):
                break
            d.rmdir()
        raise


def write_atomic(path: str | os.PathLike, data: bytes | str) -> Path:
    """``data`` (text as UTF-8) written to ``path`` through :func:`atomic_file`."""
    with atomic_file(path) as f:
        f.write(data.encode() if isinstance(data, str) else data)
    return Path(path)


def save_figure(fig, path: str | os.PathLike) -> Path:
    """A matplotlib figure written as PNG, atomically."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    with atomic_file(path) as f:
        f.write(buf.getvalue())
    return Path(path)


def write_npz_atomic(path: str | os.PathLike, arrays: dict[str, np.ndarray]) -> Path:
    """Deterministic .npz (fixed zip timestamps, fixed order, deflate) written to a temporary
    file in the target folder, flushed, then renamed over ``path``: a killed run leaves either
    the old file or the new one, never half a file."""
    path = Path(path)
    with atomic_file(path) as f, zipfile.ZipFile(f, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
        for name in sorted(arrays):
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asarray(arrays[name]), allow_pickle=False)
            zf.writestr(info, buf.getvalue())
    return path


def read_npz(path: str | os.PathLike, fmt: str, version: int, required, optional=(), kind: str = "dataset", *,
             error: type[Exception]) -> tuple[dict, dict]:
    """Reads a file written by :func:`write_npz_atomic` with a JSON ``manifest``: checks the format
    name and version and that the ``required`` arrays are there. Returns (arrays, manifest).

    Raises FileNotFoundError for a missing file and ``error`` (a ValueError subclass of the
    caller's) naming the file for anything else: empty, truncated, foreign, pickled, another
    version. Never unpickles.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no {kind} file at {path}")
    with open(path, "rb") as f:
        head = f.read(6)
    if not head.startswith(b"PK\x03\x04"):
        what = ("it is empty" if not head else "it is a single .npy array" if head == b"\x93NUMPY"
                else "it is not an .npz (zip) archive")
        raise error(f"{path} is not a {kind} ({fmt}): {what}")
    try:
        with np.load(path, allow_pickle=False) as z:
            names = set(z.files)
            if "manifest" not in names:
                raise error(f"{path} is not a {fmt} {kind} (no manifest)")
            manifest = parse_json(bytes(z["manifest"]), f"{path} (its manifest)", error)
            if not isinstance(manifest, dict):
                raise error(f"{path} is not a {fmt} {kind} (its manifest is not a JSON object)")
            if manifest.get("format") != fmt:
                raise error(f"{path} holds format {manifest.get('format')!r}, expected {fmt!r}")
            if manifest.get("version") != version:
                raise error(f"{path} is format version {manifest.get('version')!r}; "
                            f"this dmptools reads version {version}")
            missing = set(required) - names
            if missing:
                raise error(f"{path} lacks arrays {sorted(missing)}")
            wanted = [name for name in (*required, *optional) if name in names]
            _check_declared_sizes(path, wanted, error)
            arrays = {name: z[name] for name in wanted}
    except error:
        raise
    except (zipfile.BadZipFile, zlib.error, OSError, ValueError, KeyError, EOFError, json.JSONDecodeError) as e:
        raise error(f"{path} is not a readable {fmt} {kind}: {e}") from e
    return arrays, manifest


def _check_declared_sizes(path: Path, names, error: type[Exception]) -> None:
    """Every array's size as its .npy header declares it, checked before it is read: more bytes
    than its zip member holds (a damaged or hostile header) or, all together, more than the memory
    available is ``error``, never an attempt to allocate terabytes."""
    from dmptools.limits import available_memory, human_bytes

    total = 0
    with zipfile.ZipFile(path) as zf:
        for name in names:
            info = zf.getinfo(f"{name}.npy")
            with zf.open(info) as f:
                major, _ = np.lib.format.read_magic(f)
                read = np.lib.format.read_array_header_1_0 if major == 1 else np.lib.format.read_array_header_2_0
                shape, _, dtype = read(f)
                nbytes = int(np.prod(shape, dtype=object)) * dtype.itemsize
                if f.tell() + nbytes > info.file_size:
                    raise error(f"{path}: {name} declares shape {tuple(shape)} ({human_bytes(nbytes)}) but holds "
                                f"{human_bytes(max(0, info.file_size - f.tell()))}: the file is damaged")
            total += nbytes
    if total > available_memory():
        raise error(f"{path}: its arrays would take {human_bytes(total)}, more than the "
                    f"{human_bytes(available_memory())} of memory available")


@contextmanager
def folder_lock(folder: str | os.PathLike, what: str, error: type[Exception] = OSError) -> Iterator[None]:
    """One writer per folder: holds an exclusive lock on ``folder/.lock`` while the block runs.
    A second writer gets ``error`` at once ("another <what> is writing to ..."); the lock of a
    process that died is released by the kernel, so it is taken over. The lock file is never
    followed through a symbolic link (a link to a file elsewhere would be truncated) and never
    truncated."""
    import fcntl

    path = Path(folder) / ".lock"
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_NOFOLLOW, 0o666)
    except OSError as e:
        if path.is_symlink():
            raise error(f"{path} is a symbolic link: remove it (dmptools keeps its lock file there)") from None
        raise error(f"cannot open the lock file {path}: {e.strerror or e}") from None
    with os.fdopen(fd, "w") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise error(f"another {what} is writing to {folder}: wait for it to end, or choose another "
                        "folder") from None
        yield
