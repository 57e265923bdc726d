"""The console entry point."""

from __future__ import annotations

import subprocess
import sys

from typer.testing import CliRunner

import dmptools
from dmptools.cli import app


def test_version_and_help():
    runner = CliRunner()
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0 and result.output.strip() == f"dmptools {dmptools.__version__}"
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0 and "movement primitives" in result.output


def test_info_lists_parameter_counts():
    result = CliRunner().invoke(app, ["info"])
    assert result.exit_code == 0
    assert "DMP: 55 parameters" in result.output and "ALDMP: 56 parameters" in result.output
    from dmptools import _core
    assert f"C++ kernels: {_core.kernel_level} (this CPU runs {', '.join(_core.runnable())}" in result.output
    assert "shipped model: natural-cimednet in " in result.output


def test_console_script_is_installed():
    out = subprocess.run([sys.executable, "-m", "dmptools.cli", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and dmptools.__version__ in out.stdout
