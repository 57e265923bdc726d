"""Type stubs of the compiled core (cpp/bindings/module.cpp). Arrays are C-contiguous float32 or
float64 (all of one call alike; lengths and offsets int64); B is the batch, P the parameter count,
d the dimensions, N the basis functions. Every function raises ValueError naming the array,
index and value it refuses. threads = 0 uses every core."""

from types import ModuleType
from typing import Literal, overload

import numpy as np
from numpy.typing import NDArray

Floats = NDArray[np.float32] | NDArray[np.float64]
Ints = NDArray[np.int64]

kernel_level: str
"""The instruction-set level of the module in use: baseline, x86-64-v2 ... v4, or native."""
LEVELS: tuple[str, ...]
ENV: str

def runnable() -> list[str]:
    """The levels built into this installation that this CPU runs, lowest first."""
def load(level: str | None = None) -> ModuleType:
    """The core module of level (default: $DMPTOOLS_KERNELS, else the highest runnable)."""
def cpu_levels() -> list[str]:
    """cpu_levels() -> [str]: the x86-64 levels (x86-64-v2 ... v4) this CPU runs."""

class Spec:
    """Constants shared by a DMP and a normalized AL-DMP, validated on construction."""

    n_dims: int
    def __init__(self, n_dims: int, centers: list[float], widths: list[float], alpha_z: float, beta_z: float,
                 alpha_x: float, scale_forcing: bool, rbf_cutoff: float) -> None: ...
    @property
    def n_basis(self) -> int: ...
    @property
    def dmp_n_params(self) -> int: ...
    @property
    def aldmp_n_params(self) -> int: ...
    @property
    def min_demo_samples(self) -> int:
        """Fewest samples of a demonstration dmp_fit accepts (tau above alpha_z dt / 4)."""

@overload
def dmp_rollout(spec: Spec, params: Floats, n_steps: int, dt: float, derivatives: Literal[False] = ...,
                threads: int = ...) -> Floats:
    """y (B, n_steps, d): the explicit Euler rollout (2.1)-(2.3) at t_i = i dt."""
@overload
def dmp_rollout(spec: Spec, params: Floats, n_steps: int, dt: float, derivatives: Literal[True],
                threads: int = ...) -> tuple[Floats, Floats, Floats]:
    """(y, dy/dt, d2y/dt2), each (B, n_steps, d)."""
def dmp_rollout_vjp(spec: Spec, params: Floats, dt: float, grad_y: Floats, threads: int = ...) -> Floats:
    """(B, P): sum_i grad_y[:, i] . dy_i / dparams: the weights by the discrete adjoint, the rest by
    forward sensitivities (2.46)-(2.58) (docs/math.md)."""
def dmp_trajectory_loss(spec: Spec, params: Floats, targets: Floats, lengths: Ints, dt: float,
                        with_grad: bool = ..., threads: int = ...) -> tuple[Floats, Floats]:
    """(loss (B,), grad (B, P)): the trajectory loss (2.36) and its gradient in one call."""
def aldmp_rollout(spec: Spec, params: Floats, grid: Floats, lengths: Ints, derivatives: bool = ...,
                  threads: int = ...) -> Floats | tuple[Floats, Floats, Floats]:
    """y (B, n, d), or (y, y', y''): the normalized AL-DMP rollout (2.17)-(2.19) on grids (B, n)."""
def aldmp_rollout_vjp(spec: Spec, params: Floats, grid: Floats, lengths: Ints, grad_y: Floats,
                      threads: int = ...) -> Floats:
    """(B, P): sum_i grad_y[:, i] . dy_i / dparams (2.62)-(2.73)."""
def aldmp_path_loss(spec: Spec, params: Floats, grid: Floats, lengths: Ints, targets: Floats,
                    with_grad: bool = ..., threads: int = ...) -> tuple[Floats, Floats]:
    """(loss (B,), grad (B, P)): the path loss (2.60) and its gradient on grids (B, n)."""
def aldmp_path_loss_shared(spec: Spec, params: Floats, basis_matrix: Floats, targets: Floats,
                           with_grad: bool = ..., threads: int = ...) -> tuple[Floats, Floats]:
    """(loss (B,), grad (B, P)): the path loss on one shared grid, as matrix products."""
def aldmp_basis_matrix(spec: Spec, grid: Floats) -> Floats:
    """A (n, N + 3) with y_l(s_i) = A[i] . [w_l, g_l, y0_l, y'0_l] for one grid (n,)."""
def dmp_fit(spec: Spec, demos: Floats, lengths: Ints, dt: float, ridge: float, goal_floor: float,
            trajectory_fit: bool = ..., threads: int = ...) -> Floats:
    """params (B, P) fitted to demonstrations (B, T, d) of at least Spec.min_demo_samples samples."""
def aldmp_fit(spec: Spec, paths: Floats, lengths: Ints, ridge: float, rel_tol: float, threads: int = ...
              ) -> tuple[Floats, Floats, Floats, Floats, Floats, Floats, Ints]:
    """(params, points, grid, dy, ddy, arc_length, lengths): normalized AL-DMPs from point sequences."""
def dtw_distances(a_points: NDArray[np.float64], a_offsets: Ints, b_points: NDArray[np.float64], b_offsets: Ints,
                  band: int = ..., norm: int = ..., threads: int = ...) -> NDArray[np.float64]:
    """(pairs,): DTW distance of each pair of ragged paths; norm 0: the accumulated cost D,
    1: D / (n + m), 2: D per cell of the warping path; band < 0: no Sakoe-Chiba band."""
def fma_peak(iterations: int, float32: bool = ...) -> float:
    """Runs iterations x fma_peak_chains independent vector FMAs of this level's register width
    (benchmarks time it for the FMA rate the core delivers now); returns their sum."""

fma_peak_chains: int
"""Vector FMAs per iteration of fma_peak."""
lanes_per_register: dict[str, int]
"""Lanes of one vector register at this level: {"float32": ..., "float64": ...}."""
