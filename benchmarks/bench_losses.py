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


def timed_together(fns: dict, min_time: float, min_rounds: int = 5, slice_s: float = 0.02) -> dict:
    """Best of repeated runs of each function, taken in turn: each round calls every function for
    about slice_s seconds (at least once), so that a machine whose speed drifts over seconds (a
    shared host's does) slows all of them alike and the in-run ratios stay fair. Rounds go on until
    each function has had min_time seconds of calls."""
    reps = {}
    for name, fn in fns.items():  # warm-up, and calls per round
        t0 = time.perf_counter()
        fn()
        reps[name] = max(1, round(slice_s / max(time.perf_counter() - t0, 1e-9)))
    best = dict.fromkeys(fns, float("inf"))
    spent = dict.fromkeys(fns, 0.0)
    rounds = 0
    while rounds < min_rounds or min(spent.values()) < min_time:
        for name, fn in fns.items():
            for _ in range(reps[name]):
                t0 = time.perf_counter()
                fn()
                dt = time.perf_counter() - t0
                best[name], spent[name] = min(best[name], dt), spent[name] + dt
        rounds += 1
    return best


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
                times = timed_together({name: go for name, (go, _) in cases.items()}, min_time)
                base = times[baseline]
                for name, (_, fwd) in cases.items():
                    kept = saved_bytes_per_sample(fwd, batch)
                    results[(dtype, threads, batch, name)] = base / times[name]
                    print(f"| {str(dtype)[6:]} | {threads} | {batch} | {name} | {1e3 * times[name]:.3f} | "
                          f"{base / times[name]:.1f}x | {kept:,.0f} |", flush=True)
    return results


# Vector arithmetic instructions per sample-step of the fused loss + gradient (cpp/src/dmp.cpp,
# basis.hpp, exp.hpp), counted in the source (FMA as one): per basis function 6 (exponent, running
# max, shift, the window test's compare); per basis function inside the window of unclamped ones 9
# (clamp, sum, derivative of the exponent and its mean, phi, d phi / dx) and 3 d (the two forcing
# sums and the backward pass's contraction with the adjoint) besides its exp; per exp 7 + the
# polynomial's degree (reduction, Horner, scale: 20 in float64, 14 in float32, as compiled); 25 per
# dimension (squared error, the error sums, state and tau sensitivity, adjoint) and 14 per step
# besides. The rollout alone: 6 per basis function, 3 + d per window function besides its exp, 7
# per dimension and 4 per step. The window is counted as its fewest, n_exp functions a step
# (exps_per_step; a lane group takes the union of its lanes', window_per_group). Left out: the
# mask tests of the window (mask and integer units) and the combining of partial sums, so the
# bound is optimistic. docs/performance.md derives these.
EXP_OPS = {torch.float64: 20, torch.float32: 14}


def vector_ops(n_basis: int, n_dims: int, n_exp: float, with_grad: bool, exp_ops: int) -> float:
    if with_grad:
        return 6 * n_basis + n_exp * (9 + 3 * n_dims + exp_ops) + 25 * n_dims + 14
    return 6 * n_basis + n_exp * (3 + n_dims + exp_ops) + 7 * n_dims + 4


def window_passes(spec, taus, n_steps: int):
    """(B, n_steps, N): whether basis function k lies within the cutoff of the largest at step i of
    sample b, at the kernels' phase x_i = (1 - alpha_x dt / tau)^i."""
    import numpy as np

    taus = np.asarray(taus)
    c, h = np.array(spec.centers), np.array(spec.widths)
    x = (1 - spec.alpha_x * spec.dt / taus[:, None]) ** np.arange(n_steps)[None, :]
    r = -h * (x[..., None] - c) ** 2
    return (r - r.max(-1, keepdims=True)) > -spec.rbf_cutoff


def exps_per_step(spec, taus, n_steps: int) -> float:
    """The basis functions one sample must exponentiate per step (the rest lie below the cutoff of
    the largest), on average over the steps and the samples: the fewest exps any lane layout needs."""
    return float(window_passes(spec, taus, n_steps).sum(-1).mean())


def window_per_group(spec, taus, n_steps: int, width: int, by_tau: bool) -> float:
    """The basis functions a lane group of `width` samples takes per step on average (the union
    of its lanes' windows, from the first function any lane needs to the last), with the batch in
    its own order or sorted by tau as the kernels group it (cpp/src/parallel.hpp)."""
    import numpy as np

    passes = window_passes(spec, taus, n_steps)
    order = np.argsort(taus, kind="stable") if by_tau else np.arange(len(taus))
    k = np.arange(passes.shape[-1])
    sizes = []
    for g in range(0, len(taus) - width + 1, width):  # full groups only, as at batch 128
        union = passes[order[g : g + width]].any(0)
        sizes.append((np.where(union, k + 1, 0).max(-1) - np.where(union, k, len(k)).min(-1)).mean())
    return float(np.mean(sizes))


def cpu_ghz() -> float | None:
    try:
        mhz = [float(line.split(":")[1]) for line in open("/proc/cpuinfo") if line.startswith("cpu MHz")]
        return max(mhz) / 1000 if mhz else None
    except OSError:
        return None


# Every level is assumed to issue two vector FP operations per cycle (two FMA / add pipes:
# Skylake-SP to Sapphire Rapids, Zen 2 to Zen 5) for the nominal bound.
FP_PIPES = 2


def fma_rate(core, float32: bool, min_time: float) -> float:
    """Vector FMAs per nanosecond this core issues now, one register of the level's width each
    (independent chains, best of repeats as the kernels are timed): the measured peak that the
    arithmetic bound is also stated against, since a shared or throttled core runs below its
    reported clock. On levels without FMA (baseline, v2) a chain step is a multiply and an add, so
    the rate counts pairs and a bound at it is pessimistic there."""
    n = 100_000
    t = timed(functools.partial(core.fma_peak, n, float32), min_time)
    return n * core.fma_peak_chains / (t * 1e9)


def kernel_report(min_time: float) -> None:
    """The C++ core called directly (no torch): ns per sample and integration step, batch 128, one
    thread, against the arithmetic bound of the kernel's level: at the FMA rate measured in the same
    run, and at the nominal clock x FP_PIPES."""
    from dmptools import _core

    ghz = cpu_ghz()
    print(f"\n### C++ kernel alone (batch 128, T = {T}, one thread; level {_core.kernel_level}, "
          f"{f'{ghz:.2f} GHz nominal' if ghz else 'clock unknown'})\n")
    for dtype in (torch.float64, torch.float32):
        name = str(dtype)[6:]
        spec, params, targets = dmp_inputs(128, dtype)
        p, t = params.numpy(), targets.numpy()
        lengths = torch.full((128,), T).numpy()
        rate = fma_rate(_core, dtype == torch.float32, min_time)
        loss = timed(functools.partial(_core.dmp_trajectory_loss, spec.core, p, t, lengths, spec.dt, True, 1), min_time)
        roll = timed(functools.partial(_core.dmp_rollout, spec.core, p, T, spec.dt, False, 1), min_time)
        per = 1e9 / (128 * T)
        lanes = _core.lanes_per_register[name]
        taus = params[:, spec.n_dims * spec.n_basis].double().numpy()
        n_exp = exps_per_step(spec, taus, T)
        windows = [window_per_group(spec, taus, T, 2 * lanes, by_tau) for by_tau in (True, False)]
        ops = [vector_ops(spec.n_basis, spec.n_dims, n_exp, g, EXP_OPS[dtype]) / lanes for g in (True, False)]
        line = (f"{name}: trajectory loss + gradient {loss * per:.1f} ns, rollout {roll * per:.1f} ns per "
                f"sample-step ({lanes} lanes a register, {n_exp:.2f} exps a step; a group of {2 * lanes} takes "
                f"{windows[0]:.1f} sorted by tau, {windows[1]:.1f} in batch order); at the measured "
                f"{rate:.2f} vector FMAs / ns: bound {ops[0] / rate:.1f} / {ops[1] / rate:.1f} ns, "
                f"{loss * per * rate / ops[0]:.1f}x / {roll * per * rate / ops[1]:.1f}x it")
        if ghz:
            nominal = FP_PIPES * ghz
            line += (f"; at {ghz:.2f} GHz x {FP_PIPES} pipes: bound {ops[0] / nominal:.1f} / "
                     f"{ops[1] / nominal:.1f} ns, {loss * per * nominal / ops[0]:.1f}x / "
                     f"{roll * per * nominal / ops[1]:.1f}x it")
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
