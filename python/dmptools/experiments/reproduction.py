"""``dmptools reproduce``: the registry of the experiments, the plan of their steps at a scale,
and the run that writes report.md and report.json."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path

from dmptools.experiments import chapter2, chapter3, pretrained, realwriting
from dmptools.experiments.configs import SCALES, Scale
from dmptools.experiments.digest import provenance
from dmptools.experiments.executors import check_executor
from dmptools.experiments.runner import (ReproduceError, Step, code_commit, read_markers, run_plan, step_commits,
                                         step_seconds)
from dmptools.experiments.sections import Experiment, Section
from dmptools.experiments.verdicts import HELD, NOTHING
from dmptools.fileio import folder_lock, output_dir, write_atomic

__all__ = ["EXPERIMENTS", "SCALES", "ReproduceError", "default_amnist", "plan", "reproduce", "settings"]

ALL = ("demo", "reduced", "full", "test")
CH2 = ("reduced", "full", "test")
EXPERIMENTS: dict[str, Experiment] = {e.name: e for e in [
    Experiment("table-2.1", "Table 2.1: robustness of the architectures to noise", CH2, chapter2.table_2_1_steps,
               chapter2.table_2_1_report),
    Experiment("table-2.2", "Table 2.2: parameter loss vs trajectory loss on s-MNIST", ALL, chapter2.table_2_2_steps,
               chapter2.table_2_2_report),
    Experiment("table-2.3", "Table 2.3: DMP and normalized AL-DMP losses, with and without time scaling", CH2,
               chapter2.table_2_3_steps, chapter2.table_2_3_report),
    Experiment("table-2.4", "Table 2.4: input images of every size, DMP trajectory loss", CH2,
               chapter2.table_2_4_steps, chapter2.table_2_4_report),
    Experiment("table-2.5", "Table 2.5: input images of every size, normalized AL-DMPs and time scaling", CH2,
               chapter2.table_2_5_steps, chapter2.table_2_5_report),
    Experiment("table-2.2-amnist", "Table 2.2 on a-MNIST, 2 x 2: split by source image or by copy, the people's "
               "timing or one common timing", ("reduced", "full"), chapter2.amnist_2x2_steps,
               chapter2.amnist_2x2_report, needs="amnist"),
    Experiment("amnist-transfer", "Real handwriting: networks trained on generated digits write held-out a-MNIST "
               "digits", ALL, realwriting.amnist_steps, realwriting.amnist_report, needs="amnist"),
    Experiment("natural-transfer", "Natural-handwriting digits: training that transfers to real handwriting",
               CH2, realwriting.natural_steps, realwriting.natural_report, needs="amnist"),
    Experiment("pretrained-model", "The shipped writing model: trained, measured and packaged", CH2,
               pretrained.pretrained_steps, pretrained.pretrained_report, needs="amnist"),
    Experiment("table-3.1", "Table 3.1: reproduction errors of the latent spaces", ALL, chapter3.table_3_1_steps,
               chapter3.table_3_1_report),
    Experiment("table-3.2", "Table 3.2: GPR throwing errors in the three spaces", ALL, chapter3.table_3_2_steps,
               chapter3.table_3_2_report),
    Experiment("fig-3.10", "Fig. 3.10: rollouts to the first hit in reinforcement learning", CH2,
               chapter3.fig_3_10_steps, chapter3.fig_3_10_report),
    Experiment("fig-3.14", "Fig. 3.14: incremental dataset augmentation for GPR", CH2, chapter3.fig_3_14_steps,
               chapter3.fig_3_14_report),
]}


def default_amnist() -> Path | None:
    """``../shared/data/amnist`` when it exists (where this project keeps the real digits)."""
    p = Path("..") / "shared" / "data" / "amnist"
    return p.resolve() if (p / "images.npz").is_file() else None


def settings(name: str, seeds: int | None = None) -> Scale:
    """The settings of scale ``name``, with ``seeds`` training seeds per cell where given."""
    if name not in SCALES:
        raise ReproduceError(f"unknown scale {name!r}; choose demo, reduced or full")
    try:
        return SCALES[name] if seeds is None else SCALES[name].with_seeds(seeds)
    except ValueError as e:
        raise ReproduceError(str(e)) from None


def plan(scale: str = "demo", only: Sequence[str] = (), amnist: str | os.PathLike | None = None,
         seeds: int | None = None) -> tuple[list[str], list[str], list[Step]]:
    """(experiments to run, experiments skipped with the reason, their steps) at a scale."""
    sc = settings(scale, seeds)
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
        steps += e.steps(sc, ctx)
    return chosen, skipped, steps


def reproduce(out: str | os.PathLike, scale: str = "demo", only: Sequence[str] = (), jobs: int = 2,
              threads: int = 1, force: bool = False, amnist: str | os.PathLike | None = "auto",
              events: Callable[..., None] | None = None, seeds: int | None = None, executor: str = "local",
              address: str | None = None, gpus: float = 0.0) -> Path:
    """Runs the experiments and writes ``out/report.md`` (and report.json); returns its path.
    ``amnist="auto"`` takes ``../shared/data/amnist`` when present, None leaves a-MNIST out;
    ``seeds``: training seeds per cell (default: the scale's); ``executor``, ``address``,
    ``gpus``: where the steps run (:func:`dmptools.experiments.runner.run_plan`)."""
    check_executor(executor, jobs, threads, address, gpus, ReproduceError)
    if amnist == "auto":
        amnist = default_amnist()
    chosen, skipped, steps = plan(scale, only, amnist, seeds)
    if not chosen:
        raise ReproduceError("nothing to run: " + "; ".join(skipped))
    with output_dir(out, ReproduceError) as out:
        sc = settings(scale, seeds)
        ctx = {"amnist": Path(amnist).resolve() if amnist is not None else None, "steps": out / "steps"}
        with folder_lock(out, "reproduction", ReproduceError):
            t0 = time.time()
            commit = code_commit()
            results = run_plan(steps, out, jobs=jobs, threads=threads, force=force, events=events, executor=executor,
                               address=address, gpus=gpus, commit=commit)
            sections = {n: EXPERIMENTS[n].report(results, sc, ctx) for n in chosen}
            markers = read_markers(out, [s.name for s in steps])
            seconds, commits = step_seconds(markers), step_commits(markers)
            text = report_md(scale, sections, skipped, seeds, commits)
            write_atomic(out / "report.md", text)
            experiments = {n: {"held": s.held, "claim": s.claim, "checks": [_plain(asdict(c)) for c in s.checks]}
                           for n, s in sections.items()}
            summary = {"scale": scale, "seeds": seeds, "commit": commit, "seeds_per_cell": _seeds_per_cell(sc),
                       "experiments": experiments, "skipped": skipped, "step_seconds": seconds,
                       "step_commits": commits,
                       "compute_hours": round(sum(seconds.values()) / 3600, 2),
                       "wall_seconds_this_call": round(time.time() - t0, 1)}
            write_atomic(out / "report.json", json.dumps(summary, indent=2) + "\n")
        return out / "report.md"


def verdict(held: bool | None, outcomes: Sequence[str]) -> str:
    """An experiment's result line: from whether it held (None: nothing to check) and the outcome
    of each of its checks (report.json has both)."""
    if held is None:
        return "nothing to check"
    if not outcomes:
        return HELD if held else "**did not hold**"
    judged = [o for o in outcomes if o != NOTHING]
    return HELD if held else f"**{sum(o == HELD for o in judged)} of {len(judged)} checks held**"


def _verdict(s: Section) -> str:
    return verdict(s.held, [c.outcome for c in s.checks])


def _seeds_per_cell(sc: Scale) -> dict[str, list[int]]:
    """The training seeds each seeded experiment ran at this scale."""
    return {"table-2.2": list(sc.table_2_2.seeds), "table-2.3": list(sc.table_2_3.seeds) if sc.table_2_3 else [],
            "table-2.2-amnist": list(sc.amnist_2x2.seeds), "chapter 3": list(sc.throwing_seeds),
            "fig-3.14": list(sc.fig_3_14_seeds)}


def _plain(check: dict) -> dict:
    """A check for JSON: a p-value that does not exist is null, not NaN."""
    return {k: (None if isinstance(v, float) and v != v else v) for k, v in check.items()}


def report_md(scale: str, sections: dict[str, Section], skipped: list[str], seeds: int | None = None,
              commits: dict[str, list[str]] | None = None) -> str:
    """The report: a summary line per experiment, then each experiment's section; ``commits``
    ({commit: steps}) says which code ran the steps."""
    command = f"dmptools reproduce --scale {scale}" + (f" --seeds {seeds}" if seeds else "")
    lines = [f"# dmptools reproduction ({scale} scale)", "",
             f"`{command}`; each table puts this run beside the dissertation's numbers. An ordering holds where "
             "a test across its replicates (training seeds; test items of one run, paired where they are the same; "
             "source images for copies of one image) gives p < 0.05; in the right order without that it is a "
             "tendency.", *(["", provenance(commits)] if commits else []), "",
             "| experiment | the dissertation's claim | result |", "|---|---|---|"]
    lines += [f"| [{EXPERIMENTS[n].title}](#{n}) | {s.claim} | {_verdict(s)} |" for n, s in sections.items()]
    if skipped:
        lines += ["", "Skipped: " + "; ".join(skipped) + "."]
    for n, s in sections.items():
        lines += ["", f'<a id="{n}"></a>', f"## {EXPERIMENTS[n].title}", "", s.markdown, "",
                  f"Result ({s.claim}): {_verdict(s)}."]
    lines += ["", "The compute time of every step is in report.json.", ""]
    return "\n".join(lines)
