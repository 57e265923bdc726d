"""Runs a plan of steps: finished steps are reused, the rest run in worker processes.

Every step works in ``OUT/steps/<name>/``. It counts as finished when that folder holds
``step.json`` with the step's key, a hash of its kind (and the kind's version, ``steps.VERSIONS``,
where its code changed its results), its configuration and the keys of the steps it reads from,
written atomically after the work, with the git commit of the code that ran it. Anything else
found there (a step killed half way, a step of another configuration) is removed and redone, so a
killed reproduction loses the steps in progress and nothing else.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, wait
from dataclasses import dataclass, field
from pathlib import Path

from dmptools.experiments.executors import make_executor
from dmptools.fileio import atomic_file, parse_json

MARKER = "step.json"
REF = "@"  # "@name/file" in a configuration: a file of step "name"


class ReproduceError(ValueError):
    """A plan that cannot run (unknown experiment, bad option, unwritable folder) or a step that failed."""


@dataclass(frozen=True)
class Step:
    """One unit of work: ``kind`` (a function of steps.KINDS) applied to ``config``. Strings
    "@other/file" in the configuration are files of step ``other``, which this step waits for."""

    name: str
    kind: str
    config: dict = field(hash=False)
    cost: float = 1.0  # rough duration in minutes of one core, for the order of work and the ETA

    @property
    def deps(self) -> tuple[str, ...]:
        found: list[str] = []
        _walk(self.config, lambda s: found.append(s[1:].split("/", 1)[0]))
        return tuple(dict.fromkeys(found))


def _walk(value, on_ref: Callable[[str], object]):
    """``value`` with every reference string replaced by on_ref(ref)."""
    if isinstance(value, str) and value.startswith(REF):
        return on_ref(value)
    if isinstance(value, dict):
        return {k: _walk(v, on_ref) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_walk(v, on_ref) for v in value]
    return value


def order(steps: list[Step]) -> list[Step]:
    """The steps in an order where each comes after the steps it reads from; checks the plan."""
    by_name = {}
    for s in steps:
        if s.name in by_name and by_name[s.name] != s:
            raise ReproduceError(f"two different steps are named {s.name!r}")
        by_name[s.name] = s
    done: dict[str, Step] = {}

    def visit(s: Step, path: tuple[str, ...]) -> None:
        if s.name in done:
            return
        if s.name in path:
            raise ReproduceError(f"steps depend on each other in a circle: {' -> '.join(path + (s.name,))}")
        for d in s.deps:
            if d not in by_name:
                raise ReproduceError(f"step {s.name!r} reads from {d!r}, which is not in the plan")
            visit(by_name[d], path + (s.name,))
        done[s.name] = s

    for s in by_name.values():
        visit(s, ())
    return list(done.values())


def keys(steps: list[Step]) -> dict[str, str]:
    """A key per step that changes whenever it or anything it reads from changes."""
    from dmptools.experiments.steps import VERSIONS

    out: dict[str, str] = {}
    for s in order(steps):
        what = {"kind": s.kind, "config": s.config, "deps": {d: out[d] for d in s.deps}}
        if VERSIONS.get(s.kind, 1) != 1:
            what["version"] = VERSIONS[s.kind]
        out[s.name] = hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:16]
    return out


def code_commit() -> str | None:
    """The git commit (HEAD) of the checkout the code runs from, when asked (None outside a
    checkout), with "+changes" where its sources (python/, cpp/, the build files) have changes
    not committed, untracked files included (built extensions are ignored by .gitignore)."""
    import subprocess

    def git(*args: str) -> str | None:
        r = subprocess.run(["git", *args], cwd=Path(__file__).parent, capture_output=True, text=True, timeout=10)
        return r.stdout.strip() if r.returncode == 0 else None

    try:
        head, top = git("rev-parse", "HEAD"), git("rev-parse", "--show-toplevel")
        if not head or not top:
            return None
        dirty = git("-C", top, "status", "--porcelain", "--", "python", "cpp", "CMakeLists.txt", "pyproject.toml")
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("+changes" if dirty else "")


def finished(folder: Path, key: str) -> dict | None:
    """The stored result of a step finished with this key, else None (a folder that is a symbolic
    link is never taken: it is replaced)."""
    if folder.is_symlink():
        return None
    try:
        marker = parse_json((folder / MARKER).read_bytes(), str(folder / MARKER))
    except (OSError, ValueError):
        return None  # unreadable, damaged or hostile: the step is redone
    if not isinstance(marker, dict) or marker.get("key") != key or not isinstance(marker.get("result"), dict):
        return None  # another configuration, or a damaged marker: the step is redone
    digest = marker.get("result_sha256")  # markers written before it was kept have none
    if digest is not None and digest != result_digest(marker["result"]):
        return None  # the result was changed after the step wrote it: redone
    return marker["result"]


def result_digest(result: dict) -> str:
    """SHA-256 of a step's result as canonical JSON: a marker whose result was damaged or edited
    after the step wrote it no longer matches, and the step is redone."""
    return hashlib.sha256(json.dumps(result, sort_keys=True).encode()).hexdigest()


def critical_chains(steps: list[Step]) -> dict[str, float]:
    """For each step, its cost plus that of the costliest chain of steps that read from it;
    ``steps`` in ``order``."""
    readers: dict[str, list[Step]] = {s.name: [] for s in steps}
    for s in steps:
        for d in s.deps:
            if d in readers:
                readers[d].append(s)
    chain: dict[str, float] = {}
    for s in reversed(steps):
        chain[s.name] = s.cost + max((chain[r.name] for r in readers[s.name]), default=0.0)
    return chain


def run_plan(steps: list[Step], root: str | os.PathLike, jobs: int = 2, threads: int = 1, force: bool = False,
             events: Callable[..., None] | None = None, executor: str = "local", address: str | None = None,
             gpus: float = 0.0, commit: str | None = None) -> dict[str, dict]:
    """Runs every step not yet finished under ``root/steps``, ``jobs`` at a time, each with
    ``threads`` torch threads; returns {step name: result}. ``executor``: "local" worker
    processes, or "ray" tasks (on the cluster at ``address``, with ``gpus`` GPUs per training
    step; dmptools.experiments.executors), which must see ``root`` at the same path. ``commit``:
    what the markers record as the code that ran (default: :func:`code_commit`).

    ``events(kind, step, **info)`` reports progress: "plan" (info: todo, reused), "start", "done"
    (seconds) and "failed" (error). A failed step stops the steps that read from it; the others
    finish, then ReproduceError names the failures.
    """
    from dmptools.experiments.steps import KINDS

    steps = order(steps)
    bad = sorted({s.kind for s in steps} - set(KINDS))
    if bad:
        raise ReproduceError(f"unknown step kind(s): {', '.join(bad)}")
    key = keys(steps)
    base = Path(root) / "steps"
    if base.is_symlink():  # every step folder below is removed and redone: never outside the output folder
        raise ReproduceError(f"{base} is a symbolic link: dmptools reproduce deletes and writes inside it, so it "
                             "must be a folder of its own")
    base.mkdir(parents=True, exist_ok=True)
    emit = events or (lambda *a, **k: None)
    results: dict[str, dict] = {}
    for s in steps:
        if not force and (r := finished(base / s.name, key[s.name])) is not None:
            results[s.name] = r
    todo = [s for s in steps if s.name not in results]
    chain = critical_chains(steps)
    emit("plan", None, todo=todo, reused=len(results))
    if not todo:
        return results
    failed: dict[str, str] = {}
    running: dict[Future, Step] = {}
    commit = code_commit() if commit is None else commit
    workers = max(1, min(jobs, len(todo)))
    try:
        pool = make_executor(executor, workers, threads, address, gpus)
    except (ValueError, ImportError) as e:
        raise ReproduceError(str(e)) from None
    try:
        while todo or running:
            ready = [s for s in todo if all(d in results or d in failed for d in s.deps)]
            # the longest chain of work first (a step's cost and that of the longest chain reading
            # from it): a shorter plan on few workers, datasets of long trainings before short steps
            for s in sorted(ready, key=lambda s: -chain[s.name]):
                todo.remove(s)
                if any(d in failed for d in s.deps):
                    failed[s.name] = "a step it reads from failed"
                    emit("failed", s, error=failed[s.name])
                    continue
                if len(running) >= workers:
                    todo.insert(0, s)
                    break
                config = _walk(s.config, lambda ref: str(base / ref[1:]))
                running[pool.submit(s.kind, config, str(base / s.name))] = s  # run_step empties the folder
                emit("start", s)
            if not running:
                continue
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for f in done:
                s = running.pop(f)
                try:
                    result, seconds = f.result()
                except Exception as e:  # reported with the step's name, others go on
                    failed[s.name] = f"{type(e).__name__}: {e}"
                    emit("failed", s, error=failed[s.name])
                    continue
                with atomic_file(base / s.name / MARKER) as fh:
                    fh.write(json.dumps({"key": key[s.name], "kind": s.kind, "config": s.config, "result": result,
                                         "result_sha256": result_digest(result), "seconds": round(seconds, 1),
                                         "commit": commit},
                                        indent=2).encode())
                results[s.name] = result
                emit("done", s, seconds=seconds)
    except BaseException:  # an error, Ctrl-C or SIGTERM: the steps running are not waited for
        pool.stop()
        raise
    pool.close()
    if failed:
        raise ReproduceError("; ".join(f"step {k} failed: {v}" for k, v in failed.items()))
    return results


def read_markers(root: str | os.PathLike, names: list[str]) -> dict[str, dict]:
    """The markers (step.json) of the finished steps among ``names``, each read once."""
    out = {}
    for n in dict.fromkeys(names):
        try:
            marker = json.loads((Path(root) / "steps" / n / MARKER).read_text())
        except (OSError, ValueError):
            continue
        if isinstance(marker, dict):
            out[n] = marker
    return out


def step_seconds(markers: dict[str, dict]) -> dict[str, float]:
    """The compute time each finished step took when it ran."""
    out = {}
    for n, m in markers.items():
        try:
            out[n] = float(m["seconds"])
        except (KeyError, TypeError, ValueError):
            pass
    return out


def step_commits(markers: dict[str, dict]) -> dict[str, list[str]]:
    """{commit: the finished steps it ran} ("unknown" where a marker records none: written before
    markers kept it, or outside a checkout)."""
    out: dict[str, list[str]] = {}
    for n, m in markers.items():
        out.setdefault(m.get("commit") or "unknown", []).append(n)
    return out
