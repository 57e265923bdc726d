"""The dissertation's experiments, in one package, and ``dmptools reproduce``.

- configs.py: one frozen settings class per experiment, and the scales that fill them;
- published.py: the dissertation's numbers; verdicts.py: the checks of its claims;
- chapter2.py, realwriting.py, chapter3.py: each experiment's steps, cells, checks and report;
- throwing.py: chapter 3's experiments as functions writing a folder (``dmptools throw-rl``);
- steps.py: the kinds of step, runner.py: the runner that reuses finished steps;
- digest.py: a report's digest for docs/results.md, and the splice of a newer run into a report.

``reproduce(out, scale, only)`` collects the steps of the chosen experiments, runs those not yet
finished under ``out/steps`` and writes ``out/report.md`` (and report.json) with each experiment's
table beside the dissertation's numbers and the outcome of each check.
"""

from __future__ import annotations

_PUBLIC = ("EXPERIMENTS", "SCALES", "ReproduceError", "default_amnist", "plan", "reproduce", "settings")
__all__ = list(_PUBLIC)


def __getattr__(name: str):
    """The reproduction's names, imported on first use: the CLI reads configs without loading them."""
    if name in _PUBLIC:
        from dmptools.experiments import reproduction

        return getattr(reproduction, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
