"""Shared fixtures: random parameter sets and smooth demonstrations; how the suite runs in parallel."""

from __future__ import annotations

import os

import numpy as np
import pytest
import torch

from dmptools.timing import quintic_schedule

# The test command runs the test files in parallel processes (pytest-xdist, ``-n auto --dist
# loadfile`` in pyproject.toml: each file on one worker, so its module fixtures are built once).
# Each worker, and each process it starts, computes on one thread unless OMP_NUM_THREADS says
# otherwise: two one-thread processes outrun one two-thread process on a 2-core machine, and
# workers that each take every core would contend for them.
if os.environ.get("PYTEST_XDIST_WORKER") and "OMP_NUM_THREADS" not in os.environ:
    os.environ["OMP_NUM_THREADS"] = "1"
    torch.set_num_threads(1)

MAX_WORKERS = 4  # more buys little: the longest file (test_reproduce.py) takes a third of the suite
# The files that take longest (minutes each on one core), handed out first: a worker that picks
# one of them up last would leave the others idle at the end (longest first by reasoning; its
# share of the 18.9 -> 10.8 min was not measured apart from the other changes).
LONGEST_FIRST = ("test_reproduce.py", "test_cli_bad_input.py", "test_legibility.py", "test_evaluation.py",
                 "test_throwing_latent.py")


def pytest_xdist_auto_num_workers(config) -> int:
    """``-n auto``: one worker per core this process may use, at most ``MAX_WORKERS``."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(MAX_WORKERS, cores))


def pytest_collection_modifyitems(config, items) -> None:
    """The ``LONGEST_FIRST`` files first, in that order; every file's tests in their own order."""
    rank = {name: k for k, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))


def random_dmp_params(spec, batch: int, n_steps: int, seed: int, dtype=torch.float64) -> torch.Tensor:
    """Weights of the size digits need (tens to hundreds), tau around the rollout duration."""
    g = torch.Generator().manual_seed(seed)
    d, N = spec.n_dims, spec.n_basis
    w = 80 * torch.randn(batch, d * N, generator=g, dtype=torch.float64)
    tau = (n_steps - 1) * spec.dt * (0.6 + 0.8 * torch.rand(batch, 1, generator=g, dtype=torch.float64))
    ends = 10 * torch.randn(batch, 2 * d, generator=g, dtype=torch.float64)
    return torch.cat([w, tau, ends], dim=1).to(dtype)


def random_aldmp_params(spec, batch: int, seed: int, dtype=torch.float64) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    d, N = spec.n_dims, spec.n_basis
    w = 300 * torch.randn(batch, d * N, generator=g, dtype=torch.float64)
    rest = 10 * torch.randn(batch, 2 * d, generator=g, dtype=torch.float64)
    dy0 = 40 * torch.randn(batch, d, generator=g, dtype=torch.float64)
    return torch.cat([w, rest, dy0], dim=1).to(dtype)


def random_grids(batch: int, n_max: int, lengths, seed: int, dtype=torch.float64) -> torch.Tensor:
    """Non-uniform, strictly increasing grids from 0 to 1 within each length, zero padding after."""
    g = torch.Generator().manual_seed(seed)
    grid = torch.zeros(batch, n_max, dtype=dtype)
    for b, n in enumerate(lengths):
        steps = 0.2 + torch.rand(int(n) - 1, generator=g, dtype=torch.float64)
        grid[b, 1:n] = (torch.cumsum(steps, 0) / steps.sum()).to(dtype)
    return grid


def shape_curve(name: str, u: np.ndarray) -> np.ndarray:
    """Planar test curves in pixels, parameterised by u in [0, 1]."""
    a = 2 * np.pi * u
    if name == "circle":  # closed: ends where it starts, like a 0
        return np.stack([20 + 10 * np.cos(a), 20 + 10 * np.sin(a)], -1)
    if name == "eight":  # closed figure eight, like an 8
        return np.stack([20 + 7 * np.sin(2 * a), 20 - 12 * np.cos(a)], -1)
    if name == "s-curve":  # open
        return np.stack([10 + 20 * u, 20 + 8 * np.sin(1.25 * a)], -1)
    raise ValueError(name)


def demo(name: str, duration: float = 3.0, dt: float = 0.01) -> np.ndarray:
    """The curve traversed with the quintic schedule (starts and ends at rest), (T, 2)."""
    _, s, _, _ = quintic_schedule(duration, dt)
    return shape_curve(name, s)


def assert_rows_close(got: torch.Tensor, ref: torch.Tensor, tol: float) -> None:
    """Every row of got (B, P) within tol of ref, relative to that row's largest entry."""
    err = ((got.double() - ref).abs() / ref.abs().amax(1, keepdim=True)).max().item()
    assert err < tol, f"max row-relative error {err:.2e} >= {tol:.0e}"


@pytest.fixture(params=[False, True], ids=["unscaled", "scaled"])
def scale_forcing(request) -> bool:
    return request.param
