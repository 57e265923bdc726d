"""Generating the throwing dataset of 3.4.1 (144 x 96 targets): dmptools against a per-target SciPy loop;
and simulated throws per second in MuJoCo.

    python benchmarks/bench_throwing.py [--baseline-targets 60] [--sim-throws 200]

dmptools solves the release problem (3.24) for all targets at once (grid of starts, batched
Levenberg-Marquardt). The baseline is what a careful user writes with SciPy: for each target,
L-BFGS-B (objective in plain NumPy, numerical gradients) from the same best four of the same grid
of starts, keeping the best; timed on a sample of targets and scaled to the grid. Both costs are
compared where they agree (the baseline's minimum is printed beside ours).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from scipy.optimize import minimize

from dmptools.throwing import Arm, release
from dmptools.throwing.dataset import generate_dataset
from dmptools.throwing.optimal_release import ALPHA_RANGE, _seeds, continue_release, solve_release
from dmptools.throwing.throws import grid_shape, target_grid


def numpy_cost(arm: Arm, x: np.ndarray, target: np.ndarray) -> float:
    """|W J^+ v|^2 of (3.24) for one (q, alpha), in plain NumPy."""
    q, alpha = x[:3], x[3]
    alpha_r, v0 = release(arm.fk(q), target, alpha)
    if not np.isfinite(v0):
        return 1e6
    qd = np.linalg.pinv(arm.jacobian(q)) @ (v0 * np.array([np.cos(alpha_r), np.sin(alpha_r)]))
    return float(np.sum((qd / np.asarray(arm.qd_max)) ** 2))


def scipy_release(arm: Arm, target: np.ndarray, seeds: np.ndarray, keep: int = 4) -> float:
    def f(x):
        return numpy_cost(arm, x, target)

    costs = np.array([f(s) for s in seeds])
    bounds = list(zip(arm.q_min, arm.q_max)) + [ALPHA_RANGE]
    return min(minimize(f, seeds[i], method="L-BFGS-B", bounds=bounds).fun for i in np.argsort(costs)[:keep])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--baseline-targets", type=int, default=60)
    ap.add_argument("--sim-throws", type=int, default=200)
    args = ap.parse_args()
    torch.set_num_threads(1)
    arm = Arm()
    grid = target_grid()
    t0 = time.perf_counter()
    data = generate_dataset(arm)
    total = time.perf_counter() - t0
    t0 = time.perf_counter()
    ours = solve_release(arm, grid)
    release_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    continued = continue_release(arm, grid, grid_shape())
    continued_s = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    sample = rng.choice(len(grid), args.baseline_targets, replace=False)
    seeds = _seeds(arm, 6, 4)
    t0 = time.perf_counter()
    ref = np.array([scipy_release(arm, grid[j], seeds) for j in sample])
    per_target = (time.perf_counter() - t0) / len(sample)
    rel = (ours.cost[sample] - ref) / ref
    print(f"grid of {len(grid)} targets, one thread; {len(data)} executable throws "
          f"(rejected: {data.manifest['rejected']})\n")
    print("| step | dmptools | SciPy loop (scaled from a sample) | speed-up |\n|---|---|---|---|")
    print(f"| release (3.24), all targets | {release_s:.1f} s | {per_target * len(grid):.0f} s "
          f"({1e3 * per_target:.0f} ms per target x {len(grid)}) | {per_target * len(grid) / release_s:.0f}x |")
    print(f"| release (3.24) on one branch (continue_release), all targets | {continued_s:.1f} s | | |")
    print(f"| whole dataset (continued release, timing, checks, DMP fits) | {total:.1f} s | | |")
    print(f"\nrelease cost, dmptools vs SciPy on {len(sample)} targets: median relative difference "
          f"{np.median(rel):+.1e}, worst {rel.max():+.1e} (negative: dmptools lower)")
    gain = (ours.cost - continued.cost) / ours.cost
    worse = -gain[gain < -1e-9]
    print(f"continued release vs best minimum over the grid: cost lower at {(gain > 1e-9).sum()} targets, higher at "
          f"{len(worse)} (by {np.median(worse) if len(worse) else 0:.1%}, median)")
    print(f"DMP fit error: max {data.dmp_error.max():.2e} rad, median {np.median(data.dmp_error):.2e} rad")

    from dmptools.throwing.sim import HOLDERS, ThrowSimulator

    pick = rng.choice(len(data), args.sim_throws, replace=False)
    rates, misses = {}, {}
    for holder in ("decelerate", "contact"):  # the contact holder checks its contacts every step
        sim = ThrowSimulator(arm, holder=holder)
        t0 = time.perf_counter()
        misses[holder] = np.array([sim.throw_dmp(data.dmp_params[j], data.spec, target=data.targets[j]).miss
                                   for j in pick])
        rates[holder] = len(pick) / (time.perf_counter() - t0)
    from dmptools.throwing.trajectory import throw_polynomial

    for holder in HOLDERS:  # the planned throws themselves, every holder
        hsim = ThrowSimulator(arm, holder=holder)
        res = []
        for j in pick[:100]:
            t = np.arange(len(data.trajectories[j])) * data.spec.dt
            q, qd, _ = throw_polynomial(data.q_release[j], data.qd_release[j], data.t_release[j], data.t_end[j], t)
            r = hsim.throw(t, q, qd, target=data.targets[j])
            res.append((r.miss, r.t_release / data.t_release[j], r.lost))
        m, late, lost = np.array(res).T
        print(f"planned throws, holder={holder!r} ({len(m)}): miss median {np.median(m):.3f} m, 90th percentile "
              f"{np.percentile(m, 90):.3f} m, max {m.max():.3f} m; release time / planned t_r median "
              f"{np.median(late):.2f}; balls lost {int(lost.sum())}")
    print(f"\nMuJoCo, one thread: {rates['decelerate']:.1f} simulated DMP throws per second, {rates['contact']:.1f} "
          f"with the contact holder (target >= 20; {len(pick)} throws, 1 ms steps, flight until the ball falls away "
          f"from the target); miss median {np.median(misses['decelerate']):.3f} m, 90th percentile "
          f"{np.percentile(misses['decelerate'], 90):.3f} m (contact holder: {np.median(misses['contact']):.3f} m, "
          f"{np.percentile(misses['contact'], 90):.3f} m)")


if __name__ == "__main__":
    main()
