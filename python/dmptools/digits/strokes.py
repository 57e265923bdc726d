"""Synthetic pen paths of the ten digits, built from straight lines and elliptic arcs (2.5.1.2).

Every digit is one continuous pen stroke, in the order people write it (checked against the
a-MNIST annotations: 4 starts at the top, 8 at the top right), except 9, whose loop turns
clockwise so that it joins the stem without a cusp (see digit_pieces). A stroke is a list of
pieces, each starting where the previous one ended, so the path is continuous by construction:

* ``("line", (dx, dy))``: a straight line by the offset (dx, dy);
* ``("arc", rx, ry, theta0, sweep)``: an elliptic arc with radii (rx, ry) that starts at the pen,
  where the pen sits at angle ``theta0`` on the ellipse, and turns by ``sweep`` (degrees).

Coordinates are image-like: x to the right, y **down**; an ellipse point is
``center + (rx cos(theta), ry sin(theta))``, so theta = -90 is the top, 0 the right, 90 the
bottom, and a negative sweep turns counter-clockwise on screen. Shape parameters (lengths,
angles, radii) are drawn uniformly around each digit's template; the path is then scaled to a
fixed height and centred in the image.
"""

from __future__ import annotations

import numpy as np

def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def digit_pieces(digit: int, rng: np.random.Generator) -> list[tuple]:
    """The pieces of one randomly varied stroke of ``digit`` (units: about the digit's height)."""
    u = lambda lo, hi: _u(rng, lo, hi)
    if digit == 0:  # from the top, counter-clockwise, closed
        return [("arc", u(0.28, 0.4), u(0.45, 0.52), -90.0, -360.0)]
    if digit == 1:  # optional flag, then the stem
        flag = u(0.0, 0.25)
        return [("line", (flag * u(0.6, 1.0), -flag)), ("line", (u(-0.12, 0.04), 1.0))]
    if digit == 2:  # top arc, diagonal to the bottom left, base line
        rx, ry = u(0.26, 0.36), u(0.2, 0.3)
        sweep = u(190.0, 230.0)
        end = np.deg2rad(200.0 + sweep)
        bottom = 1.0 - ry * (np.sin(np.deg2rad(200.0)) * -1 + np.sin(end))
        return [("arc", rx, ry, 200.0, sweep), ("line", (-u(0.45, 0.6), max(bottom, 0.35))),
                ("line", (u(0.5, 0.75), u(-0.03, 0.03)))]
    if digit == 3:  # two clockwise bowls
        return [("arc", u(0.26, 0.34), u(0.2, 0.26), u(200.0, 215.0), u(215.0, 240.0)),
                ("arc", u(0.3, 0.38), u(0.24, 0.3), -100.0, u(235.0, 260.0))]
    if digit == 4:  # as people write it in one stroke: down, bar to the right, up to the top of
        # the stem, then down the whole stem
        down, bar, up = u(0.5, 0.65), u(0.5, 0.7), u(0.55, 0.7)
        return [("line", (-u(0.0, 0.15), down)), ("line", (bar, u(-0.03, 0.03))), ("line", (u(0.0, 0.08), -up)),
                ("line", (-u(0.02, 0.12), up + u(0.35, 0.5)))]
    if digit == 5:  # top bar leftwards, short stem down, clockwise bowl
        return [("line", (-u(0.4, 0.55), u(-0.03, 0.03))), ("line", (-u(0.0, 0.08), u(0.35, 0.45))),
                ("arc", u(0.28, 0.36), u(0.25, 0.3), u(-150.0, -130.0), u(240.0, 270.0))]
    if digit == 6:  # long counter-clockwise arc down the left side, then the lower loop
        return [("arc", u(0.35, 0.45), u(0.55, 0.65), u(-70.0, -50.0), -u(170.0, 200.0)),
                ("arc", u(0.25, 0.32), u(0.22, 0.28), 160.0, -u(330.0, 350.0))]
    if digit == 7:  # top bar, diagonal down
        return [("line", (u(0.55, 0.75), u(-0.03, 0.03))), ("line", (-u(0.25, 0.45), u(0.95, 1.1)))]
    if digit == 8:  # from the top right: counter-clockwise over the top to the waist, the lower
        # loop clockwise, back up the right side of the upper loop to the start (closed)
        rx, ry, start = u(0.22, 0.3), u(0.2, 0.25), u(-50.0, -20.0)
        to_waist = 90.0 - 360.0 - start  # from `start`, counter-clockwise, to the bottom (90 deg)
        return [("arc", rx, ry, start, to_waist), ("arc", u(0.26, 0.35), u(0.24, 0.3), -90.0, 360.0),
                ("arc", rx, ry, 90.0, -(360.0 + to_waist))]
    if digit == 9:  # loop clockwise from its right side, ending tangent to the stem, then the stem.
        # People mostly turn counter-clockwise and make a cusp where the stem starts; the
        # dissertation uses 9 among the AL-DMP digits without corners, which needs this smooth form.
        return [("arc", u(0.25, 0.32), u(0.2, 0.26), 0.0, 360.0), ("line", (u(-0.15, 0.02), u(0.55, 0.7)))]
    raise ValueError(f"digit must be one of 0..9, got {digit!r}")


def pieces_to_path(pieces: list[tuple], points_per_unit: int = 400) -> np.ndarray:
    """Dense polyline (n, 2) through the pieces, starting at the origin."""
    pen = np.zeros(2)
    out = [pen[None]]
    for piece in pieces:
        if piece[0] == "line":
            offset = np.asarray(piece[1], dtype=float)
            n = max(2, int(np.linalg.norm(offset) * points_per_unit))
            seg = pen + np.linspace(0, 1, n)[1:, None] * offset
        elif piece[0] == "arc":
            _, rx, ry, theta0, sweep = piece
            t0 = np.deg2rad(theta0)
            center = pen - np.array([rx * np.cos(t0), ry * np.sin(t0)])
            n = max(3, int(abs(np.deg2rad(sweep)) * max(rx, ry) * points_per_unit))
            theta = t0 + np.linspace(0, np.deg2rad(sweep), n)[1:]
            seg = center + np.stack([rx * np.cos(theta), ry * np.sin(theta)], -1)
        else:
            raise ValueError(f"unknown piece {piece[0]!r}")
        out.append(seg)
        pen = seg[-1]
    return np.concatenate(out)


def smooth_corners(path: np.ndarray, radius: float) -> np.ndarray:
    """Rounds corners by a Gaussian filter of width ``radius`` along the arc length (ends kept).

    A pen cannot turn instantly; without this a corner is a velocity jump no smooth DMP fits.
    """
    if radius <= 0:
        return path
    step = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(step)])
    h = float(np.median(step[step > 0]))
    grid = np.arange(0.0, s[-1] + h / 2, h)
    even = np.stack([np.interp(grid, s, path[:, k]) for k in range(2)], -1)
    half = int(np.ceil(3 * radius / h))
    kernel = np.exp(-0.5 * (np.arange(-half, half + 1) * h / radius) ** 2)
    kernel /= kernel.sum()
    padded = np.concatenate([np.repeat(even[:1], half, 0), even, np.repeat(even[-1:], half, 0)])
    smooth = np.stack([np.convolve(padded[:, k], kernel, mode="valid") for k in range(2)], -1)
    # keep the true ends (the filter pulls them inwards), blending back over one filter width
    w = np.clip(np.minimum(grid, grid[-1] - grid) / (3 * radius), 0, 1)[:, None]
    return w * smooth + (1 - w) * even


def fit_to_box(path: np.ndarray, height: float, max_width: float, center: tuple[float, float]) -> np.ndarray:
    """Scales the path (aspect kept) to ``height`` (or ``max_width`` if wider) and centres it."""
    lo, hi = path.min(0), path.max(0)
    size = np.maximum(hi - lo, 1e-9)
    scale = min(height / size[1], max_width / size[0])
    return (path - (lo + hi) / 2) * scale + np.asarray(center)


def digit_path(digit: int, rng: np.random.Generator, image_size: int = 40, height: float = 26.0,
               corner_radius: float = 3.5) -> np.ndarray:
    """A dense pen path (n, 2) of ``digit`` in pixel coordinates of an ``image_size`` image.

    x = column, y = row (down), pixel centres at integer coordinates. Corners are rounded with
    ``corner_radius`` px (for a 40 px image; scaled with the image): the pen follows the quintic
    schedule without slowing down at corners, and a 25-basis DMP reproduces a corner taken at
    speed only to about a pixel when it is rounded this much (docs/datasets.md).
    """
    path = pieces_to_path(digit_pieces(digit, rng))
    c = (image_size - 1) / 2
    path = fit_to_box(path, height, 0.8 * image_size, (c, c))
    return smooth_corners(path, corner_radius * image_size / 40)
