"""PyTorch autograd ops and losses over the DMP / normalized AL-DMP integrators.

CPU float32/float64 tensors go through the C++ core (``backend="cpp"``); tensors on other
devices use the pure-torch implementation in :mod:`dmptools.torch_impl` (``backend="torch"``).
``backend="auto"`` picks between them. Both compute the same discrete maps and exact gradients.

What is kept between forward and backward, per sample:

* ``dmp_rollout`` / ``aldmp_rollout``: the parameters only; the backward re-integrates the state
  with its sensitivities and contracts them with dL/dy on the fly (no T x P Jacobian).
* ``dmp_trajectory_loss`` / ``aldmp_path_loss`` (C++): the gradient (P values), computed in the
  same pass as the loss.
* ``aldmp_path_loss`` on a shared grid: the gradient too; the C++ core computes it as two matrix
  products with the grid's (n, N + 3) affine map (pure torch: the map plus the residuals).

Targets are constants: targets that require grad are refused with an error.
"""

from __future__ import annotations

import functools

import numpy as np
import torch
from torch import nn
from torch.autograd.function import once_differentiable

from dmptools import _core
from dmptools import torch_impl as ti
from dmptools.arrays import as_lengths
from dmptools.primitives import ALDMP, DMP

_BACKENDS = ("auto", "cpp", "torch")


def _threads() -> int:
    return torch.get_num_threads()


def _np(t: torch.Tensor) -> np.ndarray:
    return t.detach().contiguous().numpy()


def _use_cpp(backend: str, *tensors: torch.Tensor) -> bool:
    if backend not in _BACKENDS:
        raise ValueError(f"backend must be one of {_BACKENDS}, got {backend!r}")
    cpu_float = all(t.device.type == "cpu" and t.dtype in (torch.float32, torch.float64) for t in tensors)
    if backend == "cpp" and not cpu_float:
        raise ValueError("backend='cpp' needs float32/float64 CPU tensors; use backend='torch' or 'auto'")
    return backend == "cpp" or (backend == "auto" and cpu_float)


def _check_params(params: torch.Tensor, n_params: int) -> None:
    if not isinstance(params, torch.Tensor):
        raise TypeError(f"params must be a torch.Tensor, got {type(params).__name__}")
    if params.ndim != 2 or params.shape[1] != n_params:
        raise ValueError(f"params must have shape (batch, {n_params}), got {tuple(params.shape)}")
    if params.shape[0] == 0:
        raise ValueError("empty batch: params has 0 rows")
    if not params.dtype.is_floating_point:
        raise TypeError(f"params must be a floating-point tensor, got {params.dtype}")


def _check_values_torch(params: torch.Tensor, tau_index: int | None = None, name: str = "params") -> None:
    """Value checks for the pure-torch path (the C++ core does its own)."""
    if not torch.isfinite(params).all():
        bad = (~torch.isfinite(params)).nonzero()[0].tolist()
        raise ValueError(f"{name}[{bad[0]}, {bad[1]}] = {params[bad[0], bad[1]].item()}: values must be finite")
    if tau_index is not None and not (params[:, tau_index] > 0).all():
        b = int((params[:, tau_index] <= 0).nonzero()[0])
        raise ValueError(f"tau must be positive, got params[{b}, {tau_index}] = {params[b, tau_index].item()}")


def _check_diverged(values: torch.Tensor, params: torch.Tensor, spec: DMP, n_steps: int) -> None:
    """Finite inputs (checked before) and a non-finite rollout or loss: the explicit Euler
    integration diverged, an error naming the sample, as :meth:`DMP.rollout` raises."""
    with torch.no_grad():
        if values.device.type == "cpu":  # numpy: a few microseconds, a tenth of torch's
            ok = np.isfinite(values.detach().reshape(values.shape[0], -1).numpy()).all(1)
        else:
            ok = torch.isfinite(values.reshape(values.shape[0], -1)).all(1).cpu().numpy()
        if not ok.all():
            b = int(np.flatnonzero(~ok)[0])
            raise spec.diverged(b, float(params[b, spec.tau_index]), n_steps)


def _lengths(lengths, batch: int, t_max: int) -> torch.Tensor:
    """Lengths (B,) as a CPU int64 tensor, by the rules of :func:`dmptools.arrays.as_lengths`."""
    if isinstance(lengths, torch.Tensor):
        lengths = lengths.detach().cpu().numpy()
    return torch.from_numpy(as_lengths(lengths, batch, t_max))


_HALF = (torch.float16, torch.bfloat16)


def _float32_for_half(cast_back: bool):
    """Runs the op in float32 when params are float16 / bfloat16: the integrators are not accurate
    in half precision (a rollout drifts by pixels, gradients overflow). Rollouts are cast back to
    the params' dtype (``cast_back``); losses stay float32, as mixed-precision training keeps them
    (a float16 loss overflows above 65504). Gradients reach the params in their own dtype."""
    def decorate(op):
        @functools.wraps(op)
        def wrapper(params, *args, **kwargs):
            if isinstance(params, torch.Tensor) and params.dtype in _HALF:
                out = op(params.float(), *args, **kwargs)
                return out.to(params.dtype) if cast_back else out
            return op(params, *args, **kwargs)
        return wrapper
    return decorate


def _check_finite_targets(targets: torch.Tensor, lengths: torch.Tensor, name: str = "targets") -> None:
    """Finite values within each sample's length (the torch path; the C++ core checks its own)."""
    valid = _mask(lengths, targets.shape[1], targets).bool()
    if not torch.isfinite(targets[valid]).all():
        b, i, k = (~torch.isfinite(targets) & valid[:, :, None]).nonzero()[0].tolist()
        raise ValueError(f"{name}[{b}, {i}, {k}] = {targets[b, i, k].item()}: values must be finite")


def _check_not_differentiable(t: torch.Tensor, name: str) -> None:
    if isinstance(t, torch.Tensor) and t.requires_grad:
        raise ValueError(f"{name} must not require grad: the ops treat it as a constant; pass {name}.detach()")


def _check_targets(targets: torch.Tensor, batch: int, n_dims: int, name: str = "targets") -> None:
    if not isinstance(targets, torch.Tensor):
        raise TypeError(f"{name} must be a torch.Tensor, got {type(targets).__name__}")
    _check_not_differentiable(targets, name)
    if targets.ndim != 3 or targets.shape[0] != batch or targets.shape[2] != n_dims:
        raise ValueError(f"{name} must have shape ({batch}, T, {n_dims}), got {tuple(targets.shape)}")


def _check_reduction(reduction: str) -> None:
    if reduction not in ("mean", "sum", "none"):
        raise ValueError(f"reduction must be 'mean', 'sum' or 'none', got {reduction!r}")


def _reduce(losses: torch.Tensor, reduction: str) -> torch.Tensor:
    _check_reduction(reduction)
    if reduction == "mean":
        return losses.mean()
    return losses.sum() if reduction == "sum" else losses


def _masked_half_mse(y: torch.Tensor, targets: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
    """1 / (2 T_b) sum_{i < T_b} |y_i - target_i|^2 per sample; padding (whatever it holds) is ignored."""
    mask = torch.arange(y.shape[1], device=y.device)[None, :, None] < lengths.to(y.device)[:, None, None]
    r = torch.where(mask, y - targets, torch.zeros((), dtype=y.dtype, device=y.device))
    return 0.5 * (r**2).sum((1, 2)) / lengths.to(y.device, y.dtype)


class _FusedLoss(torch.autograd.Function):
    """Base of the fused C++ losses: the forward computes E_b and dE_b/dparams in one pass, keeps
    only the gradient and reduces over b itself (a graph node of its own would cost more than the
    reduction at small batches); the backward scales the gradient by dL/dE_b."""

    @staticmethod
    def _keep(ctx, loss_and_grad, n_inputs: int, reduction: str, diverged=None) -> torch.Tensor:
        """``diverged(b)``, if given, is the error for a non-finite loss of sample b."""
        loss, grad = loss_and_grad
        if diverged is not None and not np.isfinite(loss).all():
            raise diverged(int(np.flatnonzero(~np.isfinite(loss))[0]))
        ctx.save_for_backward(torch.from_numpy(grad))
        ctx.n_inputs, ctx.reduction = n_inputs, reduction
        return _reduce(torch.from_numpy(loss), reduction)

    @staticmethod
    @once_differentiable
    def backward(ctx, grad_out):
        (grad,) = ctx.saved_tensors
        if ctx.reduction == "none":
            g = grad_out[:, None] * grad
        else:  # dL/dE_b is the same for every b: grad_out, over B for the mean
            g = grad * (grad_out / grad.shape[0] if ctx.reduction == "mean" else grad_out)
        return (g,) + (None,) * (ctx.n_inputs - 1)


# ---------------------------------------------------------------- DMP ---------------------------


class _DMPRolloutCpp(torch.autograd.Function):
    @staticmethod
    def forward(ctx, params, spec, n_steps):
        ctx.spec = spec
        ctx.save_for_backward(params)
        return torch.from_numpy(_core.dmp_rollout(spec.core, _np(params), n_steps, spec.dt, False, _threads()))

    @staticmethod
    @once_differentiable
    def backward(ctx, grad_y):
        (params,) = ctx.saved_tensors
        g = _core.dmp_rollout_vjp(ctx.spec.core, _np(params), ctx.spec.dt, _np(grad_y.to(params.dtype)), _threads())
        return torch.from_numpy(g), None, None


class _DMPRolloutTorch(torch.autograd.Function):
    @staticmethod
    def forward(ctx, params, spec, n_steps):
        ctx.spec = spec
        ctx.save_for_backward(params)
        return ti.dmp_rollout(spec, params, n_steps)

    @staticmethod
    @once_differentiable
    def backward(ctx, grad_y):
        (params,) = ctx.saved_tensors
        return ti.dmp_rollout_vjp(ctx.spec, params, grad_y), None, None


class _DMPTrajectoryLossCpp(_FusedLoss):
    @staticmethod
    def forward(ctx, params, targets, lengths, spec, reduction):
        return _FusedLoss._keep(ctx, _core.dmp_trajectory_loss(
            spec.core, _np(params), _np(targets), _np(lengths), spec.dt, True, _threads()), 5, reduction,
            lambda b: spec.diverged(b, float(params[b, spec.tau_index]), targets.shape[1]))


@_float32_for_half(cast_back=True)
def dmp_rollout(params: torch.Tensor, spec: DMP, n_steps: int, backend: str = "auto") -> torch.Tensor:
    """Differentiable DMP rollout: params (B, P) -> positions (B, n_steps, d) at t_i = i * spec.dt."""
    _check_params(params, spec.n_params)
    if not isinstance(n_steps, (int, np.integer)) or n_steps < 1:
        raise ValueError(f"n_steps must be an integer >= 1, got {n_steps!r}")
    if _use_cpp(backend, params):
        y = _DMPRolloutCpp.apply(params, spec, int(n_steps))
    else:
        _check_values_torch(params, spec.tau_index)
        y = _DMPRolloutTorch.apply(params, spec, int(n_steps))
    _check_diverged(y, params, spec, int(n_steps))
    return y


@_float32_for_half(cast_back=False)
def dmp_trajectory_loss(
    params: torch.Tensor, targets: torch.Tensor, spec: DMP, lengths=None, reduction: str = "mean",
    backend: str = "auto",
) -> torch.Tensor:
    """Trajectory loss (2.36): E_b = 1 / (2 T_b) sum_{i < T_b} |y_i - target_i|^2, reduced over b.

    params (B, P); targets (B, T_max, d) sampled every spec.dt, zero-padded past lengths (B,).
    The C++ path computes the loss and its gradient (2.37) in one fused pass.
    """
    _check_params(params, spec.n_params)
    _check_targets(targets, params.shape[0], spec.n_dims)
    targets = targets.to(params.dtype)
    lengths = _lengths(lengths, params.shape[0], targets.shape[1])
    _check_reduction(reduction)
    if _use_cpp(backend, params, targets):  # reduces and checks divergence in the fused op
        return _DMPTrajectoryLossCpp.apply(params, targets, lengths, spec, reduction)
    _check_values_torch(params, spec.tau_index)
    _check_finite_targets(targets, lengths)
    y = _DMPRolloutTorch.apply(params, spec, targets.shape[1])
    losses = _masked_half_mse(y, targets, lengths)
    _check_diverged(losses, params, spec, targets.shape[1])
    return _reduce(losses, reduction)


# ---------------------------------------------------------------- AL-DMP ------------------------


class _ALDMPRolloutCpp(torch.autograd.Function):
    @staticmethod
    def forward(ctx, params, grid, lengths, spec):
        ctx.spec = spec
        ctx.save_for_backward(params, grid, lengths)
        y = _core.aldmp_rollout(spec.core, _np(params), _np(grid), _np(lengths), False, _threads())
        return torch.from_numpy(y)

    @staticmethod
    @once_differentiable
    def backward(ctx, grad_y):
        params, grid, lengths = ctx.saved_tensors
        g = _core.aldmp_rollout_vjp(ctx.spec.core, _np(params), _np(grid), _np(lengths),
                                    _np(grad_y.to(params.dtype)), _threads())
        return torch.from_numpy(g), None, None, None


def _hold_last(grid: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
    """The grid with its padding replaced by the last valid value: zero steps past a length."""
    last = grid.gather(1, (lengths.to(grid.device) - 1)[:, None])
    return torch.where(_mask(lengths, grid.shape[1], grid).bool(), grid, last)


class _ALDMPRolloutTorch(torch.autograd.Function):
    @staticmethod
    def forward(ctx, params, grid, lengths, spec):
        ctx.spec = spec
        grid = _hold_last(grid, lengths)
        ctx.save_for_backward(params, grid, lengths)
        y = ti.aldmp_rollout(spec, params, grid)
        return y * _mask(lengths, grid.shape[1], y)[:, :, None]

    @staticmethod
    @once_differentiable
    def backward(ctx, grad_y):
        params, grid, lengths = ctx.saved_tensors
        grad_y = torch.where(_mask(lengths, grid.shape[1], grad_y)[:, :, None].bool(), grad_y,
                             torch.zeros((), dtype=grad_y.dtype, device=grad_y.device))
        return ti.aldmp_rollout_vjp(ctx.spec, params, grid, grad_y), None, None, None


class _ALDMPPathLossCpp(_FusedLoss):
    @staticmethod
    def forward(ctx, params, grid, lengths, targets, spec, reduction):
        return _FusedLoss._keep(ctx, _core.aldmp_path_loss(
            spec.core, _np(params), _np(grid), _np(lengths), _np(targets), True, _threads()), 6, reduction)


class _ALDMPPathLossSharedCpp(_FusedLoss):
    @staticmethod
    def forward(ctx, params, basis_matrix, targets, spec, reduction):
        return _FusedLoss._keep(ctx, _core.aldmp_path_loss_shared(
            spec.core, _np(params), _np(basis_matrix), _np(targets), True, _threads()), 5, reduction)


def _mask(lengths: torch.Tensor, n: int, like: torch.Tensor) -> torch.Tensor:
    return (torch.arange(n, device=like.device)[None, :] < lengths.to(like.device)[:, None]).to(like.dtype)


def _check_grid_torch(grid: torch.Tensor, lengths: torch.Tensor) -> None:
    mask = _mask(lengths, grid.shape[1], grid).bool()
    if not torch.isfinite(grid[mask]).all():
        raise ValueError("grid values must be finite")
    if (grid[:, 0] != 0).any():
        b = int((grid[:, 0] != 0).nonzero()[0])
        raise ValueError(f"grid[{b}, 0] = {grid[b, 0].item()}: a normalized arc-length grid starts at 0")
    steps = (grid[:, 1:] - grid[:, :-1]) * mask[:, 1:]
    if (steps < 0).any():
        b, i = (steps < 0).nonzero()[0].tolist()
        raise ValueError(f"grid[{b}] decreases at index {i + 1}: the grid must be non-decreasing")


@functools.lru_cache(maxsize=32)
def _cached_basis_matrix(spec: ALDMP, grid_bytes: bytes, dtype: np.dtype) -> torch.Tensor:
    return torch.from_numpy(_core.aldmp_basis_matrix(spec.core, np.frombuffer(grid_bytes, dtype=dtype).copy()))


def aldmp_basis_matrix(grid: torch.Tensor, spec: ALDMP, backend: str = "auto") -> torch.Tensor:
    """A (n, N + 3) for one grid (n,): y_l(s_i) = A[i] . [w_l, g_l, y0_l, y'0_l] (no gradient)."""
    return _basis_matrix(grid, spec, backend).clone()


def _basis_matrix(grid: torch.Tensor, spec: ALDMP, backend: str) -> torch.Tensor:
    """As aldmp_basis_matrix, but the C++ path returns a cached tensor (training reuses one grid
    every step): callers must not modify it."""
    if grid.ndim != 1:
        raise ValueError(f"grid must have shape (n,), got {tuple(grid.shape)}")
    if _use_cpp(backend, grid):
        g = _np(grid)
        return _cached_basis_matrix(spec, g.tobytes(), g.dtype)
    _check_grid_torch(grid[None], torch.tensor([grid.shape[0]]))
    return ti.aldmp_unit_responses(spec, grid[None])[0]


def _shared_grid_rollout(params: torch.Tensor, grid: torch.Tensor, spec: ALDMP, backend: str) -> torch.Tensor:
    A = _basis_matrix(grid.to(params.dtype), spec, backend).to(params.device)
    return torch.einsum("nk,bkd->bnd", A, ti.aldmp_stack_params(spec, params))  # one GEMM


def _grid_batch(grid: torch.Tensor, params: torch.Tensor, lengths):
    if grid.ndim != 2 or grid.shape[0] != params.shape[0]:
        raise ValueError(f"grid must have shape (n,) or ({params.shape[0]}, n), got {tuple(grid.shape)}")
    return grid.to(params.dtype).contiguous(), _lengths(lengths, params.shape[0], grid.shape[1])


@_float32_for_half(cast_back=True)
def aldmp_rollout(params: torch.Tensor, grid: torch.Tensor, spec: ALDMP, lengths=None,
                  backend: str = "auto") -> torch.Tensor:
    """Differentiable normalized AL-DMP rollout: params (B, P) -> path (B, n, d).

    ``grid`` holds normalized arc length: (n,) shared by the batch (an affine map, evaluated as one
    GEMM), or (B, n) per sample with ``lengths`` (rows past a length are 0).
    """
    _check_params(params, spec.n_params)
    grid = torch.as_tensor(grid)
    _check_not_differentiable(grid, "grid")
    if grid.ndim == 1 and lengths is None:
        _check_values_torch(params)
        return _shared_grid_rollout(params, grid, spec, backend)
    if grid.ndim == 1:
        grid = grid.expand(params.shape[0], -1)
    grid, lengths = _grid_batch(grid, params, lengths)
    if _use_cpp(backend, params, grid):
        return _ALDMPRolloutCpp.apply(params, grid, lengths, spec)
    _check_values_torch(params)
    _check_grid_torch(grid, lengths)
    return _ALDMPRolloutTorch.apply(params, grid, lengths, spec)


@_float32_for_half(cast_back=False)
def aldmp_path_loss(params: torch.Tensor, targets: torch.Tensor, grid: torch.Tensor, spec: ALDMP,
                    lengths=None, reduction: str = "mean", backend: str = "auto") -> torch.Tensor:
    """Path loss (2.60): E_b = 1 / (2 n_b) sum_{i < n_b} |y(s_i) - target_i|^2, reduced over b.

    targets (B, n, d) are given at the normalized arc lengths ``grid``: (n,) shared by the batch
    (GEMM path) or (B, n) per sample with ``lengths`` (fused C++ loss with gradient (2.61)).
    """
    _check_params(params, spec.n_params)
    _check_targets(targets, params.shape[0], spec.n_dims)
    _check_not_differentiable(grid, "grid")
    _check_reduction(reduction)
    grid = torch.as_tensor(grid)
    if grid.numel() == 0:
        raise ValueError(f"grid is empty (shape {tuple(grid.shape)}): the path loss needs at least one point")
    targets = targets.to(params.dtype)
    if grid.ndim == 1 and lengths is None:
        if grid.shape[0] != targets.shape[1]:
            raise ValueError(f"grid has {grid.shape[0]} points but targets have {targets.shape[1]}")
        if _use_cpp(backend, params, targets):
            A = _basis_matrix(grid.to(params.dtype), spec, backend)
            return _ALDMPPathLossSharedCpp.apply(params, A, targets, spec, reduction)
        else:
            _check_finite_targets(targets, torch.full((targets.shape[0],), targets.shape[1]))
            y = aldmp_rollout(params, grid, spec, backend=backend)
            losses = 0.5 * ((y - targets) ** 2).sum((1, 2)) / grid.shape[0]
        return _reduce(losses, reduction)
    if grid.ndim == 1:
        grid = grid.expand(params.shape[0], -1)
    grid, lengths = _grid_batch(grid, params, lengths)
    if targets.shape[1] != grid.shape[1]:
        raise ValueError(f"targets have {targets.shape[1]} points per sample but grid has {grid.shape[1]}")
    if _use_cpp(backend, params, grid, targets):
        return _ALDMPPathLossCpp.apply(params, grid, lengths, targets, spec, reduction)
    else:
        _check_finite_targets(targets, lengths)
        y = aldmp_rollout(params, grid, spec, lengths=lengths, backend="torch")
        losses = _masked_half_mse(y, targets, lengths)
    return _reduce(losses, reduction)


# ---------------------------------------------------------------- losses ------------------------


def parameter_loss(params: torch.Tensor, target_params: torch.Tensor, reduction: str = "mean") -> torch.Tensor:
    """E_p = 1/2 |params - target_params|^2 per sample (2.35, 2.59), reduced over the batch. A NaN
    in, a NaN loss out would go unnoticed: non-finite values and an empty batch are errors."""
    if params.ndim != 2 or params.shape != target_params.shape:
        raise ValueError(f"params {tuple(params.shape)} and target_params {tuple(target_params.shape)} must be "
                         "(batch, P) of one shape")
    _check_params(params, params.shape[1])
    with torch.no_grad():
        _check_values_torch(params)
        _check_values_torch(target_params, name="target_params")
    return _reduce(0.5 * ((params - target_params) ** 2).sum(1), reduction)


class _ParameterLoss(nn.Module):
    def __init__(self, spec, reduction: str = "mean"):
        super().__init__()
        self.spec, self.reduction = spec, reduction

    def forward(self, params: torch.Tensor, target_params: torch.Tensor) -> torch.Tensor:
        _check_params(params, self.spec.n_params)
        _check_params(target_params, self.spec.n_params)
        return parameter_loss(params, target_params, self.reduction)


class DMPParameterLoss(_ParameterLoss):
    """(2.35): half squared distance between predicted and target DMP parameters (B, P)."""


class ALDMPParameterLoss(_ParameterLoss):
    """(2.59): half squared distance between predicted and target normalized AL-DMP parameters."""


class DMPTrajectoryLoss(nn.Module):
    """(2.36): distance between the trajectory a DMP integrates to and the target trajectory.

    forward(params (B, P), targets (B, T_max, d), lengths (B,) or None) -> loss.
    """

    def __init__(self, spec: DMP, reduction: str = "mean", backend: str = "auto"):
        super().__init__()
        self.spec, self.reduction, self.backend = spec, reduction, backend

    def forward(self, params: torch.Tensor, targets: torch.Tensor, lengths=None) -> torch.Tensor:
        return dmp_trajectory_loss(params, targets, self.spec, lengths, self.reduction, self.backend)


class ALDMPPathLoss(nn.Module):
    """(2.60): distance between the path a normalized AL-DMP integrates to and the target path.

    forward(params (B, P), targets (B, n, d), grid (n,) or (B, n), lengths (B,) or None) -> loss.
    """

    def __init__(self, spec: ALDMP, reduction: str = "mean", backend: str = "auto"):
        super().__init__()
        self.spec, self.reduction, self.backend = spec, reduction, backend

    def forward(self, params: torch.Tensor, targets: torch.Tensor, grid: torch.Tensor, lengths=None) -> torch.Tensor:
        return aldmp_path_loss(params, targets, grid, self.spec, lengths, self.reduction, self.backend)
