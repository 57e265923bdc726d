"""Kinematic throws for a grid of targets (3.4.1): release (3.24), timing (3.26) and the joint
trajectory (3.25), kept only where the robot can execute it.

A throw is executable when the release exists, the holder can start level (3.26 with
t_end = 2 t_r), and the sampled trajectory stays within the joint position and velocity limits
with every joint and the ball above the floor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dmptools.limits import check_count, check_memory
from dmptools.throwing.arm import Arm
from dmptools.throwing.optimal_release import continue_release, solve_release
from dmptools.throwing.trajectory import throw_polynomial, throw_timing

THROW_BYTES = 16 << 10  # about what one throw takes while the dataset is made (trajectory, fit, rollout)
GRID = {"distance": (1.5, 4.5), "height": (0.0, 2.0), "per_metre": 48}  # 3.4.1
RELEASES = ("continued", "best")  # one branch of release solutions over a grid of targets, or each target's best
THROW_DT = 0.004  # s: the throws' sampling and their DMPs' Euler step (the DMP fit error falls linearly with it)


def grid_shape(distance=GRID["distance"], height=GRID["height"], per_metre: int = GRID["per_metre"]
               ) -> tuple[int, int]:
    """(heights, distances) of :func:`target_grid`: its rows and columns."""
    check_count("per_metre", per_metre, 1000)
    nd = int(round((distance[1] - distance[0]) * per_metre))
    nh = int(round((height[1] - height[0]) * per_metre))
    return max(nh, 1), max(nd, 1)


def target_grid(distance=GRID["distance"], height=GRID["height"], per_metre: int = GRID["per_metre"]) -> np.ndarray:
    """Targets (n, 2) = (distance, height), ``per_metre`` equally spaced points per metre in each
    dimension (3.4.1: 144 x 96 = 13,824 targets), distance varying fastest: rows of
    :func:`grid_shape`."""
    nh, nd = grid_shape(distance, height, per_metre)
    check_memory(f"{nd * nh:,} throws", nd * nh * THROW_BYTES)
    d = np.linspace(distance[0], distance[1], nd)
    h = np.linspace(height[0], height[1], nh)
    dd, hh = np.meshgrid(d, h)
    return np.column_stack([dd.ravel(), hh.ravel()])


@dataclass
class Throws:
    """Executable throws: targets (n, 2), release posture, velocities and times, the joint
    trajectories sampled every dt (a list of (T_j, 3)), and what happened to every grid target."""

    targets: np.ndarray
    q_r: np.ndarray
    qd_r: np.ndarray
    t_r: np.ndarray
    t_end: np.ndarray
    alpha: np.ndarray
    trajectories: list
    velocities: list
    reasons: dict  # rejection reason -> count, over all targets asked for
    kept: np.ndarray  # (n,) indices of the executable throws among the targets asked for


def generate_throws(arm: Arm, targets, dt: float = THROW_DT, tilt_tol: float = 1e-6,
                    floor_clearance: float = 0.0, shape: tuple[int, int] | None = None) -> Throws:
    """Throws for every target that the robot can execute (see the module docstring). With
    ``shape`` (rows, columns), ``targets`` is that grid and its releases follow one branch of
    solutions (:func:`continue_release`), so that the throws vary smoothly over it."""
    targets = np.asarray(targets, dtype=np.float64)
    r = solve_release(arm, targets) if shape is None else continue_release(arm, targets, shape)
    reasons = {"no release": 0, "release velocity over a limit": 0, "holder cannot start level": 0,
               "trajectory over a limit": 0, "below the floor": 0}
    keep = []
    trajs, vels = [], []
    t_r, tilt = throw_timing(r.q, r.qd, arm.holder_up)
    for j in range(len(targets)):
        if not r.found[j]:
            reasons["no release"] += 1
            continue
        if not arm.within_limits(r.q[j], r.qd[j]):
            reasons["release velocity over a limit"] += 1
            continue
        if abs(tilt[j]) > tilt_tol:
            reasons["holder cannot start level"] += 1
            continue
        t_end = 2 * t_r[j]
        n = int(np.ceil(t_end / dt - 1e-9)) + 1
        y, yd, _ = throw_polynomial(r.q[j], r.qd[j], t_r[j], t_end, np.arange(n) * dt)
        if not arm.within_limits(y, yd).all():
            reasons["trajectory over a limit"] += 1
            continue
        if not arm.above_floor(y, floor_clearance).all():
            reasons["below the floor"] += 1
            continue
        keep.append(j)
        trajs.append(y)
        vels.append(yd)
    keep = np.asarray(keep, dtype=np.int64)
    return Throws(targets[keep], r.q[keep], r.qd[keep], t_r[keep], 2 * t_r[keep], r.alpha[keep], trajs, vels,
                  reasons, keep)
