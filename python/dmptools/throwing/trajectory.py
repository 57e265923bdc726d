"""The throwing movement (3.25-3.27): a fifth-order polynomial per joint from rest to the release
state (y_r, yd_r) at t_r, with zero acceleration at release and zero velocity at t_end.

(3.26) asks for t_r and t_end that put the holder level at the start (sum of the joints = 3 pi / 4).
With the ratio t_r / t_end fixed that has a closed-form solution, and (3.26) alone does not fix the
ratio (a whole curve of (t_r, t_end) levels the holder): dmptools uses t_end = 2 t_r.
"""

from __future__ import annotations

import numpy as np

MIN_DURATION = 0.3  # t_end >= 0.3 s (3.26)


def _coefficients(t_r, t_end):
    r = t_r / t_end
    k = (r - 1.0) ** 2
    c0 = t_r * (0.4 * r**2 - 14.0 / 15.0 * r + 0.5) / k
    a3 = (1.0 - 4.0 / 3.0 * r) / (t_r**2 * k)
    a4 = (2.0 * r**2 - 1.0) / (2.0 * t_r**3 * k)
    a5 = (2.0 - 3.0 * r) / (5.0 * t_end * t_r**3 * k)
    return c0, a3, a4, a5


def start_of_throw(y_r, yd_r, t_r, t_end) -> np.ndarray:
    """y(0) (..., 3) of the throw (3.27)."""
    c0, *_ = _coefficients(np.asarray(t_r, float), np.asarray(t_end, float))
    return np.asarray(y_r, float) - np.asarray(c0)[..., None] * np.asarray(yd_r, float)


def throw_polynomial(y_r, yd_r, t_r: float, t_end: float, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint positions, velocities and accelerations (n, 3) at times t (n,) (3.25); after t_end
    the arm rests where the polynomial stopped."""
    if not (0 < t_r < t_end):
        raise ValueError(f"need 0 < t_r < t_end, got t_r = {t_r}, t_end = {t_end}")
    y_r, yd_r = np.asarray(y_r, float), np.asarray(yd_r, float)
    c0, a3, a4, a5 = _coefficients(float(t_r), float(t_end))
    t_raw = np.asarray(t, float)[:, None]
    t = np.minimum(t_raw, t_end)
    moving = t_raw <= t_end
    y = (y_r - c0 * yd_r) + (a3 * t**3 + a4 * t**4 + a5 * t**5) * yd_r
    yd = np.where(moving, (3 * a3 * t**2 + 4 * a4 * t**3 + 5 * a5 * t**4) * yd_r, 0.0)
    ydd = np.where(moving, (6 * a3 * t + 12 * a4 * t**2 + 20 * a5 * t**3) * yd_r, 0.0)
    return y, yd, ydd


def throw_timing(y_r, yd_r, holder_up: float = 3 * np.pi / 4) -> tuple[np.ndarray, np.ndarray]:
    """t_r (...) and the residual tilt (...) of the holder at the start, for t_end = 2 t_r.

    With r = 1/2, (3.27) is y(0) = y_r - (8/15) t_r yd_r, so sum y(0) = holder_up gives
    t_r = (sum y_r - holder_up) / ((8/15) sum yd_r). Where that t_r is not positive or makes
    t_end < 0.3 s, the bound of (3.26) is taken (t_r = 0.15 s) and the tilt is what remains.
    """
    s_y, s_v = np.sum(y_r, axis=-1), np.sum(yd_r, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_r = (s_y - holder_up) / (8.0 / 15.0 * s_v)
    t_r = np.where(np.isfinite(t_r) & (t_r >= MIN_DURATION / 2), t_r, MIN_DURATION / 2)
    tilt = s_y - 8.0 / 15.0 * t_r * s_v - holder_up
    return t_r, tilt
