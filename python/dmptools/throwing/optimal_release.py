"""The release posture of least weighted joint velocity that hits a target (3.24), for many targets.

For a release posture q and an arrival angle alpha, (3.22)-(3.23) give the ball velocity at the
release point p(q); the joint velocities are qd = J(q)^+ v, and (3.24) minimises |W qd|^2 with
W = diag(1 / qd_max) over q within its limits and alpha in [-90, -35] deg.

The problem is not convex: a single start misses the best minimum for a third to a half of the
targets. dmptools evaluates a grid of starts for every target at once, refines the best few by a
batched, projected Levenberg-Marquardt iteration on the residuals W qd (one damping factor per
start), and keeps the best. Everything is vectorised over targets and uses the arm's own
kinematics (``Arm.fk``, ``Arm.jacobian``) and the release of ``ballistics.release``.

The best minimum is not continuous in the target: where two branches of solutions cross (the
shoulder at its limit or not, the wrist flipped), neighbouring targets take different branches and
the release posture jumps by more than 2 rad between targets 2 cm apart, so the dataset's DMPs are not
a smooth function of the target, which GPR (3.12) and the latent spaces assume. For a grid of
targets, :func:`continue_release` therefore follows one branch: from the grid's centre it refines
each target from the solution of an already solved neighbour (continuation), and
:func:`neighbour_changes` measures what remains.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dmptools.throwing.arm import Arm
from dmptools.throwing.ballistics import release

STEP_M = 0.025  # m: the largest target step of the continuation (the 48 per metre grid takes one step)
ALPHA_RANGE = (-89.5 * math.pi / 180, -35 * math.pi / 180)  # (3.24); -90 itself makes tan infinite


@dataclass
class Release:
    """Per target: posture q (n, 3), joint velocities qd (n, 3), arrival angle alpha, release
    angle alpha_r and speed v0, the cost |W qd|^2, and whether a finite solution was found."""

    q: np.ndarray
    qd: np.ndarray
    alpha: np.ndarray
    alpha_r: np.ndarray
    v0: np.ndarray
    cost: np.ndarray
    found: np.ndarray


def _evaluate(arm: Arm, q: np.ndarray, alpha: np.ndarray, target: np.ndarray):
    """cost (B,), qd (B, 3), alpha_r, v0 for postures q (B, 3), angles (B,), targets (B, 2):
    the release of (3.22)-(3.23) from the ball's position p(q), then qd = J^+ v."""
    J = arm.jacobian(q)  # (B, 2, 3)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        alpha_r, v0 = release(arm.fk(q), target, alpha)  # v0 is NaN where no throw exists
        v = v0[:, None] * np.stack([np.cos(alpha_r), np.sin(alpha_r)], -1)
        jx, jy = J[:, 0], J[:, 1]  # qd = J^T (J J^T)^-1 v, the 2 x 2 inverse written out (singular: inf)
        a, b, c = (jx * jx).sum(-1), (jx * jy).sum(-1), (jy * jy).sum(-1)
        det = a * c - b * b
        ux, uy = (c * v[:, 0] - b * v[:, 1]) / det, (a * v[:, 1] - b * v[:, 0]) / det
        qd = jx * ux[:, None] + jy * uy[:, None]
        cost = ((qd / np.asarray(arm.qd_max)) ** 2).sum(-1)
    cost = np.where(np.isfinite(cost), cost, np.inf)
    return cost, qd, alpha_r, v0


def _seeds(arm: Arm, per_joint: int, angles: int) -> np.ndarray:
    """A grid of starts (S, 4): postures inside the joint limits times arrival angles."""
    axes = [np.linspace(lo + 0.05 * (hi - lo), hi - 0.05 * (hi - lo), per_joint)
            for lo, hi in zip(arm.q_min, arm.q_max)]
    axes.append(np.linspace(ALPHA_RANGE[0] + 0.1, ALPHA_RANGE[1] - 0.05, angles))
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 4)


def solve_release(arm: Arm, targets, per_joint: int = 6, angles: int = 4, keep: int = 4, iters: int = 100,
                  chunk: int = 2048) -> Release:
    """Solves (3.24) for every target (n, 2) = (distance, height) in metres."""
    targets = np.asarray(targets, dtype=np.float64)
    if targets.ndim != 2 or targets.shape[1] != 2 or not np.all(np.isfinite(targets)):
        raise ValueError(f"targets must be a finite (n, 2) array of (distance, height), got shape {targets.shape}")
    seeds = _seeds(arm, per_joint, angles)
    lo = np.array([*arm.q_min, ALPHA_RANGE[0]])
    hi = np.array([*arm.q_max, ALPHA_RANGE[1]])
    out = []
    for start in range(0, len(targets), chunk):
        tg = targets[start : start + chunk]
        n = len(tg)
        # every seed for every target of the chunk; keep the best few per target
        x = np.tile(seeds, (n, 1))
        cost = _evaluate(arm, x[:, :3], x[:, 3], np.repeat(tg, len(seeds), 0))[0].reshape(n, len(seeds))
        k = min(keep, len(seeds))
        best = np.argsort(cost, axis=1, kind="stable")[:, :k]  # (n, k)
        x = seeds[best].reshape(-1, 4)
        t_rep = np.repeat(tg, k, 0)
        x = _refine(arm, x, t_rep, lo, hi, iters)
        cost, qd, alpha_r, v0 = _evaluate(arm, x[:, :3], x[:, 3], t_rep)
        pick = cost.reshape(n, k).argmin(1) + np.arange(n) * k
        out.append([v[pick] for v in (x[:, :3], qd, x[:, 3], alpha_r, v0, cost)])
    q, qd, alpha, alpha_r, v0, cost = (np.concatenate(parts) for parts in zip(*out))
    return Release(q, qd, alpha, alpha_r, v0, cost, np.isfinite(cost))


def _residuals(arm: Arm, x: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """W qd (B, 3): the cost is its squared norm; inf rows where no throw exists."""
    cost, qd, _, _ = _evaluate(arm, x[:, :3], x[:, 3], targets)
    return np.where(np.isfinite(cost)[:, None], qd / np.asarray(arm.qd_max), np.inf)


def _refine(arm: Arm, x: np.ndarray, targets: np.ndarray, lo, hi, iters: int) -> np.ndarray:
    """Projected Levenberg-Marquardt on the residuals W qd, one damping factor per start: the
    cost has long curved valleys in which gradient steps crawl."""
    lam = np.full(len(x), 1e-2)
    r = _residuals(arm, x, targets)
    cost = (r**2).sum(1)
    eye = np.eye(4)
    h = 1e-6
    for _ in range(iters):
        with np.errstate(invalid="ignore"):
            J = np.stack([(_residuals(arm, x + h * eye[k], targets) - _residuals(arm, x - h * eye[k], targets))
                          / (2 * h) for k in range(4)], axis=2)  # (B, 3, 4)
        ok = np.isfinite(J).all(axis=(1, 2)) & np.isfinite(cost)
        J = np.where(ok[:, None, None], J, 0.0)
        rr = np.where(ok[:, None], r, 0.0)
        grad = np.einsum("bij,bi->bj", J, rr)
        # variables held at a bound by the gradient leave the step: it moves along the bound
        active = ((x <= lo) & (grad > 0)) | ((x >= hi) & (grad < 0))
        J = np.where(active[:, None, :], 0.0, J)
        A = J.transpose(0, 2, 1) @ J
        A = A + lam[:, None, None] * (np.maximum(np.diagonal(A, axis1=1, axis2=2), 1e-12)[:, :, None] * eye)
        A = A + active[:, :, None] * eye  # a unit pivot for the held variables (their gradient is 0 now)
        delta = np.linalg.solve(A + 1e-12 * eye, -np.einsum("bij,bi->bj", J, rr)[:, :, None])[:, :, 0]
        trial = np.minimum(np.maximum(x + delta, lo), hi)
        r_trial = _residuals(arm, trial, targets)
        c_trial = (r_trial**2).sum(1)
        better = ok & (c_trial < cost)
        x = np.where(better[:, None], trial, x)
        r = np.where(better[:, None], r_trial, r)
        cost = np.where(better, c_trial, cost)
        lam = np.clip(np.where(better, lam * 0.3, lam * 4.0), 1e-9, 1e9)
    return x


def continue_release(arm: Arm, targets, shape: tuple[int, int], iters: int = 30) -> Release:
    """(3.24) on a grid of targets (``shape`` = rows, columns, row-major as ``target_grid``
    gives them), following one branch of solutions: the best minimum at the target nearest the
    grid's centre (where it has one), then, wave by wave, every target refined from the solution
    of an already solved 4-neighbour. Targets the waves do not reach (cut off by targets without
    a throw) get their best minimum (:func:`solve_release`)."""
    targets = np.asarray(targets, dtype=np.float64)
    rows, cols = shape
    if targets.shape != (rows * cols, 2):
        raise ValueError(f"targets must be the {rows} x {cols} grid as (n, 2), got shape {targets.shape}")
    lo, hi = np.array([*arm.q_min, ALPHA_RANGE[0]]), np.array([*arm.q_max, ALPHA_RANGE[1]])
    grid = np.arange(rows * cols).reshape(rows, cols)
    r, c = np.divmod(np.arange(rows * cols), cols)
    x = np.zeros((rows * cols, 4))
    solved = np.zeros(rows * cols, bool)
    for centre in np.argsort((r - (rows - 1) / 2) ** 2 + (c - (cols - 1) / 2) ** 2, kind="stable")[:9]:
        first = solve_release(arm, targets[centre : centre + 1])
        if first.found[0]:
            x[centre], solved[centre] = (*first.q[0], first.alpha[0]), True
            break
    tried = solved.copy()
    while solved.any():
        # the unsolved targets beside a solved one, each with the first solved neighbour
        # (left, right, below, above) as its start
        src = np.full(rows * cols, -1)
        for dr, dc in ((0, -1), (0, 1), (-1, 0), (1, 0)):
            rr, cc = r + dr, c + dc
            inside = (rr >= 0) & (rr < rows) & (cc >= 0) & (cc < cols)
            nb = np.where(inside, grid[np.clip(rr, 0, rows - 1), np.clip(cc, 0, cols - 1)], 0)
            take = inside & (src < 0) & ~tried & solved[nb]
            src[take] = nb[take]
        wave = np.flatnonzero(src >= 0)
        if len(wave) == 0:
            break
        tried[wave] = True
        # homotopy from the neighbour's target to this one in steps of at most STEP_M, so that a
        # coarse grid follows the branch as a fine one does
        steps = max(1, int(np.ceil(np.abs(targets[wave] - targets[src[wave]]).max() / STEP_M - 1e-9)))
        y = x[src[wave]]
        for k in range(1, steps + 1):
            between = targets[src[wave]] + (targets[wave] - targets[src[wave]]) * (k / steps)
            y = _refine(arm, y, between, lo, hi, iters)
        ok = np.isfinite(_evaluate(arm, y[:, :3], y[:, 3], targets[wave])[0])
        x[wave[ok]] = y[ok]
        solved[wave[ok]] = True
    rest = np.flatnonzero(~solved)
    if len(rest):
        best = solve_release(arm, targets[rest])
        x[rest] = np.column_stack([best.q, best.alpha])
    cost, qd, alpha_r, v0 = _evaluate(arm, x[:, :3], x[:, 3], targets)
    return Release(x[:, :3], qd, x[:, 3], alpha_r, v0, cost, np.isfinite(cost))


def neighbour_changes(values: np.ndarray, shape: tuple[int, int], keep: np.ndarray | None = None) -> np.ndarray:
    """The largest change of ``values`` (n, k) between each two 4-neighbours of the grid
    ``shape`` that are both kept (``keep`` (n,), default all): the smoothness of a solution over
    the targets."""
    v = np.asarray(values, np.float64).reshape(*shape, -1)
    k = np.ones(shape, bool) if keep is None else np.asarray(keep, bool).reshape(shape)
    return np.concatenate([np.abs(np.diff(v, axis=a)).max(-1)[np.take(k, range(1, shape[a]), a)
                                                              & np.take(k, range(shape[a] - 1), a)] for a in (0, 1)])
