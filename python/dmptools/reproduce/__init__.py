"""``dmptools reproduce``: the dissertation's experiments in one command, and a report.

``reproduce(out, scale, only)`` collects the steps of the chosen experiments (experiments.py),
runs those not yet finished under ``out/steps`` (runner.py) and writes ``out/report.md`` with each
experiment's table beside the dissertation's numbers and whether its ordering held.
"""

from __future__ import annotations

import fcntl
import json
import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

from dmptools.fileio import atomic_file, writable_dir
from dmptools.reproduce.experiments import EXPERIMENTS, SCALES, Section, default_amnist
from dmptools.reproduce.runner import ReproduceError, Step, run_plan, step_seconds

__all__ = ["EXPERIMENTS", "SCALES", "ReproduceError", "plan", "reproduce"]


def plan(scale: str = "demo", only: Sequence[str] = (), amnist: str | os.PathLike | None = None
         ) -> tuple[list[str], list[str], list[Step]]:
    """(experiments to run, experiments skipped with the reason, their steps) at ``scale``."""
    if scale not in SCALES:
        raise ReproduceError(f"unknown scale {scale!r}; choose demo, reduced or full")
    unknown = [e for e in only if e not in EXPERIMENTS]
    if unknown:
        raise ReproduceError(f"unknown experiment(s) {', '.join(unknown)}; choose from {', '.join(EXPERIMENTS)}")
    if amnist is not None and not (Path(amnist) / "images.npz").is_file():
        raise ReproduceError(f"--amnist {amnist} does not hold the a-MNIST files (images.npz, trajectories/)")
    ctx = {"amnist": Path(amnist).resolve() if amnist is not None else None}
    chosen, skipped, steps = [], [], []
    for name, e in EXPERIMENTS.items():
        if (only and name not in only) or (not only and scale not in e.scales):
            continue
        if scale not in e.scales:
            raise ReproduceError(f"{name} has no {scale} scale; it runs at "
                                 f"{', '.join(s for s in e.scales if s != 'test')}")
        if e.needs and ctx.get(e.needs) is None:
            skipped.append(f"{name}: needs --{e.needs} DIR")
            continue
        chosen.append(name)
        steps += e.steps(SCALES[scale], ctx)
    return chosen, skipped, steps


@contextmanager
def _locked(out: Path) -> Iterator[None]:
    """One reproduction per folder at a time."""
    with open(out / ".lock", "w") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ReproduceError(f"another reproduction is running in {out}") from None
        yield


def reproduce(out: str | os.PathLike, scale: str = "demo", only: Sequence[str] = (), jobs: int = 2,
              threads: int = 1, force: bool = False, amnist: str | os.PathLike | None = "auto",
              events: Callable[..., None] | None = None) -> Path:
    """Runs the experiments and writes ``out/report.md`` (and report.json); returns its path.
    ``amnist="auto"`` takes ``../shared/data/amnist`` when present, None leaves a-MNIST out."""
    if jobs < 1 or threads < 1:
        raise ReproduceError(f"jobs and threads must be >= 1, got {jobs} and {threads}")
    if amnist == "auto":
        amnist = default_amnist()
    chosen, skipped, steps = plan(scale, only, amnist)
    if not chosen:
        raise ReproduceError("nothing to run: " + "; ".join(skipped))
    out = writable_dir(out, ReproduceError)
    ctx = {"amnist": Path(amnist).resolve() if amnist is not None else None}
    with _locked(out):
        results = run_plan(steps, out, jobs=jobs, threads=threads, force=force, events=events)
        sections = {n: EXPERIMENTS[n].report(results, SCALES[scale], ctx) for n in chosen}
        seconds = step_seconds(out, [s.name for s in steps])
        text = report_md(scale, sections, skipped)
        with atomic_file(out / "report.md") as f:
            f.write(text.encode())
        summary = {"scale": scale, "experiments": {n: {"held": s.held, "claim": s.claim} for n, s in sections.items()},
                   "skipped": skipped, "step_seconds": seconds}
        with atomic_file(out / "report.json") as f:
            f.write((json.dumps(summary, indent=2) + "\n").encode())
    return out / "report.md"


def _verdict(s: Section) -> str:
    return {True: "held", False: "**did not hold**", None: "nothing to compare"}[s.held]


def report_md(scale: str, sections: dict[str, Section], skipped: list[str]) -> str:
    """The report: a summary line per experiment, then each experiment's section."""
    lines = [f"# dmptools reproduction ({scale} scale)", "",
             f"`dmptools reproduce --scale {scale}`; each table puts this run beside the dissertation's numbers.", "",
             "| experiment | the dissertation's ordering | result |", "|---|---|---|"]
    lines += [f"| [{EXPERIMENTS[n].title}](#{n}) | {s.claim} | {_verdict(s)} |" for n, s in sections.items()]
    if skipped:
        lines += ["", "Skipped: " + "; ".join(skipped) + "."]
    for n, s in sections.items():
        lines += ["", f'<a id="{n}"></a>', f"## {EXPERIMENTS[n].title}", "", s.markdown, "",
                  f"Ordering ({s.claim}): {_verdict(s)}."]
    lines += ["", "The compute time of every step is in report.json.", ""]
    return "\n".join(lines)
