"""The compiled core (cpp/), loaded for the highest instruction-set level this CPU runs.

A portable build (the default) holds one extension module per level: ``_core_baseline`` (any
machine: x86-64 without extensions, or the architecture's own baseline) and, on x86-64,
``_core_x86_64_v2`` (SSE4.2), ``_core_x86_64_v3`` (AVX2, FMA) and ``_core_x86_64_v4`` (AVX-512).
The baseline module asks the CPU which levels it runs (cpuid) before any other module is
imported, so no module meets an instruction its CPU lacks. A native build
(``-C cmake.define.DMPTOOLS_NATIVE=ON``) holds ``_core_native`` alone, for the building machine.

``DMPTOOLS_KERNELS=<level>`` (e.g. ``x86-64-v2``) runs a lower level than the best, for
benchmarks and comparisons; :func:`load` gives any runnable level's module. The functions are
documented in ``_core.pyi``; ``kernel_level`` names the level in use.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
from types import ModuleType

LEVELS = ("baseline", "x86-64-v2", "x86-64-v3", "x86-64-v4")  # lowest first
ENV = "DMPTOOLS_KERNELS"


def _module_name(level: str) -> str:
    return "dmptools._core_" + level.replace("-", "_")


def _built(level: str) -> bool:
    return importlib.util.find_spec(_module_name(level)) is not None


def runnable() -> list[str]:
    """The levels built into this installation that this CPU runs, lowest first."""
    if _built("native"):
        return ["native"]
    if not _built("baseline"):
        raise ImportError("dmptools' compiled core is missing (no dmptools._core_baseline): reinstall with "
                          "`pip install .` from the source tree")
    cpu = set(importlib.import_module(_module_name("baseline")).cpu_levels())
    return ["baseline"] + [lv for lv in LEVELS[1:] if lv in cpu and _built(lv)]


def load(level: str | None = None) -> ModuleType:
    """The core module of ``level`` (default: $DMPTOOLS_KERNELS, else the highest runnable)."""
    levels = runnable()
    level = level or os.environ.get(ENV) or levels[-1]
    if level not in levels:
        raise ImportError(f"{ENV}={level}: this installation runs {', '.join(levels)} on this CPU")
    return importlib.import_module(_module_name(level))


_impl = load()
globals().update({k: v for k, v in vars(_impl).items() if not k.startswith("__")})
