"""Reward-weighted policy learning with importance sampling (3.2.1, 3.3.1, 3.5.2.1), in the DMP
parameter space or a latent space.

Each rollout executes theta* = theta + eps (3.9), eps ~ N(0, diag(sigma^2)), every fifth rollout
without noise; the reward is exp(-d^2) with d the shortest distance between the ball's flight and
the target, in metres (3.33); a throw the robot cannot execute (a joint position or velocity limit
violated) counts as a 10 m miss. The next theta is the reward-weighted mean of the ``m_best`` best
rollouts so far (3.8); sigma shrinks to 98 % after every rollout. Autoencoder latent values are
kept in [-1, 1] (tanh). A run stops at a hit (d < 2 cm) or after ``max_rollouts``. With the
simulator's ``"contact"`` holder a rollout can lose the ball before the throw (3.5.2.1: the robot
"loses the ball before making the actual throw"); that is no throw, so it counts as the 10 m miss
of a throw that cannot be executed, and never as a hit, wherever the dropped ball went.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dmptools.throwing.sim import ThrowSimulator

PENALTY_M = 10.0  # the miss assigned to a throw the robot cannot execute (3.5.2.2) or that lost the ball


def reward(miss):
    """(3.33): exp(-d^2), d in metres."""
    return np.exp(-np.asarray(miss, dtype=np.float64) ** 2)


@dataclass
class RLRun:
    misses: np.ndarray        # (n,) the miss of every rollout, m
    first_hit: int | None     # the rollout (counted from 1) that first hit, or None
    theta: np.ndarray         # the final estimate
    lost: np.ndarray          # (n,) whether each rollout lost the ball before the throw (holder "contact")


def executable(sim: ThrowSimulator, spec, params: np.ndarray) -> bool:
    """Whether the DMP's rollout stays within the arm's joint position and velocity limits."""
    if not np.all(np.isfinite(params)):
        return False
    tau = params[spec.tau_index]
    if not (spec.dt < tau < 10.0):
        return False
    y, yd, _ = spec.rollout(params, int(round(tau / spec.dt)) + 1, derivatives=True)
    return bool(sim.arm.within_limits(y, yd).all())


def rl_run(sim: ThrowSimulator, spec, theta0: np.ndarray, sigma0, target, decode: Callable = lambda x: x,
           bounds: tuple[float, float] | None = None, seed: int = 0, max_rollouts: int = 100, m_best: int = 5,
           decay: float = 0.98, hit: float = 0.02) -> RLRun:
    """One learning session from theta0 (k,) with exploration noise sigma0 (scalar or (k,))."""
    rng = np.random.default_rng(seed)
    theta = np.asarray(theta0, dtype=np.float64).copy()
    sigma = np.broadcast_to(np.asarray(sigma0, dtype=np.float64), theta.shape).copy()
    target = np.asarray(target, dtype=np.float64)
    tried, rewards, misses, lost = [], [], [], []
    first_hit = None
    for n in range(max_rollouts):
        eps = np.zeros_like(theta) if n % 5 == 4 else rng.normal(0.0, sigma)
        star = theta + eps
        if bounds is not None:
            star = np.clip(star, *bounds)
        params = decode(star[None])[0]
        res = sim.throw_dmp(params, spec, target=target) if executable(sim, spec, params) else None
        gone = res is not None and res.lost
        miss = PENALTY_M if res is None or gone else res.miss
        lost.append(gone)
        tried.append(star)
        misses.append(miss)
        rewards.append(float(reward(miss)))
        if miss < hit:
            first_hit = n + 1
            theta = star
            break
        best = np.argsort(rewards)[::-1][:m_best]
        w = np.asarray(rewards)[best]
        if w.sum() > 0:
            theta = (w[:, None] * np.asarray(tried)[best]).sum(0) / w.sum()  # (3.8)
        sigma *= decay
    return RLRun(np.asarray(misses), first_hit, theta, np.asarray(lost, dtype=bool))
