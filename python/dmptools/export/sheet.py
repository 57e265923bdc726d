"""A predicted movement made ready for a robot: on a sheet of paper in metres, at the robot's
control rate, with velocities and accelerations, inside its speed and acceleration limits.

The network writes in pixels of its page (x = column, y = row, down) at the primitive's own
sampling (dt = 0.01 s). :func:`robot_trajectory` maps that page onto the largest centred square
(for a square page) of the sheet (the **sheet frame**: origin at the sheet's bottom-left corner, x along its width to
the right, y along its height up, z out of the paper; metres), fits a cubic spline through the
movement's samples (at rest at t = 0, as every DMP starts; continuous acceleration), samples it
at ``rate`` Hz and, where the movement is faster than the limits allow, slows it uniformly in
time, t -> k t. For a DMP that is exactly a longer tau, k tau (2.1: tau scales time and leaves
the path alone); speed falls by k, acceleration by k^2. A limit is never exceeded silently: the
movement is slowed, or :class:`LimitError` says by how much it is too fast.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

MAX_RATE_HZ = 100_000.0  # a control rate far above any arm's; the samples of a 60 s movement then fit in memory
MAX_SHEET_M = 10.0  # a sheet larger than a wall is a unit mistake (millimetres given as metres)
SHEET_FRAME = ("sheet frame: origin at the sheet's bottom-left corner, x along its width (right), y along its "
               "height (up), z out of the paper; metres")
_PAPER = re.compile(r"^\s*([0-9.eE+-]+)\s*[xX\u00d7]\s*([0-9.eE+-]+)\s*(mm|cm|m)?\s*$")
_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}


class LimitError(ValueError):
    """A movement faster than a limit allows, where slowing it was not asked for; or limits or a
    sheet that make no sense."""


@dataclass(frozen=True)
class Sheet:
    """A sheet of paper, width x height in metres."""

    width: float
    height: float

    def __post_init__(self):
        for name in ("width", "height"):
            v = getattr(self, name)
            number = isinstance(v, (int, float)) and not isinstance(v, bool)
            if not (number and math.isfinite(v) and 0 < v <= MAX_SHEET_M):
                raise LimitError(f"the sheet's {name} must be a positive number of metres up to {MAX_SHEET_M:g}, "
                                 f"got {v!r} (give millimetres as e.g. 210x297mm)")


def parse_paper(text: str) -> Sheet:
    """``"0.1x0.1"`` (metres), ``"210x297mm"``, ``"21 x 29.7 cm"`` -> Sheet in metres."""
    m = _PAPER.match(str(text))
    try:
        if not m:
            raise ValueError
        scale = _UNITS[m.group(3) or "m"]
        return Sheet(float(m.group(1)) * scale, float(m.group(2)) * scale)
    except ValueError:
        raise LimitError(f"a sheet is WIDTHxHEIGHT with an optional unit m, cm or mm (metres by default), "
                         f"e.g. 0.1x0.1 or 210x297mm; got {text!r}") from None


@dataclass(frozen=True)
class Limits:
    """Peak speed (m/s) and acceleration (m/s^2) of the pen; None: no limit. ``slow``: a faster
    movement is slowed down to meet them (else LimitError)."""

    max_speed: float | None = None
    max_accel: float | None = None
    slow: bool = True

    def __post_init__(self):
        for name in ("max_speed", "max_accel"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or
                                  not (math.isfinite(v) and v > 0)):
                raise LimitError(f"{name.replace('_', '-')} must be a positive number, got {v!r}")


@dataclass
class RobotTrajectory:
    """Samples (n,) of time t (s) and (n, 2) of position, velocity and acceleration; in metres on
    the sheet (``unit`` "m") or in pixels of the page ("px") when no sheet was given."""

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    unit: str
    rate_hz: float
    time_scale: float       # k >= 1: the movement's duration (and a DMP's tau) times k
    metres_per_px: float | None
    frame: str

    @property
    def peak_speed(self) -> float:
        return float(np.linalg.norm(self.velocity, axis=1).max())

    @property
    def peak_accel(self) -> float:
        return float(np.linalg.norm(self.acceleration, axis=1).max())

    def columns(self) -> np.ndarray:
        """(n, 7): t, x, y, vx, vy, ax, ay."""
        return np.column_stack([self.t, self.position, self.velocity, self.acceleration])

    def summary(self) -> dict:
        return {"unit": self.unit, "rate_hz": self.rate_hz, "samples": len(self.t),
                "duration_s": float(self.t[-1]), "time_scale": self.time_scale,
                "metres_per_px": self.metres_per_px, "frame": self.frame,
                f"peak_speed_{self.unit}_per_s": self.peak_speed, f"peak_accel_{self.unit}_per_s2": self.peak_accel,
                f"end_speed_{self.unit}_per_s": float(np.linalg.norm(self.velocity[-1]))}


def _to_sheet(y: np.ndarray, page: tuple[int, int], sheet: Sheet) -> tuple[np.ndarray, float]:
    """Page pixels (n, 2) (x right, y down) -> sheet metres (x right, y up), and metres per pixel:
    the page fills the largest centred rectangle of its own shape that fits on the sheet."""
    w_px, h_px = page
    s = min(sheet.width / w_px, sheet.height / h_px)
    x0, y0 = (sheet.width - s * w_px) / 2, (sheet.height - s * h_px) / 2
    return np.column_stack([x0 + s * y[:, 0], sheet.height - (y0 + s * y[:, 1])]), s


def _peaks(spline: CubicSpline) -> tuple[float, float]:
    """Peak speed and acceleration of the spline over its knots' span, exact to rounding, so that a
    movement slowed to meet a limit meets it at every instant, whatever the output's sampling.
    The speed's square on a segment is a quartic: its peak lies at an end or at a real root of the
    cubic d|v|^2/ds in the segment. The acceleration is piecewise linear: its peak lies on a knot."""
    c, x = spline.c, spline.x  # c (4, segments, d): c0 s^3 + c1 s^2 + c2 s + c3, s from the knot
    a, b, e = 3 * c[0], 2 * c[1], c[2]  # v(s) = a s^2 + b s + e
    cubic = np.stack([(2 * a * a).sum(-1), (3 * a * b).sum(-1), (b * b + 2 * a * e).sum(-1), (b * e).sum(-1)], 1)
    times = [x]  # the knots, x[-1] = duration among them
    for i, coef in enumerate(cubic):  # (1/2) d|v|^2/ds, per segment
        # every root's real part: a near-double root may come out complex, and a point of the
        # segment that is no peak only adds a candidate below the peak
        s = np.roots(coef).real
        times.append(x[i] + s[(s > 0) & (s < x[i + 1] - x[i])])
    return (float(np.linalg.norm(spline(np.concatenate(times), 1), axis=1).max()),
            float(np.linalg.norm(spline(x, 2), axis=1).max()))


def check_options(sheet: Sheet | None, rate: float | None, limits: Limits) -> None:
    """Refuses, before any work, a rate that is not a positive number of Hz up to MAX_RATE_HZ
    (None: the movement's own) and limits without a sheet (they are in metres)."""
    if rate is not None and (isinstance(rate, bool) or not isinstance(rate, (int, float)) or
                             not (math.isfinite(rate) and 0 < rate <= MAX_RATE_HZ)):
        raise LimitError(f"the rate must be a positive number of Hz up to {MAX_RATE_HZ:,.0f}, got {rate!r}")
    if sheet is None and (limits.max_speed is not None or limits.max_accel is not None):
        raise LimitError("speed and acceleration limits are in metres: give the sheet (--paper) too")


def robot_trajectory(t: np.ndarray, y: np.ndarray, page: tuple[int, int], sheet: Sheet | None = None,
                     rate: float | None = None, limits: Limits = Limits()) -> RobotTrajectory:
    """The movement (t (n,) s, y (n, 2) page px) on ``sheet`` at ``rate`` Hz (default: its own
    sampling), inside ``limits`` (which need a sheet: they are in metres)."""
    t, y = np.asarray(t, np.float64), np.asarray(y, np.float64)
    if t.ndim != 1 or y.shape != (len(t), 2) or len(t) < 2:
        raise ValueError(f"a movement is t (n,) and y (n, 2) with n >= 2, got {t.shape} and {y.shape}")
    if not (np.isfinite(t).all() and np.isfinite(y).all()) or not (np.diff(t) > 0).all() or t[0] != 0:
        raise ValueError("a movement's times must start at 0 and increase, and its samples be finite")
    check_options(sheet, rate, limits)
    rate = 1.0 / float(np.median(np.diff(t))) if rate is None else rate
    if sheet is not None:
        pos, scale = _to_sheet(y, page, sheet)
        unit, frame = "m", SHEET_FRAME
    else:
        pos, scale = y, None
        unit, frame = "px", f"pixels of the {page[0]} x {page[1]} px page, x = column, y = row (down)"
    spline = CubicSpline(t, pos, bc_type=((1, np.zeros(2)), "not-a-knot"))  # a DMP starts at rest
    duration = float(t[-1])
    speed, accel = _peaks(spline)
    k = max(1.0, speed / limits.max_speed if limits.max_speed else 1.0,
            math.sqrt(accel / limits.max_accel) if limits.max_accel else 1.0)
    if k > 1.0:
        if not limits.slow:
            too = []
            if limits.max_speed and speed > limits.max_speed:
                too.append(f"its peak speed is {speed:.4g} m/s (--max-speed {limits.max_speed:g})")
            if limits.max_accel and accel > limits.max_accel:
                too.append(f"its peak acceleration {accel:.4g} m/s^2 (--max-accel {limits.max_accel:g})")
            raise LimitError(f"the movement is too fast for the limits: {' and '.join(too)}; slowing it by "
                             f"{k:.3f}x (a tau of {k:.3f} times the predicted one) would meet them")
        k *= 1.0 + 1e-9  # the peaks are met, not grazed from above by rounding
    n = math.ceil(k * duration * rate - 1e-9) + 1  # the whole movement: the last sample at or past its end
    tk = np.arange(n) / rate
    s = np.minimum(tk / k, duration)  # a last sample past the end holds the end: no extrapolation
    out = RobotTrajectory(tk, spline(s), spline(s, 1) / k, spline(s, 2) / k**2, unit, float(rate), float(k),
                          scale, frame)
    if limits.max_speed and out.peak_speed > limits.max_speed or limits.max_accel and out.peak_accel > limits.max_accel:
        raise LimitError(f"internal: the slowed movement still peaks at {out.peak_speed:.4g} m/s, "
                         f"{out.peak_accel:.4g} m/s^2")  # never written: a limit is never exceeded silently
    return out
