"""dmptools: differentiable DMP and normalized AL-DMP integrators for learning movement primitives.

The C++ core (``dmptools._core``) integrates DMPs and normalized AL-DMPs with their exact
parameter sensitivities; :mod:`dmptools.ops` wraps it as PyTorch autograd functions and losses;
:class:`DMP` and :class:`ALDMP` hold the constants and parameter layouts (see
:mod:`dmptools.primitives` for the notation table).
"""

from importlib.metadata import PackageNotFoundError, version

from dmptools.primitives import ALDMP, DMP, ALDMPFit

try:
    __version__ = version("dmptools")  # one source: pyproject.toml
except PackageNotFoundError:  # a source tree that is not installed
    __version__ = "0+unknown"

__all__ = ["DMP", "ALDMP", "ALDMPFit", "__version__"]
