"""The README's usage example runs and does what its comments say."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_example_runs():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks, "README has no python example"
    scope: dict = {}
    exec(compile(blocks[0], str(README), "exec"), scope)  # our own README
    assert scope["params"].shape == (1, 55)
    assert np.abs(scope["path"][0] - scope["demo"]).max() < 0.01
    assert scope["pred"].grad.shape == (1, 55)
    assert scope["y"].shape == (201, 2) and np.abs(scope["yd"][[0, -1]]).max() < 1e-9


def test_quick_start_is_what_ci_runs():
    """Command 1 installs (exactly the line .ci/run runs) and reproduces the demo; command 2 tests."""
    quick = README.read_text().split("## Quick start", 1)[1].split("\n## ", 1)[0]
    first, second = re.findall(r"```bash\n(.*?)```", quick, flags=re.S)[:2]
    ci = (README.parent / ".ci" / "run").read_text().splitlines()
    install = next(line for line in ci if "pip install" in line)
    assert first.strip().startswith(install + " && dmptools reproduce ")
    assert "torch==2.13.0" in install
    assert second.strip() == ci[-1].strip() == "python -m pytest"
