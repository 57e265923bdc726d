"""Path options: an empty ``--out ''`` names no file or folder (Typer would turn it into the
working folder, and a command would write there), so it is refused before any work."""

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
