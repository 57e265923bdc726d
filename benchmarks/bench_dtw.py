"""DTW of 3,000 pairs of ~500-point paths: dmptools' C++ core against dtaidistance's C library.

    pip install dtaidistance        # benchmark-only dependency (or: pip install ".[bench]")
    python benchmarks/bench_dtw.py [--pairs 3000] [--repeats 3]

Both use the Euclidean local cost and the full table (``dtaidistance.dtw_ndim.distance_fast`` with
``inner_dist="euclidean"``; dmptools ``normalize="none"`` returns the same number, checked here).
One thread: dtaidistance called pair by pair (its C loop; the call overhead is ~1 % of a pair);
two threads: dtaidistance in two worker processes (its C function holds the GIL, so threads do not
help it; the scaling of a thread pool is printed too) against ``dtw_distances(..., threads=2)``.
Best of ``--repeats``.
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np

from bench_losses import FP_PIPES, cpu_ghz, fma_rate  # the same clock and FMA rate as the loss benchmark
from dmptools import _core
from dmptools.evaluation import dtw_distances

# Vector instructions per cell of the anti-diagonal loop (cpp/src/dtw.cpp), d = 2: a subtraction
# and a multiply-add per coordinate (the first a multiply), the square root, two min and an add.
# The square root is counted as one; its throughput (one 4-lane vsqrtpd per 8-9 cycles on Skylake
# and Zen 3) is what bounds the loop in practice, so the bound below is the arithmetic's alone.
OPS_PER_CELL = 8


def _dtai_chunk(pairs) -> list[float]:
    from dtaidistance import dtw_ndim

    return [dtw_ndim.distance_fast(x, y, inner_dist="euclidean") for x, y in pairs]


def paths(rng: np.random.Generator, n_pairs: int) -> tuple[list, list]:
    """Smooth planar curves of 450-550 points, pixel-sized, like resampled digit paths."""
    def curve():
        n = int(rng.integers(450, 551))
        t = np.linspace(0, 1, n)[:, None]
        k = rng.normal(0, 1, (1, 4))
        return np.ascontiguousarray(np.concatenate([np.sin(3 * t * k[:, :2] + k[:, 2:]) * 10 + 20], 1))
    return [curve() for _ in range(n_pairs)], [curve() for _ in range(n_pairs)]


def best_of(repeats: int, fn) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    from dtaidistance import dtw_ndim

    a, b = paths(np.random.default_rng(0), args.pairs)
    cells = sum(len(x) * len(y) for x, y in zip(a, b))
    dtai = lambda x, y: dtw_ndim.distance_fast(x, y, inner_dist="euclidean")
    rows = []
    ref = None
    for threads in (1, 2):
        if threads == 1:
            t_ref, ref = best_of(args.repeats, lambda: np.array([dtai(x, y) for x, y in zip(a, b)]))
        else:
            chunks = [list(zip(a[i::threads], b[i::threads])) for i in range(threads)]
            with ProcessPoolExecutor(threads) as pool:
                list(pool.map(_dtai_chunk, [c[:2] for c in chunks]))  # start the workers
                t_ref, _ = best_of(args.repeats, lambda c=chunks, p=pool: list(p.map(_dtai_chunk, c)))
            with ThreadPoolExecutor(threads) as pool:
                t_threads, _ = best_of(1, lambda p=pool: list(p.map(dtai, a, b)))
        t_ours, ours = best_of(args.repeats, lambda t=threads: dtw_distances(a, b, normalize="none", threads=t))
        rows.append((threads, t_ours, t_ref))
        err = np.abs(ours - ref).max() / np.abs(ref).max()
        assert err < 1e-12, f"dmptools and dtaidistance disagree: relative {err:.1e}"
    ghz, lanes, rate = cpu_ghz(), _core.lanes_per_register["float64"], fma_rate(_core, False, 0.3)
    bound = f"{OPS_PER_CELL / (lanes * rate):.2f} ns / cell at the measured {rate:.2f} vector FMAs / ns"
    if ghz:
        bound += f", {OPS_PER_CELL / (lanes * FP_PIPES * ghz):.2f} at {ghz:.2f} GHz x {FP_PIPES} pipes"
    print(f"{args.pairs} pairs, {cells / args.pairs:,.0f} cells per pair on average, Euclidean cost, full table; "
          f"results agree to 1e-12 relative; kernels {_core.kernel_level}, arithmetic bound {bound} "
          f"({OPS_PER_CELL} vector ops a cell, {lanes} lanes a register)\n")
    print("| threads | dmptools s | dtaidistance s | dmptools ns / cell | speed-up |\n|---|---|---|---|---|")
    for threads, t_ours, t_ref in rows:
        print(f"| {threads} | {t_ours:.3f} | {t_ref:.3f} | {1e9 * t_ours * threads / cells:.2f} "
              f"| {t_ref / t_ours:.2f}x |")
    t1, t2 = rows[0][1], rows[1][1]
    print(f"\ndmptools 2 threads vs 1: {t1 / t2:.2f}x; dtaidistance 2 processes vs 1: {rows[0][2] / rows[1][2]:.2f}x, "
          f"2 threads vs 1: {rows[0][2] / t_threads:.2f}x (it holds the GIL)")
    t_path, _ = best_of(args.repeats, lambda: dtw_distances(a, b, normalize="path", threads=1))
    print(f"path-mean normalisation (counts the path's cells too), 1 thread: {t_path:.3f} s")


if __name__ == "__main__":
    main()
