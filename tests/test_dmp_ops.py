"""DMP rollout and trajectory loss: exact gradients, C++ against pure torch against autograd."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch.autograd import gradcheck

from conftest import assert_rows_close, random_dmp_params
from dmptools import DMP, _core, ops
from dmptools import torch_impl as ti

T = 40  # short rollouts keep gradcheck fast; the maths does not depend on T


def small_spec(scale_forcing: bool) -> DMP:
    return DMP(n_dims=2, n_basis=6, dt=0.02, scale_forcing=scale_forcing)


@pytest.mark.parametrize("backend", ["cpp", "torch"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rollout_gradcheck(backend, seed, scale_forcing):
    spec = small_spec(scale_forcing)
    p = random_dmp_params(spec, 3, T, seed).requires_grad_()
    assert gradcheck(lambda q: ops.dmp_rollout(q, spec, T, backend=backend), (p,), eps=1e-6, atol=1e-6, rtol=1e-5)


@pytest.mark.parametrize("backend", ["cpp", "torch"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_trajectory_loss_gradcheck_uneven_lengths(backend, seed, scale_forcing):
    spec = small_spec(scale_forcing)
    p = random_dmp_params(spec, 4, T, seed).requires_grad_()
    gen = torch.Generator().manual_seed(100 + seed)
    targets = 10 * torch.randn(4, T, 2, generator=gen, dtype=torch.float64)
    lengths = torch.tensor([T, 31, 17, 5])
    f = lambda q: ops.dmp_trajectory_loss(q, targets, spec, lengths, reduction="none", backend=backend)
    assert gradcheck(f, (p,), eps=1e-6, atol=1e-6, rtol=1e-5)


def test_gradcheck_tau_alone(scale_forcing):
    """tau is the hardest parameter (2.53)-(2.58): check its column on its own, tightly."""
    spec = small_spec(scale_forcing)
    p = random_dmp_params(spec, 2, T, 7)
    tau_i = spec.n_dims * spec.n_basis
    targets = torch.randn(2, T, 2, dtype=torch.float64)

    def f(tau):
        q = torch.cat([p[:, :tau_i], tau, p[:, tau_i + 1 :]], 1)
        return ops.dmp_trajectory_loss(q, targets, spec, reduction="none")

    assert gradcheck(f, (p[:, tau_i : tau_i + 1].clone().requires_grad_(),), eps=1e-7, atol=1e-7, rtol=1e-6)


def _loss_and_grad(spec, p, targets, lengths, backend):
    q = p.clone().requires_grad_()
    loss = ops.dmp_trajectory_loss(q, targets, spec, lengths, backend=backend)
    loss.backward()
    return loss.detach(), q.grad


def _autograd_reference(spec, p, targets, lengths):
    q = p.clone().requires_grad_()
    y = ti.dmp_rollout_autograd(spec, q, targets.shape[1])
    loss = ops._masked_half_mse(y, targets, lengths).mean()
    loss.backward()
    return loss.detach(), q.grad


@pytest.mark.parametrize("seed", [0, 1])
def test_cpp_matches_torch_and_autograd_float64(seed, scale_forcing):
    spec = DMP(scale_forcing=scale_forcing)  # full size: 55 parameters
    n = 301
    p = random_dmp_params(spec, 5, n, seed)
    targets = 10 * torch.randn(5, n, 2, generator=torch.Generator().manual_seed(seed), dtype=torch.float64)
    lengths = torch.tensor([301, 250, 120, 301, 2])
    ref = _autograd_reference(spec, p, targets, lengths)
    for backend in ("cpp", "torch"):
        loss, grad = _loss_and_grad(spec, p, targets, lengths, backend)
        torch.testing.assert_close(loss, ref[0], rtol=1e-10, atol=0)
        torch.testing.assert_close(grad, ref[1], rtol=1e-10, atol=1e-10 * ref[1].abs().max().item())
    y_cpp = ops.dmp_rollout(p, spec, n, backend="cpp")
    y_torch = ops.dmp_rollout(p, spec, n, backend="torch")
    torch.testing.assert_close(y_cpp, y_torch, rtol=1e-10, atol=1e-10)


def test_cpp_matches_torch_float32(scale_forcing):
    spec = DMP(scale_forcing=scale_forcing)
    n = 301
    p64 = random_dmp_params(spec, 8, n, 3)
    targets = 10 * torch.randn(8, n, 2, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    lengths = torch.randint(2, n + 1, (8,), generator=torch.Generator().manual_seed(4))
    loss64, grad64 = _loss_and_grad(spec, p64, targets, lengths, "cpp")
    for backend in ("cpp", "torch"):
        loss32, grad32 = _loss_and_grad(spec, p64.float(), targets.float(), lengths, backend)
        assert loss32.dtype == grad32.dtype == torch.float32
        torch.testing.assert_close(loss32.double(), loss64, rtol=1e-4, atol=0)
        assert_rows_close(grad32, grad64, 1e-4)


def test_rollout_vjp_matches_autograd_for_any_downstream_loss():
    spec = DMP()
    p = random_dmp_params(spec, 3, 120, 5)
    weights = torch.rand(3, 120, 2, dtype=torch.float64)

    def downstream(y):  # not a squared error: a weighted quartic of the path
        return (weights * (y - 20) ** 4).sum() * 1e-6

    q = p.clone().requires_grad_()
    downstream(ti.dmp_rollout_autograd(spec, q, 120)).backward()
    ref = q.grad
    for backend in ("cpp", "torch"):
        q = p.clone().requires_grad_()
        downstream(ops.dmp_rollout(q, spec, 120, backend=backend)).backward()
        torch.testing.assert_close(q.grad, ref, rtol=1e-10, atol=1e-10 * ref.abs().max().item())


def test_threads_do_not_change_results():
    spec = DMP()
    p = random_dmp_params(spec, 64, 301, 11)
    targets = torch.randn(64, 301, 2, dtype=torch.float64)
    results, before = [], torch.get_num_threads()
    try:
        for threads in (1, 2):
            torch.set_num_threads(threads)
            results.append(_loss_and_grad(spec, p, targets, None, "cpp"))
    finally:
        torch.set_num_threads(before)
    assert torch.equal(results[0][0], results[1][0]) and torch.equal(results[0][1], results[1][1])


def test_gradient_descent_on_trajectory_loss_recovers_a_trajectory():
    """The trajectory loss is a usable training signal: plain Adam on the parameters drives the
    rollout of a perturbed DMP back onto the target trajectory."""
    spec = DMP()
    target_p = random_dmp_params(spec, 1, 301, 21)
    targets = ops.dmp_rollout(target_p, spec, 301).detach()
    p = target_p.clone()
    w = spec.layout["w"]
    p[:, w] += 60 * torch.randn(1, w.stop, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    p[:, spec.tau_index] *= 1.1
    p.requires_grad_()
    start = ops.dmp_trajectory_loss(p, targets, spec).item()
    opt = torch.optim.Adam([p], lr=2.0)
    for _ in range(300):
        opt.zero_grad()
        loss = ops.dmp_trajectory_loss(p, targets, spec)
        loss.backward()
        opt.step()
    assert loss.item() < 1e-2 * start


def test_many_groups_with_ragged_lengths_match_torch():
    """More samples than SIMD lanes, lengths in random order: grouping and write-back are right."""
    spec = DMP()
    n = 120
    p = random_dmp_params(spec, 45, n, 13)
    gen = torch.Generator().manual_seed(13)
    targets = 10 * torch.randn(45, n, 2, generator=gen, dtype=torch.float64)
    lengths = torch.randint(1, n + 1, (45,), generator=gen)
    for dtype, tol in ((torch.float64, 1e-10), (torch.float32, 1e-4)):
        ref = _loss_and_grad(spec, p, targets, lengths, "torch")
        got = _loss_and_grad(spec, p.to(dtype), targets.to(dtype), lengths, "cpp")
        per_sample = ops.dmp_trajectory_loss(p.to(dtype), targets.to(dtype), spec, lengths, reduction="none")
        ref_per_sample = ops.dmp_trajectory_loss(p, targets, spec, lengths, reduction="none", backend="torch")
        torch.testing.assert_close(per_sample.double(), ref_per_sample, rtol=tol, atol=0)
        assert_rows_close(got[1], ref[1], tol)


def test_rollout_derivatives_are_the_euler_increments():
    """y_{i+1} = y_i + dt * dy_i and dy_{i+1} = dy_i + dt * ddy_i hold exactly for explicit Euler."""
    spec = DMP()
    p = random_dmp_params(spec, 20, 200, 3).numpy()
    y, yd, ydd = spec.rollout(p, 200, derivatives=True)
    np.testing.assert_allclose(y[:, 1:], y[:, :-1] + spec.dt * yd[:, :-1], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(yd[:, 1:], yd[:, :-1] + spec.dt * ydd[:, :-1], rtol=1e-12, atol=1e-7)
    np.testing.assert_array_equal(yd[:, 0], 0)
    np.testing.assert_array_equal(y, spec.rollout(p, 200))
    # a single (P,) vector: alone its basis window is its own, so the sums may round differently
    np.testing.assert_allclose(spec.rollout(p[3], 200), y[3], rtol=1e-12, atol=1e-12)


def test_padding_content_is_ignored_by_both_backends():
    """NaN (or any value) past a sample's length changes nothing, in C++ and in torch."""
    spec = DMP()
    p = random_dmp_params(spec, 3, 80, 17)
    targets = 10 * torch.randn(3, 80, 2, dtype=torch.float64)
    lengths = torch.tensor([80, 50, 20])
    ref = _loss_and_grad(spec, p, targets, lengths, "cpp")
    dirty = targets.clone()
    dirty[1, 50:] = float("nan")
    dirty[2, 20:] = 1e30
    for backend in ("cpp", "torch"):
        loss, grad = _loss_and_grad(spec, p, dirty, lengths, backend)
        torch.testing.assert_close(loss, ref[0], rtol=1e-10, atol=0)
        torch.testing.assert_close(grad, ref[1], rtol=1e-10, atol=1e-10 * ref[1].abs().max().item())


def test_fit_of_a_demo_that_does_not_start_at_rest_is_approximate_at_the_start():
    """Documented limitation: the rollout starts with z = 0."""
    spec = DMP()
    t = np.linspace(0, 1, 301)[:, None]
    line = np.concatenate([10 + 20 * t, 5 + 10 * t], 1)  # constant velocity from the first sample
    err = np.abs(spec.rollout(spec.fit(line[None]), 301)[0] - line).max()
    assert 0.01 < err < 0.5


def test_any_thread_count_gives_the_same_ragged_batch():
    """Threads take lane groups from a shared counter: results do not depend on who took which."""
    spec = DMP()
    p = random_dmp_params(spec, 53, 301, 12).numpy()
    targets = np.random.default_rng(0).normal(size=(53, 301, 2))
    lengths = np.random.default_rng(1).integers(20, 302, 53)
    runs = [_core.dmp_trajectory_loss(spec.core, p, targets, lengths, spec.dt, True, t) for t in (1, 2, 3, 7)]
    for loss, grad in runs[1:]:
        assert np.array_equal(loss, runs[0][0]) and np.array_equal(grad, runs[0][1])


def test_an_error_in_one_thread_reaches_the_caller():
    from dmptools import ALDMP

    paths = np.cumsum(np.random.default_rng(0).normal(size=(40, 50, 2)), axis=1)
    paths[33] = 1.0  # one point repeated: no path to fit
    with pytest.raises(ValueError, match="33"):
        ALDMP().fit(paths, threads=4)
    paths[7] = 2.0  # with two bad samples the first one is reported, whichever thread met it
    for _ in range(5):
        with pytest.raises(ValueError, match=r"paths\[7\]"):
            ALDMP().fit(paths, threads=4)


def test_the_lean_benchmark_baseline_computes_the_same_loss_and_gradient(scale_forcing):
    """The benchmarks' strongest baseline is only fair if it computes what the op computes."""
    spec = DMP(scale_forcing=scale_forcing)
    p = random_dmp_params(spec, 6, 301, 5)
    targets = 10 * torch.randn(6, 301, 2, generator=torch.Generator().manual_seed(5), dtype=torch.float64)
    lengths = torch.full((6,), 301)
    q = p.clone().requires_grad_()
    loss = ops._masked_half_mse(ti.dmp_rollout_autograd_lean(spec, q, 301), targets, lengths).mean()
    loss.backward()
    ref_loss, ref_grad = _loss_and_grad(spec, p, targets, lengths, "cpp")
    torch.testing.assert_close(loss.detach(), ref_loss, rtol=1e-10, atol=0)
    torch.testing.assert_close(q.grad, ref_grad, rtol=1e-7, atol=1e-7 * ref_grad.abs().max().item())


@pytest.mark.parametrize("n_dims", [1, 3])
def test_other_dimension_counts_take_the_general_kernel_and_stay_exact(n_dims):
    """The kernels fix d = 2 at compile time; every other count runs the general path."""
    spec = DMP(n_dims=n_dims, n_basis=6, dt=0.02)
    p = random_dmp_params(spec, 3, T, 11).requires_grad_()
    targets = 10 * torch.randn(3, T, n_dims, generator=torch.Generator().manual_seed(12), dtype=torch.float64)
    lengths = torch.tensor([T, 23, 9])
    f = lambda q: ops.dmp_trajectory_loss(q, targets, spec, lengths, reduction="none")
    assert gradcheck(f, (p,), eps=1e-6, atol=1e-6, rtol=1e-5)
    assert gradcheck(lambda q: ops.dmp_rollout(q, spec, T), (p,), eps=1e-6, atol=1e-6, rtol=1e-5)
    torch.testing.assert_close(ops.dmp_rollout(p, spec, T), ops.dmp_rollout(p, spec, T, backend="torch"),
                               rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("cutoff", [2.0, 5.0, 50.0])
def test_the_basis_window_leaves_nothing_out_that_counts(cutoff):
    """The C++ kernels leave out the basis functions clamped in every lane of a group only where
    all of them together lie below rounding (the default cutoff 50); at a small cutoff the clamped
    terms count, and the kernels keep them, as the torch implementation does. A sample's result is
    the same alone and among other samples."""
    spec = DMP(rbf_cutoff=cutoff)
    n = 301
    p = random_dmp_params(spec, 40, n, 21)
    targets = 10 * torch.randn(40, n, 2, generator=torch.Generator().manual_seed(22), dtype=torch.float64)
    lengths = torch.full((40,), n)
    loss_ref, grad_ref = _loss_and_grad(spec, p, targets, lengths, "torch")
    loss, grad = _loss_and_grad(spec, p, targets, lengths, "cpp")
    torch.testing.assert_close(loss, loss_ref, rtol=1e-10, atol=0)
    torch.testing.assert_close(grad, grad_ref, rtol=1e-10, atol=1e-10 * grad_ref.abs().max().item())
    y = ops.dmp_rollout(p, spec, n, backend="cpp")
    torch.testing.assert_close(y, ops.dmp_rollout(p, spec, n, backend="torch"), rtol=1e-10, atol=1e-10)
    alone_loss, alone_grad = _loss_and_grad(spec, p[7:8], targets[7:8], lengths[7:8], "cpp")  # the mean of one
    per_sample = ops.dmp_trajectory_loss(p, targets, spec, lengths, reduction="none")
    torch.testing.assert_close(alone_loss, per_sample[7], rtol=1e-12, atol=0)
    torch.testing.assert_close(alone_grad, 40 * grad[7:8], rtol=1e-12, atol=1e-12 * alone_grad.abs().max().item())
    torch.testing.assert_close(ops.dmp_rollout(p[7:8], spec, n, backend="cpp"), y[7:8], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("reduction", ["mean", "sum"])
def test_the_fused_reduction_equals_reducing_each_sample(reduction, scale_forcing):
    """The C++ loss reduces over the batch inside its op (no graph node of its own): value and
    gradient equal those of its per-sample losses reduced by torch, to the last bit, and gradcheck
    holds through it."""
    spec = small_spec(scale_forcing)
    p = random_dmp_params(spec, 5, T, 11)
    targets = 10 * torch.randn(5, T, 2, generator=torch.Generator().manual_seed(12), dtype=torch.float64)
    lengths = torch.tensor([T, 33, 20, 9, 1])
    reduce = torch.mean if reduction == "mean" else torch.sum
    q1, q2 = p.clone().requires_grad_(), p.clone().requires_grad_()
    fused = ops.dmp_trajectory_loss(q1, targets, spec, lengths, reduction=reduction)
    by_torch = reduce(ops.dmp_trajectory_loss(q2, targets, spec, lengths, reduction="none"))
    (3 * fused).backward()
    (3 * by_torch).backward()
    assert fused.shape == () and torch.equal(fused, by_torch)
    assert torch.equal(q1.grad, q2.grad)
    f = lambda q: ops.dmp_trajectory_loss(q, targets, spec, lengths, reduction=reduction, backend="cpp")
    assert gradcheck(f, (p.clone().requires_grad_(),), eps=1e-6, atol=1e-6, rtol=1e-5)


@pytest.mark.parametrize("backend", ["cpp", "torch"])
def test_an_unknown_reduction_is_refused(backend):
    """Before any work: the reduction is refused even where the params would be too (NaN)."""
    spec = small_spec(False)
    p = random_dmp_params(spec, 2, T, 0)
    p[0, 0] = float("nan")
    with pytest.raises(ValueError, match="reduction must be 'mean', 'sum' or 'none', got 'avg'"):
        ops.dmp_trajectory_loss(p, torch.zeros(2, T, 2, dtype=torch.float64), spec, reduction="avg", backend=backend)


def test_a_diverging_lane_mate_leaves_the_other_samples_as_they_are():
    """A sample whose phase overflows to +-inf (tau far below the Euler limit) fails every window
    test, so it does not widen its group's window; the other samples of the batch keep their
    results (to rounding: with its tau it moves, so lane-mates change), and only it is non-finite."""
    spec = DMP()
    n = 200
    p = random_dmp_params(spec, 40, n, 31).numpy()
    bad = p.copy()
    bad[7, spec.tau_index] = 1e-6
    targets = 10 * np.random.default_rng(32).standard_normal((40, n, 2))
    lengths = np.full(40, n)
    y_ref, y = (_core.dmp_rollout(spec.core, q, n, spec.dt, False, 1) for q in (p, bad))
    loss_ref, grad_ref = _core.dmp_trajectory_loss(spec.core, p, targets, lengths, spec.dt, True, 1)
    loss, grad = _core.dmp_trajectory_loss(spec.core, bad, targets, lengths, spec.dt, True, 1)
    ok = np.arange(40) != 7
    assert not np.isfinite(y[7]).all() and not np.isfinite(loss[7])
    np.testing.assert_allclose(y[ok], y_ref[ok], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(loss[ok], loss_ref[ok], rtol=1e-12)
    np.testing.assert_allclose(grad[ok], grad_ref[ok], rtol=1e-10, atol=1e-10 * np.abs(grad_ref).max())


def test_a_call_reads_nothing_a_larger_call_left_in_the_kernels_scratch():
    """The kernels keep their lane buffers per thread from call to call (``scratch`` in lanes.hpp),
    so a call finds the values of the calls before it there: after a larger call with other
    values (every buffer grown and overwritten), each loss, gradient and VJP is byte for byte what
    it was before it, ragged lengths included (the staged targets end at the shortest lane)."""
    from conftest import random_aldmp_params, random_grids
    from dmptools import ALDMP

    spec, al = DMP(), ALDMP()

    def calls(batch: int, n: int, seed: int, dtype) -> list[np.ndarray]:
        g = np.random.default_rng(seed)
        p = random_dmp_params(spec, batch, n, seed).to(dtype).numpy()
        t = (10 * g.standard_normal((batch, n, 2))).astype(p.dtype)
        lengths = g.integers(1, n + 1, batch)
        out = [*_core.dmp_trajectory_loss(spec.core, p, t, lengths, spec.dt, True, 1),
               _core.dmp_rollout_vjp(spec.core, p, spec.dt, t, 1)]
        q = random_aldmp_params(al, batch, seed).to(dtype).numpy()
        al_lengths = np.maximum(lengths, 2)
        grid = random_grids(batch, n, torch.as_tensor(al_lengths), seed).to(dtype).numpy()
        return out + [*_core.aldmp_path_loss(al.core, q, grid, al_lengths, t, True, 1),
                      _core.aldmp_rollout_vjp(al.core, q, grid, al_lengths, t, 1)]

    for dtype in (torch.float64, torch.float32):
        first = calls(37, 120, 1, dtype)
        calls(80, 400, 2, dtype)
        for a, b in zip(first, calls(37, 120, 1, dtype)):
            assert a.tobytes() == b.tobytes()
