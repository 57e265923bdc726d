"""Drag-free ball flight (3.20-3.21) and the release that hits a target (3.22-3.23).

Positions in metres in the base frame (x forward, y up), angles in radians, g = 9.81 m/s^2.
"""

from __future__ import annotations

import numpy as np

G = 9.81


def flight(p_r, v_r, t) -> np.ndarray:
    """Ball positions (..., n, 2) at times t (n,) after release from p_r (..., 2) with velocity v_r (..., 2) (3.20)."""
    p_r, v_r, t = np.asarray(p_r, float), np.asarray(v_r, float), np.asarray(t, float)
    gravity = np.array([0.0, -0.5 * G])
    return p_r[..., None, :] + t[:, None] * v_r[..., None, :] + (t**2)[:, None] * gravity


def height_at(p_r, v_r, x) -> np.ndarray:
    """Height of the ball's parabola (3.21) at horizontal position x (...)."""
    p_r, v_r = np.asarray(p_r, float), np.asarray(v_r, float)
    dx = np.asarray(x, float) - p_r[..., 0]
    vx, vy = v_r[..., 0], v_r[..., 1]
    return p_r[..., 1] + dx * vy / vx - 0.5 * G * dx**2 / vx**2


def release(p_r, target, alpha) -> tuple[np.ndarray, np.ndarray]:
    """Release angle alpha_r (3.22) and speed v0 (3.23) that take a ball from p_r (..., 2) to the
    target (d, h) (..., 2), arriving there at the angle ``alpha`` (< 0: descending).

    Returns (alpha_r, v0); v0 is NaN where no such throw exists (the target is not beyond the
    release point, or the requested arrival angle cannot be reached from there).
    """
    p_r, target, alpha = np.asarray(p_r, float), np.asarray(target, float), np.asarray(alpha, float)
    dx = target[..., 0] - p_r[..., 0]
    dy = target[..., 1] - p_r[..., 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        alpha_r = np.arctan(2 * dy / dx - np.tan(alpha))
        denom = 2 * (np.tan(alpha) * dx - dy) * np.cos(alpha_r) ** 2
        v0 = np.sqrt(-G * dx**2 / denom)
    v0 = np.where((dx > 0) & (denom < 0), v0, np.nan)
    return alpha_r, v0
