"""Rich progress displays (Typer brings Rich): training epochs, job counts, reproduce plans, stages."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn


@contextmanager
def epoch_progress() -> Iterator:
    """Yields ``update(row, state)`` for ``dmptools.training.train``. The display starts with the
    first finished epoch (so errors found before the work print alone); only rank 0 shows it."""
    if int(os.environ.get("RANK", "0")) != 0:
        yield None
        return
    with ExitStack() as stack:
        shown: dict = {}

        def update(row: dict, state: dict) -> None:
            if not shown:
                columns = (TextColumn("epoch"), MofNCompleteColumn(), BarColumn(bar_width=20),
                           TextColumn("{task.fields[info]}"), TimeElapsedColumn(), TextColumn("ETA"),
                           TimeRemainingColumn())
                shown["bar"] = bar = stack.enter_context(Progress(*columns))
                shown["task"] = bar.add_task("train", total=state["epochs"], completed=row["epoch"] - 1, info="")
            info = (f"{row['phase']} {row['train_loss']:.4g} / val {row['val_loss']:.4g}, "
                    f"{row['val_error_px']:.3f} px")
            shown["bar"].update(shown["task"], completed=row["epoch"], info=info)

        yield update


@contextmanager
def count_progress(label: str) -> Iterator:
    """Yields ``update(done, total)`` for a transient bar over a count of jobs (RL sessions,
    augmentation runs)."""
    with Progress(transient=True) as bar:
        task = bar.add_task(label, total=None)
        yield lambda done, total: bar.update(task, completed=done, total=total)


@contextmanager
def plan_progress() -> Iterator:
    """Yields ``events(kind, step, **info)`` for ``dmptools.experiments.reproduce``: one bar over the whole
    plan (weighted by the steps' cost estimates), the steps running, elapsed time and ETA; a line
    per finished or failed step."""
    with ExitStack() as stack:
        state: dict = {"running": []}

        def events(kind: str, step, **info) -> None:
            if kind == "plan":
                todo = info["todo"]
                print(f"{info['reused']} finished steps reused, {len(todo)} to run", flush=True)
                if not todo:
                    return
                columns = (TextColumn("steps {task.fields[done]}/{task.fields[n]}"), BarColumn(bar_width=20),
                           TextColumn("running: {task.fields[running]}"), TimeElapsedColumn(), TextColumn("ETA"),
                           TimeRemainingColumn())
                state["bar"] = bar = stack.enter_context(Progress(*columns))
                state["task"] = bar.add_task("plan", total=sum(s.cost for s in todo), done=0, n=len(todo), running="")
                return
            bar, task = state["bar"], state["task"]
            if kind == "start":
                state["running"].append(step.name)
            else:
                if step.name in state["running"]:
                    state["running"].remove(step.name)
                bar.update(task, advance=step.cost, done=bar.tasks[0].fields["done"] + 1)
                bar.console.print(f"done: {step.name} ({info['seconds']:.0f} s)" if kind == "done"
                                  else f"failed: {step.name}: {info['error']}")
            bar.update(task, running=", ".join(state["running"]) or "-")

        yield events


@contextmanager
def stage_progress() -> Iterator:
    """Yields ``update(stage, done, total)`` for work in stages (drawing, fitting, writing): on a
    terminal one bar per stage with counts and times; otherwise (logs, CI) a line when a stage
    starts and one when it ends, with its duration."""
    import time

    from rich.console import Console

    console = Console(stderr=True)
    with ExitStack() as stack:
        started: dict = {}  # stage -> start time (no terminal) or task id (terminal)
        bar = None

        def update(stage: str, done: int, total: int) -> None:
            nonlocal bar
            if not console.is_terminal:
                if stage not in started:
                    started[stage] = time.perf_counter()
                    console.print(f"{stage}{f' {total}' if total > 1 else ''} ...", highlight=False)
                elif done >= total and started[stage] is not None:
                    console.print(f"{stage}: done in {time.perf_counter() - started[stage]:.1f} s", highlight=False)
                    started[stage] = None  # reported
                return
            if bar is None:
                columns = (TextColumn("{task.description:<9}"), BarColumn(bar_width=30), MofNCompleteColumn(),
                           TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn())
                bar = stack.enter_context(Progress(*columns, console=console))
            if stage not in started:
                started[stage] = bar.add_task(stage, total=total)
            bar.update(started[stage], completed=done, total=total)

        yield update
