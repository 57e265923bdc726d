"""The lint configured in pyproject.toml holds for the whole tree (run by the test command, so CI
enforces it)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_finds_nothing():
    ruff = shutil.which("ruff") or str(Path(sys.executable).parent / "ruff")
    if not Path(ruff).exists():
        pytest.skip("ruff is not installed (pip install '.[test]')")
    r = subprocess.run([ruff, "check", "python", "tests", "benchmarks", "scripts"], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def _imports(path: Path) -> set[str]:
    """The dmptools modules a file imports, at module level or inside functions."""
    import ast

    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("dmptools")}
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("dmptools"):
            out.add(node.module)
            out |= {f"{node.module}.{a.name}" for a in node.names}
    return out


def test_the_packages_are_layered_without_a_circle():
    """experiments/ and cli/ sit on top: nothing below imports them; evaluation/ reads runs through
    the run-directory format, not the training loop; the packages' import graph has no circle."""
    src = ROOT / "python" / "dmptools"
    package = lambda module: module.split(".")[1] if module.count(".") >= 1 else "dmptools"
    graph: dict[str, set[str]] = {}
    for f in src.rglob("*.py"):
        rel = f.relative_to(src.parent).with_suffix("")
        here = package(".".join(rel.parts))
        found = {package(m) for m in _imports(f)} - {here, "dmptools"}
        graph.setdefault(here, set()).update(p for p in found if (src / p).is_dir() or (src / f"{p}.py").exists())
        if here not in ("experiments", "cli", "__main__"):
            assert not found & {"experiments", "cli"}, f"{rel} imports {found & {'experiments', 'cli'}}"
        if here == "evaluation":
            assert not any(m.startswith("dmptools.training.loop") for m in _imports(f)), rel
    packages = {p for p in graph if (src / p).is_dir()}
    state: dict[str, int] = {}

    def visit(p: str, path: tuple[str, ...]) -> None:
        assert state.get(p) != 1, f"import circle: {' -> '.join(path + (p,))}"
        if state.get(p) == 2:
            return
        state[p] = 1
        for q in graph.get(p, set()) & packages:
            visit(q, path + (p,))
        state[p] = 2

    for p in packages:
        visit(p, ())
    assert {"experiments", "evaluation", "training", "throwing", "digits", "nets"} <= packages
