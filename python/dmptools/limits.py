"""Bounds on the sizes an option or a file declares, checked before anything is allocated: a
gigantic count or image fails with its value, the limit and the memory it would take, instead of a
MemoryError (or an OpenCV assertion) after the machine has tried."""

from __future__ import annotations

import os

MAX_SIDE = 8192  # px: the longest image side dmptools reads or makes (a 64-megapixel photograph)


def available_memory() -> int:
    """Bytes this process can still allocate without swapping: MemAvailable of /proc/meminfo
    (Linux), else the physical memory."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return 1 << 40


def human_bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    raise AssertionError


def check_memory(what: str, nbytes: float, error: type[Exception] = ValueError) -> None:
    """``error`` when ``what`` would take more than the memory available now."""
    limit = available_memory()
    if nbytes > limit:
        raise error(f"{what} would take about {human_bytes(nbytes)}, more than the {human_bytes(limit)} of memory "
                    "available")


def check_side(name: str, value: int, error: type[Exception] = ValueError, low: int = 1) -> int:
    """``value`` when it is a whole number of pixels from ``low`` to MAX_SIDE, else ``error``."""
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= MAX_SIDE:
        raise error(f"{name} must be a whole number of pixels from {low} to {MAX_SIDE:,}, got {value!r}")
    return value


def check_count(name: str, value: int, limit: int, error: type[Exception] = ValueError) -> int:
    """``value`` when it is a whole number from 1 to ``limit``, else ``error`` naming both."""
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= limit:
        raise error(f"{name} must be a whole number from 1 to {limit:,}, got {value!r}")
    return value
