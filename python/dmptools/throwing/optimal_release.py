"""The release posture of least weighted joint velocity that hits a target (3.24), for many targets.

For a release posture q and an arrival angle alpha, (3.22)-(3.23) give the ball velocity at the
release point p(q); the joint velocities are qd = J(q)^+ v, and (3.24) minimises |W qd|^2 with
W = diag(1 / qd_max) over q within its limits and alpha in [-90, -35] deg.

The problem is not convex: a single start misses the best minimum for a third to a half of the
targets. dmptools evaluates a grid of starts for every target at once, refines the best few by a
batched, projected Levenberg-Marquardt iteration on the residuals W qd (float64, one damping
factor per start), and keeps the best. Everything is vectorised over targets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from dmptools.throwing.arm import Arm
from dmptools.throwing.ballistics import G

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


def _evaluate(arm: Arm, q: torch.Tensor, alpha: torch.Tensor, target: torch.Tensor):
    """cost (B,), qd (B, 3), alpha_r, v0 for postures q (B, 3), angles (B,), targets (B, 2)."""
    phi = torch.cumsum(q, dim=-1)
    links = torch.tensor(arm.links, dtype=q.dtype)
    sx, cx = links * torch.sin(phi), links * torch.cos(phi)
    p = torch.stack([-sx.sum(-1), arm.shoulder_height + cx.sum(-1)], -1)  # the frame of dmptools.throwing.arm
    jx = -torch.flip(torch.cumsum(torch.flip(cx, [-1]), -1), [-1])   # dp_x / dq_j
    jy = -torch.flip(torch.cumsum(torch.flip(sx, [-1]), -1), [-1])   # dp_y / dq_j
    dx, dy = target[:, 0] - p[:, 0], target[:, 1] - p[:, 1]
    tan_a = torch.tan(alpha)
    alpha_r = torch.atan(2 * dy / dx - tan_a)
    denom = 2 * (tan_a * dx - dy) * torch.cos(alpha_r) ** 2
    feasible = (dx > 0) & (denom < 0)
    v0 = torch.sqrt(torch.where(feasible, -G * dx**2 / torch.where(feasible, denom, -1.0), 1.0))
    vx, vy = v0 * torch.cos(alpha_r), v0 * torch.sin(alpha_r)
    # qd = J^T (J J^T)^-1 v, the 2 x 2 inverse written out
    a, b, c = (jx * jx).sum(-1), (jx * jy).sum(-1), (jy * jy).sum(-1)
    det = a * c - b * b
    ux, uy = (c * vx - b * vy) / det, (a * vy - b * vx) / det
    qd = jx * ux[:, None] + jy * uy[:, None]
    cost = ((qd / torch.tensor(arm.qd_max, dtype=q.dtype)) ** 2).sum(-1)
    cost = torch.where(feasible & torch.isfinite(cost), cost, torch.full_like(cost, math.inf))
    return cost, qd, alpha_r, v0


def _seeds(arm: Arm, per_joint: int, angles: int) -> torch.Tensor:
    axes = [torch.linspace(lo + 0.05 * (hi - lo), hi - 0.05 * (hi - lo), per_joint, dtype=torch.float64)
            for lo, hi in zip(arm.q_min, arm.q_max)]
    axes.append(torch.linspace(ALPHA_RANGE[0] + 0.1, ALPHA_RANGE[1] - 0.05, angles, dtype=torch.float64))
    return torch.cartesian_prod(*axes)  # (S, 4)


def solve_release(arm: Arm, targets, per_joint: int = 6, angles: int = 4, keep: int = 4, iters: int = 100,
                  chunk: int = 2048) -> Release:
    """Solves (3.24) for every target (n, 2) = (distance, height) in metres."""
    targets = np.asarray(targets, dtype=np.float64)
    if targets.ndim != 2 or targets.shape[1] != 2 or not np.all(np.isfinite(targets)):
        raise ValueError(f"targets must be a finite (n, 2) array of (distance, height), got shape {targets.shape}")
    seeds = _seeds(arm, per_joint, angles)
    lo = torch.tensor([*arm.q_min, ALPHA_RANGE[0]], dtype=torch.float64)
    hi = torch.tensor([*arm.q_max, ALPHA_RANGE[1]], dtype=torch.float64)
    out = []
    with torch.no_grad():
        for start in range(0, len(targets), chunk):
            tg = torch.as_tensor(targets[start : start + chunk])
            n = len(tg)
            # every seed for every target of the chunk; keep the best few per target
            x = seeds.repeat(n, 1)
            t_rep = tg.repeat_interleave(len(seeds), 0)
            cost = _evaluate(arm, x[:, :3], x[:, 3], t_rep)[0].view(n, len(seeds))
            best = torch.topk(-cost, min(keep, len(seeds)), dim=1).indices  # (n, keep)
            x = seeds[best].reshape(-1, 4).clone()
            t_rep = tg.repeat_interleave(best.shape[1], 0)
            x = _refine(arm, x, t_rep, lo, hi, iters)
            cost, qd, alpha_r, v0 = _evaluate(arm, x[:, :3], x[:, 3], t_rep)
            pick = cost.view(n, -1).argmin(1) + torch.arange(n) * best.shape[1]
            out.append([v[pick].numpy() for v in (x[:, :3], qd, x[:, 3], alpha_r, v0, cost)])
    q, qd, alpha, alpha_r, v0, cost = (np.concatenate(parts) for parts in zip(*out))
    return Release(q, qd, alpha, alpha_r, v0, cost, np.isfinite(cost))


def _residuals(arm: Arm, x: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """W qd (B, 3): the cost is its squared norm; inf rows where no throw exists."""
    cost, qd, _, _ = _evaluate(arm, x[:, :3], x[:, 3], targets)
    r = qd / torch.tensor(arm.qd_max, dtype=x.dtype)
    return torch.where(torch.isfinite(cost)[:, None], r, torch.full_like(r, math.inf))


def _refine(arm: Arm, x: torch.Tensor, targets: torch.Tensor, lo, hi, iters: int) -> torch.Tensor:
    """Projected Levenberg-Marquardt on the residuals W qd, one damping factor per start: the
    cost has long curved valleys in which gradient steps crawl."""
    lam = torch.full((len(x),), 1e-2, dtype=x.dtype)
    r = _residuals(arm, x, targets)
    cost = (r**2).sum(1)
    eye = torch.eye(4, dtype=x.dtype)
    h = 1e-6
    for _ in range(iters):
        J = torch.stack([(_residuals(arm, x + h * eye[k], targets) - _residuals(arm, x - h * eye[k], targets)) / (2 * h)
                         for k in range(4)], dim=2)  # (B, 3, 4)
        ok = torch.isfinite(J).all(dim=(1, 2)) & torch.isfinite(cost)
        J = torch.where(ok[:, None, None], J, torch.zeros_like(J))
        rr = torch.where(ok[:, None], r, torch.zeros_like(r))
        grad = (J.transpose(1, 2) @ rr[:, :, None])[:, :, 0]
        # variables held at a bound by the gradient leave the step: it moves along the bound
        active = ((x <= lo) & (grad > 0)) | ((x >= hi) & (grad < 0))
        J = torch.where(active[:, None, :], torch.zeros_like(J), J)
        A = J.transpose(1, 2) @ J
        A = A + lam[:, None, None] * (torch.diagonal(A, dim1=1, dim2=2).clamp_min(1e-12)[:, :, None] * eye)
        A = A + active[:, :, None] * eye  # a unit pivot for the held variables (their gradient is 0 now)
        delta = torch.linalg.solve(A + 1e-12 * eye, -(J.transpose(1, 2) @ rr[:, :, None]))[:, :, 0]
        trial = torch.maximum(torch.minimum(x + delta, hi), lo)
        r_trial = _residuals(arm, trial, targets)
        c_trial = (r_trial**2).sum(1)
        better = ok & (c_trial < cost)
        x = torch.where(better[:, None], trial, x)
        r = torch.where(better[:, None], r_trial, r)
        cost = torch.where(better, c_trial, cost)
        lam = torch.where(better, lam * 0.3, lam * 4.0).clamp(1e-9, 1e9)
    return x
