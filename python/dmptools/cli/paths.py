"""Option parsers. Path options: an empty ``--out ''`` names no file or folder (Typer would turn it
into the working folder, and a command would write there), so it is refused before any work."""

from __future__ import annotations

from pathlib import Path

import typer


def out_path(text: str) -> Path:
    """The ``parser`` of every ``--out`` option."""
    if isinstance(text, Path):  # a default given as a Path
        return text
    if not text.strip():
        raise typer.BadParameter("it is empty: name the file or folder to write")
    return Path(text)


def point(text: str) -> tuple[float, float]:
    """The ``parser`` of a ``D,H`` option (a target's distance and height, m); the values are
    checked by the settings that take them."""
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return float(parts[0]), float(parts[1])
    except ValueError:
        raise typer.BadParameter(f"expected DISTANCE,HEIGHT in metres, e.g. 3,1; got {text!r}") from None
