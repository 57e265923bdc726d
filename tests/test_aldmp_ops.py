"""Normalized AL-DMP rollout and path loss: exact gradients, per-sample and shared grids."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch.autograd import gradcheck

from conftest import assert_rows_close, random_aldmp_params, random_grids
from dmptools import ALDMP, ops

SPEC = ALDMP(n_dims=2, n_basis=6)
N_MAX = 80  # explicit Euler needs alpha_z * ds < 4 (< 2 without overshoot): keep grids fine
LENGTHS = torch.tensor([80, 64, 50])


@pytest.mark.parametrize("backend", ["cpp", "torch"])
@pytest.mark.parametrize("seed", [0, 1])
def test_rollout_gradcheck_per_sample_grid(backend, seed):
    p = random_aldmp_params(SPEC, 3, seed).requires_grad_()
    grid = random_grids(3, N_MAX, LENGTHS, seed)
    f = lambda q: ops.aldmp_rollout(q, grid, SPEC, LENGTHS, backend=backend)
    assert gradcheck(f, (p,), eps=1e-6, atol=1e-6, rtol=1e-5)


@pytest.mark.parametrize("backend", ["cpp", "torch"])
@pytest.mark.parametrize("seed", [0, 1])
def test_path_loss_gradcheck_uneven_lengths(backend, seed):
    p = random_aldmp_params(SPEC, 3, seed).requires_grad_()
    grid = random_grids(3, N_MAX, LENGTHS, seed)
    targets = 10 * torch.randn(3, N_MAX, 2, generator=torch.Generator().manual_seed(seed), dtype=torch.float64)
    f = lambda q: ops.aldmp_path_loss(q, targets, grid, SPEC, LENGTHS, reduction="none", backend=backend)
    assert gradcheck(f, (p,), eps=1e-6, atol=1e-6, rtol=1e-5)


@pytest.mark.parametrize("backend", ["cpp", "torch"])
def test_shared_grid_gradcheck(backend):
    p = random_aldmp_params(SPEC, 3, 4).requires_grad_()
    grid = random_grids(1, N_MAX, [N_MAX], 4)[0]
    targets = torch.randn(3, N_MAX, 2, dtype=torch.float64)
    f = lambda q: ops.aldmp_path_loss(q, targets, grid, SPEC, reduction="none", backend=backend)
    assert gradcheck(f, (p,), eps=1e-6, atol=1e-6, rtol=1e-5)


def _loss_grad(p, targets, grid, lengths, backend, spec=SPEC):
    q = p.clone().requires_grad_()
    loss = ops.aldmp_path_loss(q, targets, grid, spec, lengths, backend=backend)
    loss.backward()
    return loss.detach(), q.grad


def test_shared_grid_gemm_path_equals_per_sample_path():
    spec = ALDMP()  # 56 parameters
    n = 200
    p = random_aldmp_params(spec, 6, 9)
    grid = random_grids(1, n, [n], 9)[0]
    targets = 10 * torch.randn(6, n, 2, dtype=torch.float64)
    shared = _loss_grad(p, targets, grid, None, "cpp", spec)
    per_sample = _loss_grad(p, targets, grid.expand(6, n).contiguous(), torch.full((6,), n), "cpp", spec)
    torch.testing.assert_close(shared[0], per_sample[0], rtol=1e-10, atol=0)
    torch.testing.assert_close(shared[1], per_sample[1], rtol=1e-10, atol=1e-12)
    y_shared = ops.aldmp_rollout(p, grid, spec)
    y_loop = torch.from_numpy(spec.rollout(p.numpy(), grid.numpy()))
    torch.testing.assert_close(y_shared, y_loop, rtol=1e-10, atol=1e-9)


def test_cpp_matches_torch_float64_and_float32():
    spec = ALDMP()
    n = 150
    lengths = torch.tensor([150, 99, 60, 150])
    p = random_aldmp_params(spec, 4, 2)
    grid = random_grids(4, n, lengths, 2)
    targets = 10 * torch.randn(4, n, 2, dtype=torch.float64)
    ref = _loss_grad(p, targets, grid, lengths, "torch", spec)
    cpp = _loss_grad(p, targets, grid, lengths, "cpp", spec)
    torch.testing.assert_close(cpp[0], ref[0], rtol=1e-10, atol=0)
    torch.testing.assert_close(cpp[1], ref[1], rtol=1e-10, atol=1e-10 * ref[1].abs().max().item())
    for backend in ("cpp", "torch"):
        loss32, grad32 = _loss_grad(p.float(), targets.float(), grid.float(), lengths, backend, spec)
        assert grad32.dtype == torch.float32
        torch.testing.assert_close(loss32.double(), ref[0], rtol=1e-4, atol=0)
        assert_rows_close(grad32, ref[1], 1e-4)


def test_rollout_is_affine_in_parameters():
    """y(a p + b q) = a y(p) + b y(q) - (a + b - 1) y(0) on any fixed grid."""
    spec = ALDMP()
    grid = random_grids(1, 80, [80], 3)[0]
    p, q = random_aldmp_params(spec, 1, 1), random_aldmp_params(spec, 1, 2)
    y = lambda v: ops.aldmp_rollout(v, grid, spec, lengths=torch.tensor([80]))
    zero = torch.zeros_like(p)
    torch.testing.assert_close(y(2 * p - 0.5 * q), 2 * y(p) - 0.5 * y(q) - 0.5 * y(zero), rtol=1e-9, atol=1e-8)


def test_shared_grid_path_loss_can_be_minimised():
    """On a shared grid the path loss is quadratic: gradient descent reaches the target path."""
    spec = ALDMP()
    grid = torch.linspace(0, 1, 120, dtype=torch.float64)
    target_p = random_aldmp_params(spec, 2, 8)
    targets = ops.aldmp_rollout(target_p, grid, spec).detach()
    p = (target_p + 30 * torch.randn(2, spec.n_params, dtype=torch.float64)).requires_grad_()
    opt = torch.optim.Adam([p], lr=1.0)
    start = ops.aldmp_path_loss(p, targets, grid, spec).item()
    for _ in range(400):
        opt.zero_grad()
        loss = ops.aldmp_path_loss(p, targets, grid, spec)
        loss.backward()
        opt.step()
    assert loss.item() < 1e-3 * start


def test_many_groups_with_ragged_grids_match_torch():
    spec = ALDMP()
    n = 100
    gen = torch.Generator().manual_seed(5)
    lengths = torch.randint(50, n + 1, (37,), generator=gen)
    p = random_aldmp_params(spec, 37, 5)
    grid = random_grids(37, n, lengths, 5)
    targets = 10 * torch.randn(37, n, 2, generator=gen, dtype=torch.float64)
    ref = _loss_grad(p, targets, grid, lengths, "torch", spec)
    for dtype, tol in ((torch.float64, 1e-10), (torch.float32, 1e-4)):
        got = _loss_grad(p.to(dtype), targets.to(dtype), grid.to(dtype), lengths, "cpp", spec)
        torch.testing.assert_close(got[0].double(), ref[0], rtol=tol, atol=0)
        assert_rows_close(got[1], ref[1], tol)
    y_cpp = ops.aldmp_rollout(p, grid, spec, lengths, backend="cpp")
    y_torch = ops.aldmp_rollout(p, grid, spec, lengths, backend="torch")
    torch.testing.assert_close(y_cpp, y_torch, rtol=1e-10, atol=1e-9)
    assert (y_cpp[torch.arange(n)[None, :].expand(37, n) >= lengths[:, None]] == 0).all()  # padding stays 0


def test_rollout_derivatives_are_the_euler_increments():
    spec = ALDMP()
    lengths = torch.tensor([90, 70])
    grid = random_grids(2, 90, lengths, 1).numpy()
    p = random_aldmp_params(spec, 2, 1).numpy()
    y, dy, ddy = spec.rollout(p, grid, lengths.numpy(), derivatives=True)
    for b, n in enumerate(lengths.tolist()):
        ds = np.diff(grid[b, :n])[:, None]
        np.testing.assert_allclose(y[b, 1:n], y[b, : n - 1] + ds * dy[b, : n - 1], rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(dy[b, 1:n], dy[b, : n - 1] + ds * ddy[b, : n - 1], rtol=1e-12, atol=1e-7)
        np.testing.assert_array_equal(dy[b, 0], p[b, 54:56])


def test_grid_padding_content_is_ignored_by_both_backends():
    spec = ALDMP()
    lengths = torch.tensor([70, 55])
    p = random_aldmp_params(spec, 2, 3)
    grid = random_grids(2, 70, lengths, 3)
    targets = 10 * torch.randn(2, 70, 2, dtype=torch.float64)
    ref = _loss_grad(p, targets, grid, lengths, "cpp", spec)
    dirty_grid, dirty_targets = grid.clone(), targets.clone()
    dirty_grid[1, 55:] = float("nan")
    dirty_targets[1, 55:] = float("nan")
    for backend in ("cpp", "torch"):
        loss, grad = _loss_grad(p, dirty_targets, dirty_grid, lengths, backend, spec)
        torch.testing.assert_close(loss, ref[0], rtol=1e-10, atol=0)
        torch.testing.assert_close(grad, ref[1], rtol=1e-10, atol=1e-10 * ref[1].abs().max().item())


def test_lengths_one_and_two_and_repeated_grid_points():
    """Degenerate grids: a single point, two points, and zero steps (repeated s) inside a grid."""
    spec = ALDMP()
    lengths = torch.tensor([1, 2, 60])
    p = random_aldmp_params(spec, 3, 4)
    grid = random_grids(3, 60, [1, 2, 60], 4)
    grid[2, 20:23] = grid[2, 20]  # three equal values: two zero steps
    targets = 10 * torch.randn(3, 60, 2, dtype=torch.float64)
    ref = _loss_grad(p, targets, grid, lengths, "torch", spec)
    got = _loss_grad(p, targets, grid, lengths, "cpp", spec)
    torch.testing.assert_close(got[0], ref[0], rtol=1e-10, atol=0)
    torch.testing.assert_close(got[1], ref[1], rtol=1e-10, atol=1e-10 * ref[1].abs().max().item())
    # a one-point path is its start: only y0 gets a gradient, 1/2 |y0 - t0|^2
    q = p[:1].clone().requires_grad_()
    loss = ops.aldmp_path_loss(q, targets[:1], grid[:1], spec, lengths[:1])
    loss.backward()
    y0 = spec.layout["y0"]
    torch.testing.assert_close(loss, 0.5 * ((p[0, y0] - targets[0, 0]) ** 2).sum())
    assert q.grad[0, : y0.start].abs().max() == 0 and q.grad[0, y0.stop :].abs().max() == 0


@pytest.mark.parametrize("shared", [True, False])
@pytest.mark.parametrize("reduction", ["mean", "sum"])
def test_the_fused_reduction_equals_reducing_each_sample(reduction, shared):
    """The C++ path losses reduce inside their op: value and gradient equal those of the
    per-sample losses reduced by torch, to the last bit."""
    p = random_aldmp_params(SPEC, 3, 5)
    grid = random_grids(1, N_MAX, [N_MAX], 5)[0] if shared else random_grids(3, N_MAX, LENGTHS, 5)
    lengths = None if shared else LENGTHS
    targets = torch.randn(3, N_MAX, 2, generator=torch.Generator().manual_seed(6), dtype=torch.float64)
    reduce = torch.mean if reduction == "mean" else torch.sum
    q1, q2 = p.clone().requires_grad_(), p.clone().requires_grad_()
    fused = ops.aldmp_path_loss(q1, targets, grid, SPEC, lengths, reduction=reduction, backend="cpp")
    by_torch = reduce(ops.aldmp_path_loss(q2, targets, grid, SPEC, lengths, reduction="none", backend="cpp"))
    (2 * fused).backward()
    (2 * by_torch).backward()
    assert fused.shape == () and torch.equal(fused, by_torch)
    assert torch.equal(q1.grad, q2.grad)
    with pytest.raises(ValueError, match="reduction must be"):
        ops.aldmp_path_loss(p, targets, grid, SPEC, lengths, reduction="avg", backend="cpp")
