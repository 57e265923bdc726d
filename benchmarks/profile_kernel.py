"""Calls one C++ kernel on the benchmark's inputs for a while, for a sampling profiler:

    DMPTOOLS_KERNELS=x86-64-v4 perf record -o perf.data python benchmarks/profile_kernel.py --seconds 5
    perf report -i perf.data --stdio --sort symbol

The inputs are those of `bench_losses.py --kernel-only` (batch 128, T = 300, N = 25, d = 2, one
thread). Shares of the kernel's own symbols (the basis, the sensitivity group, the input checks)
are what docs/performance.md quotes; the import of torch takes a few seconds of the samples, so
compare symbols of the extension module with each other, not with the total.
"""

from __future__ import annotations

import argparse
import time

import torch

from bench_losses import T, dmp_inputs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="how long to call the kernel")
    ap.add_argument("--dtype", choices=["float32", "float64"], default="float32")
    ap.add_argument("--kernel", choices=["loss", "rollout"], default="loss",
                    help="the trajectory loss with its gradient, or the rollout alone")
    a = ap.parse_args()
    if not a.seconds > 0:
        raise SystemExit(f"--seconds must be positive, got {a.seconds}")
    from dmptools import _core

    spec, params, targets = dmp_inputs(128, getattr(torch, a.dtype))
    p, t = params.numpy(), targets.numpy()
    lengths = torch.full((128,), T).numpy()
    if a.kernel == "loss":
        def call():
            _core.dmp_trajectory_loss(spec.core, p, t, lengths, spec.dt, True, 1)
    else:
        def call():
            _core.dmp_rollout(spec.core, p, T, spec.dt, False, 1)
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < a.seconds:
        call()
        n += 1
    per = (time.perf_counter() - start) / (n * 128 * T) * 1e9
    print(f"{a.kernel} {a.dtype} at {_core.kernel_level}: {n} calls, {per:.1f} ns per sample-step "
          "(under the profiler: slower than the benchmark's best run)")


if __name__ == "__main__":
    main()
