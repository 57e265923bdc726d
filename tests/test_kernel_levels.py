"""The portable core: one module per x86-64 level, the highest the CPU runs chosen at import, and
every runnable level computing what the baseline computes: bit for bit where the arithmetic is
the same (x86-64-v2: SSE lanes, no FMA, like the baseline), else to 1e-12 of the values' scale
in float64 (FMA contraction rounds once where the baseline rounds twice; 1e-5 in float32)."""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import dmptools
from dmptools import ALDMP, DMP, _core

# The CPU features of each x86-64 psABI level (beyond the one below), as Linux names them.
LEVEL_FLAGS = {
    "x86-64-v2": {"cx16", "lahf_lm", "popcnt", "sse4_1", "sse4_2", "ssse3"},
    "x86-64-v3": {"avx", "avx2", "bmi1", "bmi2", "f16c", "fma", "abm", "movbe", "xsave"},
    "x86-64-v4": {"avx512f", "avx512bw", "avx512cd", "avx512dq", "avx512vl"},
}


def _cpu_flags() -> set[str]:
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("flags"):
            return set(line.split(":", 1)[1].split())
    return set()


@pytest.mark.skipif(platform.machine() != "x86_64" or not Path("/proc/cpuinfo").exists(),
                    reason="the levels are x86-64's; /proc/cpuinfo is Linux's")
def test_the_highest_level_the_cpu_runs_is_chosen():
    """Read independently of the core's cpuid check, from the kernel's list of CPU flags."""
    flags, expected = _cpu_flags(), "baseline"
    for level, needs in LEVEL_FLAGS.items():
        if not needs <= flags:
            break
        expected = level
    if _core.runnable() == ["native"]:
        pytest.skip("a native build has one level")
    names = list(LEVEL_FLAGS)
    assert _core.cpu_levels() == (names[:names.index(expected) + 1] if expected != "baseline" else [])
    assert _core.kernel_level == expected == _core.runnable()[-1]


def _inputs(seed: int = 0):
    rng = np.random.default_rng(seed)
    B, T = 13, 120  # 13: a full lane group, and a tail, at every width
    dmp, al = DMP(), ALDMP()
    w = 80 * rng.standard_normal((B, 2 * dmp.n_basis))
    tau = (T - 1) * dmp.dt * rng.uniform(0.8, 1.2, (B, 1))
    p_dmp = np.hstack([w, tau, 10 * rng.standard_normal((B, 4))])
    p_al = np.hstack([300 * rng.standard_normal((B, 2 * al.n_basis)), 10 * rng.standard_normal((B, 6))])
    targets = 10 * rng.standard_normal((B, T, 2))
    lengths = rng.integers(20, T + 1, B).astype(np.int64)
    grid = np.tile(np.linspace(0, 1, T), (B, 1))
    paths = [np.cumsum(rng.standard_normal((n, 2)), 0) for n in (30, 57, 90)]
    return dmp, al, p_dmp, p_al, targets, lengths, grid, paths


def _outputs(core, dtype) -> dict[str, np.ndarray]:
    """Every kernel of one level on the same inputs."""
    dmp, al, p_dmp, p_al, targets, lengths, grid, paths = _inputs()
    spec = lambda s: core.Spec(s.n_dims, list(s.centers), list(s.widths), s.alpha_z, s.beta_z, s.alpha_x,
                               False, s.rbf_cutoff)
    sd, sa = spec(dmp), spec(al)
    c = lambda a: np.ascontiguousarray(a, dtype=dtype)
    T = targets.shape[1]
    out = {}
    out["dmp_rollout"] = np.concatenate(core.dmp_rollout(sd, c(p_dmp), T, dmp.dt, True, 1), -1)
    out["dmp_loss"], out["dmp_grad"] = core.dmp_trajectory_loss(sd, c(p_dmp), c(targets), lengths, dmp.dt, True, 1)
    out["dmp_vjp"] = core.dmp_rollout_vjp(sd, c(p_dmp), dmp.dt, c(targets), 1)
    out["al_rollout"] = core.aldmp_rollout(sa, c(p_al), c(grid), lengths, False, 1)
    out["al_loss"], out["al_grad"] = core.aldmp_path_loss(sa, c(p_al), c(grid), lengths, c(targets), True, 1)
    demos = c(out["dmp_rollout"][..., :2])
    out["dmp_fit"] = core.dmp_fit(sd, demos, np.full(len(demos), T, np.int64), dmp.dt, dmp.ridge, dmp.goal_floor,
                                  False, 1)
    pts = np.concatenate(paths)
    offsets = np.cumsum([0] + [len(p) for p in paths]).astype(np.int64)
    rev = np.ascontiguousarray(np.concatenate([p[::-1] for p in paths]))
    out["dtw"] = core.dtw_distances(pts, offsets, rev, offsets, -1, 1, 1)
    return out


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_every_runnable_level_computes_what_the_baseline_computes(dtype):
    levels = _core.runnable()
    if levels == ["native"]:
        pytest.skip("a native build has one level")
    ref = _outputs(_core.load("baseline"), dtype)
    assert all(np.isfinite(r).all() for r in ref.values())
    for level in levels[1:]:
        got = _outputs(_core.load(level), dtype)
        for name, r in ref.items():
            if level == "x86-64-v2":
                assert np.array_equal(got[name], r), (level, name)
            else:
                tol = 1e-12 if dtype == np.float64 or name == "dtw" else 1e-5  # DTW is float64 at every dtype
                assert np.abs(got[name] - r).max() <= tol * max(1.0, float(np.abs(r).max())), (level, name)


def test_a_level_is_chosen_by_the_environment_and_an_unknown_one_refused():
    env = {**os.environ, "PYTHONPATH": str(Path(dmptools.__file__).parents[1])}
    code = "from dmptools import _core; print(_core.kernel_level)"
    run = lambda level: subprocess.run([sys.executable, "-c", code], env={**env, _core.ENV: level},
                                       capture_output=True, text=True)
    if _core.runnable() != ["native"]:
        assert run("baseline").stdout.strip() == "baseline"
    r = run("x86-64-v9")
    assert r.returncode != 0 and "DMPTOOLS_KERNELS=x86-64-v9: this installation runs" in r.stderr


@pytest.mark.parametrize("float32", [False, True])
def test_the_fma_peak_of_every_level_computes_its_chains(float32):
    """The benchmarks' FMA-rate probe does the work it claims: fma_peak_chains registers of
    lanes_per_register lanes, chain j starting at j // 2 + 1 and stepping x -> 0.999999 x + 1e-7,
    summed (checked against the closed form, so the compiler cannot have dropped a chain)."""
    n = 1000
    for level in _core.runnable():
        core = _core.load(level)
        lanes = core.lanes_per_register["float32" if float32 else "float64"]
        a, b = (np.float32(0.999999), np.float32(1e-7)) if float32 else (0.999999, 1e-7)
        a, b = float(a), float(b)
        starts = np.repeat(np.arange(1, core.fma_peak_chains // 2 + 1), 2)  # two registers per lane vector
        expected = lanes * sum(s * a**n + b * (1 - a**n) / (1 - a) for s in starts)
        assert core.fma_peak(n, float32) == pytest.approx(expected, rel=1e-4 if float32 else 1e-12), level
        with pytest.raises(ValueError, match="iterations must be >= 0"):
            core.fma_peak(-1)
