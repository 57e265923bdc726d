"""Forward + backward time of the DMP trajectory loss (2.36) and the AL-DMP path loss (2.60).

Compares, in one run and on the same inputs:
  * the C++ op (dmptools.ops, backend="cpp"),
  * the pure-torch op (backend="torch": the same sensitivity algorithm in torch),
  * autograd through the explicit Euler loop in torch (the Neural Dynamic Policies way),
  * for the DMP, the leanest autograd loop (torch_impl.dmp_rollout_autograd_lean: the forcing
    term of every step in a few batched ops from the closed-form phase, the loop only over the
    linear attractor), the baseline the DMP speed-ups are measured against,
for batch 1, 32, 128, 512, T = 300 steps, N = 25, d = 2, float32 and float64, on one thread and
on all threads. Prints the best of repeated runs and the speed-ups over the baseline, plus the bytes each
implementation keeps between forward and backward per sample.

    python benchmarks/bench_losses.py [--batches 1 32 128 512] [--min-time 0.3]
"""

from __future__ import annotations

import argparse
import functools
import os
import time

import torch

from dmptools import ALDMP, DMP, ops
from dmptools import torch_impl as ti

T = 300


def timed(fn, min_time: float, min_reps: int = 5) -> float:
    """Best of repeated runs: on a shared, noisy machine the minimum is the stable statistic."""
    fn()  # warm-up
    times, start = [], time.perf_counter()
    while len(times) < min_reps or time.perf_counter() - start < min_time:
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def saved_bytes_per_sample(fn, batch: int) -> float:
    """Bytes of the tensors autograd keeps for backward (distinct storages), per sample."""
    seen: dict[int, int] = {}

    def pack(t):
        seen[t.untyped_storage().data_ptr()] = t.untyped_storage().nbytes()
        return t

    with torch.autograd.graph.saved_tensors_hooks(pack, lambda t: t):
        loss = fn()
    loss.backward()
    return sum(seen.values()) / batch


def dmp_inputs(batch: int, dtype):
    spec = DMP()
    g = torch.Generator().manual_seed(0)
    w = 80 * torch.randn(batch, 50, generator=g, dtype=torch.float64)
    tau = (T - 1) * spec.dt * (0.8 + 0.4 * torch.rand(batch, 1, generator=g, dtype=torch.float64))
    ends = 10 * torch.randn(batch, 4, generator=g, dtype=torch.float64)
    params = torch.cat([w, tau, ends], 1).to(dtype)
    targets = (10 * torch.randn(batch, T, 2, generator=g, dtype=torch.float64)).to(dtype)
    return spec, params, targets


def aldmp_inputs(batch: int, dtype):
    spec = ALDMP()
    g = torch.Generator().manual_seed(1)
    params = torch.cat([300 * torch.randn(batch, 50, generator=g, dtype=torch.float64),
                        10 * torch.randn(batch, 6, generator=g, dtype=torch.float64)], 1).to(dtype)
    targets = (10 * torch.randn(batch, T, 2, generator=g, dtype=torch.float64)).to(dtype)
    grid = torch.linspace(0, 1, T, dtype=dtype)
    return spec, params, targets, grid


def fwd_bwd(params: torch.Tensor, loss_fn):
    """(forward + backward, forward only) closures of loss_fn on fresh leaf copies of params."""

    def go():
        p = params.clone().requires_grad_()
        loss = loss_fn(p)
        loss.backward()
        return loss

    return go, lambda: loss_fn(params.clone().requires_grad_())


def dmp_cases(batch, dtype):
    spec, params, targets = dmp_inputs(batch, dtype)
    run = lambda loss_fn: fwd_bwd(params, loss_fn)
    lengths = torch.full((batch,), T)
    return {
        "C++ op": run(lambda p: ops.dmp_trajectory_loss(p, targets, spec, backend="cpp")),
        "torch op": run(lambda p: ops.dmp_trajectory_loss(p, targets, spec, backend="torch")),
        "autograd loop": run(lambda p: ops._masked_half_mse(ti.dmp_rollout_autograd(spec, p, T), targets,
                                                            lengths).mean()),
        "lean autograd loop": run(lambda p: ops._masked_half_mse(ti.dmp_rollout_autograd_lean(spec, p, T),
                                                                 targets, lengths).mean()),
    }


def aldmp_cases(batch, dtype):
    spec, params, targets, grid = aldmp_inputs(batch, dtype)
    grids = grid.expand(batch, T).contiguous()
    lengths = torch.full((batch,), T)
    run = lambda loss_fn: fwd_bwd(params, loss_fn)
    return {
        "C++ op, shared grid (GEMM)": run(lambda p: ops.aldmp_path_loss(p, targets, grid, spec, backend="cpp")),
        "C++ op, per-sample grids": run(lambda p: ops.aldmp_path_loss(p, targets, grids, spec, lengths, backend="cpp")),
        "torch op, shared grid": run(lambda p: ops.aldmp_path_loss(p, targets, grid, spec, backend="torch")),
        "torch op, per-sample grids": run(lambda p: ops.aldmp_path_loss(p, targets, grids, spec, lengths,
                                                                        backend="torch")),
        "autograd loop": run(lambda p: ops._masked_half_mse(ti.aldmp_rollout_autograd(spec, p, grids), targets,
                                                            lengths).mean()),
    }


def report(title, make_cases, batches, thread_counts, min_time, baseline="autograd loop"):
    print(f"\n### {title}\n")
    print(f"| dtype | threads | batch | implementation | fwd+bwd ms | speed-up vs {baseline} | bytes kept / sample |")
    print("|---|---|---|---|---|---|---|")
    results = {}
    for dtype in (torch.float64, torch.float32):
        for threads in thread_counts:
            torch.set_num_threads(threads)
            for batch in batches:
                cases = make_cases(batch, dtype)
                times = {name: timed(go, min_time) for name, (go, _) in cases.items()}
                base = times[baseline]
                for name, (_, fwd) in cases.items():
                    kept = saved_bytes_per_sample(fwd, batch)
                    results[(dtype, threads, batch, name)] = base / times[name]
                    print(f"| {str(dtype)[6:]} | {threads} | {batch} | {name} | {1e3 * times[name]:.3f} | "
                          f"{base / times[name]:.1f}x | {kept:,.0f} |", flush=True)
    return results


# Vector arithmetic instructions per sample-step of the fused loss + gradient (cpp/src/dmp.cpp,
# basis.hpp), counted in the source (FMA as one): per basis function 5 (exponent, running max,
# shift); per basis function inside the window of unclamped ones 9 (clamp, sum, derivative of the
# exponent and its mean, phi, d phi / dx) and 3 d (the two forcing sums and the backward pass's
# contraction with the adjoint) besides its exp; 22 per exp (reduction, degree-13 polynomial,
# scale); 25 per dimension (squared error, the error sums, state and tau sensitivity, adjoint) and 14
# per step besides. The rollout alone: 5 per basis function, 3 + d per window function besides its
# exp, 7 per dimension and 4 per step. The window is counted as its fewest, n_exp functions a step
# (exps_per_step). Left out: the cross-lane maximum of each basis function's window test and the
# combining of partial sums, so the bound is optimistic. docs/performance.md derives these.
def vector_ops(n_basis: int, n_dims: int, n_exp: float, with_grad: bool) -> float:
    if with_grad:
        return 5 * n_basis + n_exp * (9 + 3 * n_dims + 22) + 25 * n_dims + 14
    return 5 * n_basis + n_exp * (3 + n_dims + 22) + 7 * n_dims + 4


def exps_per_step(spec, taus, n_steps: int) -> float:
    """The basis functions one sample must exponentiate per step (the rest lie below the cutoff of
    the largest), on average over the steps and the samples: the fewest exps any lane layout needs."""
    import numpy as np

    c, h = np.array(spec.centers), np.array(spec.widths)
    t = np.arange(n_steps) * spec.dt
    x = np.exp(-spec.alpha_x * t[None, :] / np.asarray(taus)[:, None])[..., None]
    r = -h * (x - c) ** 2
    return float(((r - r.max(-1, keepdims=True)) > -spec.rbf_cutoff).sum(-1).mean())


def cpu_ghz() -> float | None:
    try:
        mhz = [float(line.split(":")[1]) for line in open("/proc/cpuinfo") if line.startswith("cpu MHz")]
        return max(mhz) / 1000 if mhz else None
    except OSError:
        return None


# Lanes of one vector register per level and dtype; every level is assumed to issue two vector
# FP operations per cycle (two FMA / add pipes: Skylake-SP to Sapphire Rapids, Zen 2 to Zen 4).
LANES = {"baseline": (2, 4), "x86-64-v2": (2, 4), "x86-64-v3": (4, 8), "x86-64-v4": (8, 16)}
FP_PIPES = 2


def kernel_report(min_time: float) -> None:
    """The C++ core called directly (no torch): ns per sample and integration step, batch 128, one
    thread, against the arithmetic bound of the kernel's level."""
    from dmptools import _core

    ghz = cpu_ghz()
    print(f"\n### C++ kernel alone (batch 128, T = {T}, one thread; level {_core.kernel_level}, "
          f"{f'{ghz:.2f} GHz' if ghz else 'clock unknown'})\n")
    for i, dtype in enumerate((torch.float64, torch.float32)):
        spec, params, targets = dmp_inputs(128, dtype)
        p, t = params.numpy(), targets.numpy()
        lengths = torch.full((128,), T).numpy()
        loss = timed(functools.partial(_core.dmp_trajectory_loss, spec.core, p, t, lengths, spec.dt, True, 1), min_time)
        roll = timed(functools.partial(_core.dmp_rollout, spec.core, p, T, spec.dt, False, 1), min_time)
        per = 1e9 / (128 * T)
        line = (f"{str(dtype)[6:]}: trajectory loss + gradient {loss * per:.0f} ns, "
                f"rollout {roll * per:.0f} ns per sample-step")
        lanes = LANES.get(_core.kernel_level, (None, None))[i]
        if ghz and lanes:
            n_exp = exps_per_step(spec, params[:, spec.n_dims * spec.n_basis].double().numpy(), T)
            b_loss, b_roll = (vector_ops(spec.n_basis, spec.n_dims, n_exp, g) / (lanes * FP_PIPES * ghz)
                              for g in (True, False))
            line += (f"; bound {b_loss:.0f} / {b_roll:.0f} ns ({lanes} lanes x {FP_PIPES} pipes, "
                     f"{n_exp:.1f} exps a step): {loss * per / b_loss:.1f}x / {roll * per / b_roll:.1f}x it")
        print(line)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--batches", type=int, nargs="+", default=[1, 32, 128, 512])
    parser.add_argument("--min-time", type=float, default=0.3, help="seconds of repeats per measurement")
    parser.add_argument("--kernel-only", action="store_true", help="only time the C++ core called directly")
    args = parser.parse_args()
    if args.kernel_only:
        kernel_report(args.min_time)
        return
    all_threads = os.cpu_count() or 1
    thread_counts = sorted({1, all_threads})
    print(f"T = {T}, N = 25, d = 2; torch {torch.__version__}; {all_threads} CPU threads available")
    dmp = report("DMP trajectory loss (2.36), forward + backward", dmp_cases, args.batches, thread_counts,
                 args.min_time, baseline="lean autograd loop")
    al = report("Normalized AL-DMP path loss (2.60), forward + backward", aldmp_cases, args.batches, thread_counts,
                args.min_time)
    if 128 in args.batches:
        print("\nTargets at batch 128, one thread:")
        for dtype, target in ((torch.float64, 30), (torch.float32, 60)):
            r = dmp[(dtype, 1, 128, "C++ op")]
            print(f"  DMP trajectory loss {str(dtype)[6:]}: {r:.1f}x (target >= {target}x) "
                  f"{'OK' if r >= target else 'MISSED'}")
        for dtype in (torch.float64, torch.float32):
            r = al[(dtype, 1, 128, "C++ op, shared grid (GEMM)")]
            print(f"  AL-DMP path loss, shared grid {str(dtype)[6:]}: {r:.1f}x (target >= 100x) "
                  f"{'OK' if r >= 100 else 'MISSED'}")
    kernel_report(args.min_time)


if __name__ == "__main__":
    main()
