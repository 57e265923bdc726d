"""The ``natural`` family of synthetic digits: shapes, style and timing that cover real handwriting.

The s-MNIST family (strokes.py) reproduces the dissertation's data: one template per digit, thin
curves of fixed height, the quintic pen schedule. This family adds what real writers do:

* **shapes**: the common alternative forms of each digit (``FORMS``: 1 with and without a flag and
  a base, 7 with and without a crossbar or a serif, open and closed 4, 2 with a loop at the base,
  open and closed 6 / 9 loops, 3 with a flat top, ...), each one continuous stroke in the order and
  direction people write it (the a-MNIST annotations: 3 starts at the top left, 5 with its bar,
  leftwards);
* **writer traits**: slant, width-to-height ratio, baseline tilt, and a smooth random deformation
  of the whole path;
* **style**: MNIST's pen (1.3-2.8 px at 28 px, a saturated core with anti-aliased edges) and MNIST's
  normalisation: drawn into 28 x 28 with the digit's bounding box scaled to 20 x 20 and its centre
  of mass at the centre (that of the pen path; the rendered ink's is within about half a pixel)
  give or take a random shift of up to ``PEN["shift"]`` px (never over the edge), then resized to
  the image size bilinearly, as the a-MNIST import resizes the real digits;
* **timing**: the pen slows down in curves by the two-thirds power law (speed proportional to
  curvature^(-1/3)) and starts and ends at rest (the quintic schedule applied to the curvature-
  warped arc length).

Coordinates as in strokes.py: x to the right, y down, units about the digit's height.
"""

from __future__ import annotations

import numpy as np

from dmptools.digits.strokes import pieces_to_path, smooth_corners

# The forms of each digit and how often writers use them (weights, normalised per digit).
FORMS: dict[int, dict[str, float]] = {
    0: {"closed": 0.7, "overlapping": 0.2, "open": 0.1},
    1: {"stem": 0.45, "flag": 0.4, "flag-base": 0.15},
    2: {"plain": 0.7, "loop": 0.3},
    3: {"round": 0.9, "flat-top": 0.1},  # few real 3s have a flat top, and a bent one reads as a 5
    4: {"open": 0.6, "closed": 0.4},
    5: {"round": 0.7, "flat": 0.3},
    6: {"closed": 0.7, "open": 0.3},
    7: {"plain": 0.6, "crossbar": 0.2, "serif": 0.2},
    8: {"from-right": 0.75, "from-left": 0.25},
    9: {"cusp": 0.55, "smooth": 0.25, "open": 0.2},
}

# One writing direction per look, for training networks that write (``DigitSettings.one_way``): an
# 8 begun from the left is the mirror path of one begun from the right over nearly the same ink,
# and so is a 9 whose loop turns clockwise; from the image alone a network cannot tell them apart
# and, trained on both, writes their average, which nobody writes (docs/datasets.md). A classifier
# is trained on every form.
ONE_WAY: dict[int, dict[str, float]] = {8: {"from-right": 1.0}, 9: {"cusp": 0.7, "open": 0.3}}

MNIST_SIZE = 28      # MNIST's images
MNIST_BOX = 20 / 28  # MNIST: the digit's bounding box scaled to 20 px of the 28 px image
# The pen, in px of the 28 px image: stroke width, Gaussian blur, and a gain that saturates the core
PEN = {"width": (1.3, 2.8), "blur": (0.25, 0.55), "gain": (1.1, 1.5),
       # a share of writers with a fine pen who write smaller (s-MNIST's look is among them)
       "fine_share": 0.25, "fine_width": (0.8, 1.4), "fine_box": (0.75, 1.0),
       # the centre of mass placed up to this far (px, in x and in y) from the image centre: MNIST
       # centres exactly, but a classifier that has seen only exact centring reads position as
       # shape (it read s-MNIST's 7s, bounding-box centred with their bar high, as 2s)
       "shift": 2.5,
       # the share of digits then given 2.5.1.1's random affine map (+-3 px at 40 px, +-8 deg,
       # +-10 %, +-0.1 shear), as ``gen-data amnist`` gives its copies of the real digits
       "affine": 0.0}
# Writer traits: slant (x shift per unit of height, top to the right), width-to-height ratio,
# baseline tilt (degrees), and the smooth deformation: amplitude (of the digit's height), number
# of waves, wavenumber (per digit height). Tuned on a-MNIST's 3s and 5s only (docs/datasets.md).
TRAITS = {"slant": (-0.2, 0.45), "aspect": (0.65, 1.3), "tilt": (-10.0, 10.0), "deform": 0.15, "waves": 5,
          "wavenumber": 2.0}


def tables(overrides: dict | None = None) -> tuple[dict, dict, dict]:
    """(FORMS, PEN, TRAITS) with the entries of ``overrides`` replaced: ``{"forms": {digit: {form:
    weight}}, "pen": {name: value}, "traits": {name: value}}`` (``DigitSettings.natural``), the
    family under test while it is tuned (scripts/transfer_seeds.py). Unknown entries are errors."""
    forms, pen, traits = dict(FORMS), dict(PEN), dict(TRAITS)
    overrides = overrides or {}
    unknown = set(overrides) - {"forms", "pen", "traits"}
    if unknown:
        raise ValueError(f"natural overrides take 'forms', 'pen' and 'traits', got {sorted(unknown)}")
    for name, table in (("pen", pen), ("traits", traits)):
        for k, v in overrides.get(name, {}).items():
            if k not in table:
                raise ValueError(f"natural {name} has no entry {k!r}; it has {', '.join(table)}")
            table[k] = tuple(v) if isinstance(v, list) else v
    if not 0.0 <= pen["affine"] <= 1.0:
        raise ValueError(f"natural pen 'affine' is a share of the digits, in [0, 1], got {pen['affine']}")
    for d, weights in overrides.get("forms", {}).items():
        d = int(d)
        if d not in FORMS or not weights or set(weights) - set(FORMS[d]):
            raise ValueError(f"natural forms of digit {d}: choose among {', '.join(FORMS.get(d, {}))}, got {weights}")
        forms[d] = dict(weights)
    return forms, pen, traits


def choose_form(digit: int, rng: np.random.Generator, one_way: bool = False, forms_table: dict = FORMS) -> str:
    forms = ONE_WAY.get(digit, forms_table[digit]) if one_way else forms_table[digit]
    names = list(forms)
    w = np.asarray([forms[n] for n in names])
    return names[int(rng.choice(len(names), p=w / w.sum()))]


def natural_pieces(digit: int, form: str, rng: np.random.Generator) -> list[tuple]:
    """The pieces (strokes.py's "line" / "arc") of one randomly varied ``form`` of ``digit``."""
    u = lambda lo, hi: float(rng.uniform(lo, hi))
    if digit == 0:  # from the top, counter-clockwise
        sweep = {"closed": u(350, 365), "overlapping": u(375, 420), "open": u(300, 335)}[form]
        return [("arc", u(0.26, 0.42), u(0.45, 0.52), u(-110, -60), -sweep)]
    if digit == 1:
        stem = ("line", (u(-0.1, 0.06), 1.0))
        if form == "stem":
            return [stem]
        flag = u(0.12, 0.3)
        pieces = [("line", (flag * u(0.7, 1.2), -flag)), stem]
        if form == "flag-base":
            b = u(0.22, 0.35)
            pieces += [("line", (-b, u(-0.02, 0.02))), ("line", (2 * b, u(-0.03, 0.03)))]
        return pieces
    if digit == 2:
        rx, ry = u(0.24, 0.36), u(0.18, 0.3)
        sweep = u(180.0, 230.0)
        end = np.deg2rad(200.0 + sweep)
        bottom = max(1.0 - ry * (-np.sin(np.deg2rad(200.0)) + np.sin(end)), 0.35)
        pieces = [("arc", rx, ry, 200.0, sweep), ("line", (-u(0.4, 0.6), bottom))]
        if form == "loop":  # down-left, then curling up over the top of a small loop into the base
            r = u(0.07, 0.13)
            pieces.append(("arc", r, r * u(0.8, 1.2), u(20.0, 50.0), u(215.0, 245.0)))
        return pieces + [("line", (u(0.45, 0.75), u(-0.05, 0.03)))]
    if digit == 3:
        lower = ("arc", u(0.28, 0.42), u(0.25, 0.34), u(-125.0, -95.0), u(230.0, 290.0))
        if form == "flat-top":  # a bar to the right, a diagonal back to the middle, the lower bowl
            w = u(0.4, 0.6)
            return [("line", (w, u(-0.03, 0.03))), ("line", (-u(0.25, 0.45), u(0.3, 0.42))), lower]
        return [("arc", u(0.22, 0.34), u(0.16, 0.25), u(185.0, 230.0), u(230.0, 290.0)), lower]
    if digit == 4:
        if form == "open":  # down, the bar to the right, up to the top of the stem, down the stem
            down, bar, up = u(0.45, 0.65), u(0.45, 0.7), u(0.5, 0.7)
            return [("line", (-u(0.0, 0.2), down)), ("line", (bar, u(-0.04, 0.04))), ("line", (u(-0.02, 0.1), -up)),
                    ("line", (-u(0.0, 0.12), up + u(0.3, 0.5)))]
        # closed: from the top of the stem diagonally down-left, the bar to the right past the stem,
        # back up to the top of the stem, then down the whole stem
        dx, dy, over = u(0.4, 0.6), u(0.5, 0.65), u(0.1, 0.25)
        return [("line", (-dx, dy)), ("line", (dx + over, u(-0.03, 0.03))), ("line", (-over, -dy)),
                ("line", (-u(0.0, 0.1), 1.0))]
    if digit == 5:  # the bar leftwards, a short, nearly upright stem down, a clockwise bowl
        bowl_sweep = u(225.0, 280.0) if form == "round" else u(180.0, 225.0)
        return [("line", (-u(0.35, 0.7), u(-0.08, 0.06))), ("line", (-u(0.0, 0.1), u(0.28, 0.45))),
                ("arc", u(0.18, 0.32), u(0.16, 0.27), u(-165.0, -115.0), bowl_sweep)]
    if digit == 6:
        loop = -u(330.0, 360.0) if form == "closed" else -u(260.0, 310.0)
        return [("arc", u(0.32, 0.48), u(0.5, 0.65), u(-75.0, -45.0), -u(165.0, 205.0)),
                ("arc", u(0.22, 0.32), u(0.2, 0.28), 160.0, loop)]
    if digit == 7:
        bar = ("line", (u(0.5, 0.75), u(-0.05, 0.04)))
        stem = ("line", (-u(0.2, 0.45), u(0.95, 1.1)))
        if form == "serif":  # a short tick down on the left before the bar
            return [("line", (u(-0.02, 0.04), -u(0.08, 0.18))), bar, stem]
        if form == "crossbar":  # half the diagonal, a crossbar through it, back, on down
            half = (-u(0.1, 0.22), u(0.45, 0.55))
            c = u(0.12, 0.2)
            return [bar, ("line", half), ("line", (-c, 0.0)), ("line", (2 * c, 0.0)), ("line", (-c, 0.0)),
                    ("line", (-u(0.1, 0.25), u(0.45, 0.55)))]
        return [bar, stem]
    if digit == 8:
        rx, ry, start = u(0.2, 0.3), u(0.18, 0.25), u(-50.0, -20.0)
        to_waist = 90.0 - 360.0 - start
        pieces = [("arc", rx, ry, start, to_waist), ("arc", u(0.24, 0.36), u(0.22, 0.3), -90.0, 360.0),
                  ("arc", rx, ry, 90.0, -(360.0 + to_waist))]
        if form == "from-left":  # the mirror image: clockwise over the top first
            return [(p[0], p[1], p[2], 180.0 - p[3], -p[4]) for p in pieces]
        return pieces
    if digit == 9:
        stem = ("line", (u(-0.18, 0.02), u(0.5, 0.7)))
        if form == "smooth":  # clockwise loop ending tangent to the stem (s-MNIST's form)
            return [("arc", u(0.22, 0.32), u(0.18, 0.26), 0.0, 360.0), stem]
        # counter-clockwise from the right side over the top, a cusp where the stem starts
        sweep = -u(345.0, 365.0) if form == "cusp" else -u(280.0, 320.0)
        return [("arc", u(0.22, 0.32), u(0.18, 0.26), u(-10.0, 20.0), sweep), ("line", (0.0, -u(0.0, 0.08))), stem]
    raise ValueError(f"digit must be one of 0..9, got {digit!r}")


def writer_transform(path: np.ndarray, rng: np.random.Generator, traits: dict = TRAITS) -> np.ndarray:
    """Slant (top to the right for positive), width-to-height ratio and baseline tilt of one writer."""
    slant = rng.uniform(*traits["slant"])  # MNIST writers mostly lean right, some write upright
    aspect = rng.uniform(*traits["aspect"])
    tilt = np.deg2rad(rng.uniform(*traits["tilt"]))
    c = path.mean(0)
    p = path - c
    p = np.stack([aspect * p[:, 0] - slant * p[:, 1], p[:, 1]], -1)
    rot = np.array([[np.cos(tilt), -np.sin(tilt)], [np.sin(tilt), np.cos(tilt)]])
    return p @ rot.T + c


def deform(path: np.ndarray, rng: np.random.Generator, amplitude: float | None = None,
           traits: dict = TRAITS) -> np.ndarray:
    """A smooth random displacement field (traits["waves"] low-frequency waves, ``amplitude`` of the
    digit's height each, default traits["deform"]) applied to the path: no two writers draw the
    same bowl."""
    amplitude = traits["deform"] if amplitude is None else amplitude
    h = np.ptp(path[:, 1]) + 1e-9
    q = (path - path.mean(0)) / h
    out = path.copy()
    for _ in range(traits["waves"]):
        k = rng.normal(0.0, traits["wavenumber"], 2)  # per digit height: bends, not wiggles
        phase = rng.uniform(0, 2 * np.pi)
        direction = rng.normal(0.0, 1.0, 2)
        direction /= np.linalg.norm(direction) + 1e-12
        out += amplitude * h * np.sin(q @ k + phase)[:, None] * direction
    return out


def natural_path(digit: int, rng: np.random.Generator, corner_radius: float = 0.06,
                 one_way: bool = False, forms: dict = FORMS, traits: dict = TRAITS) -> tuple[np.ndarray, str]:
    """A dense pen path of ``digit`` in shape units (height about 1) and the form drawn (with
    ``one_way``, of the ``ONE_WAY`` forms); ``forms`` and ``traits`` as :func:`tables` gives them."""
    form = choose_form(digit, rng, one_way, forms)
    path = pieces_to_path(natural_pieces(digit, form, rng))
    path = deform(writer_transform(path, rng, traits), rng, traits=traits)
    w, h = np.ptp(path, axis=0) + 1e-9
    if w > 1.1 * h:  # a digit is not a dash: squeeze what the traits made too wide
        path = path * np.array([1.1 * h / w, 1.0])
    return smooth_corners(path / h, corner_radius), form


def mnist_frame(path: np.ndarray, image_size: int, width: float, box_scale: float = 1.0) -> np.ndarray:
    """The path as MNIST normalises a digit: scaled (aspect kept) so that its inked bounding box,
    ``width`` px of pen included, fills 20/28 of the image, and moved so that the centre of mass
    of its ink (a pen of constant width: the arc-length centroid) sits at the image centre."""
    box = MNIST_BOX * image_size * box_scale
    scale = (box - width - 0.7) / max(float(np.ptp(path, axis=0).max()), 1e-9)  # 0.7 px: the blurred rim
    step = np.linalg.norm(np.diff(path, axis=0), axis=1)
    mid = (path[1:] + path[:-1]) / 2
    centroid = (mid * step[:, None]).sum(0) / max(step.sum(), 1e-12)
    return (path - centroid) * scale + (image_size - 1) / 2


def place(path: np.ndarray, image_size: int, width: float, offset: np.ndarray) -> np.ndarray:
    """The framed path moved by ``offset`` (px), then moved back inside the image where the shift,
    or MNIST's centring of a lopsided digit, took its ink (``width`` px of pen and the blurred rim)
    over the edge (the outermost pixels stay blank): a digit is never cut off."""
    path = path + offset
    rim = width / 2 + 1.0
    lo, hi = path.min(0) - rim, path.max(0) + rim
    return path + np.maximum(0.5 - lo, 0.0) - np.maximum(hi - (image_size - 1.5), 0.0)


def power_law_arc(path: np.ndarray, beta: float = 1 / 3, floor: float = 0.05
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(arc length, pseudo-time in [0, 1], the path without repeated points) of a dense path. The
    pseudo-time grows by ds / v with v = (kappa + floor)^-beta: the two-thirds power law (speed ~
    curvature^(-1/3)), ``floor`` (1 / px) keeping straight lines finite."""
    d = np.diff(path, axis=0)
    step = np.linalg.norm(d, axis=1)
    keep = np.concatenate([[True], step > 1e-9])
    path = path[keep]
    d = np.diff(path, axis=0)
    step = np.linalg.norm(d, axis=1)
    s = np.concatenate([[0.0], np.cumsum(step)])
    angle = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    # curvature at the segment midpoints, smoothed over about a pixel
    kappa = np.abs(np.gradient(angle, (s[:-1] + s[1:]) / 2)) if len(angle) > 1 else np.zeros(1)
    n = max(1, int(round(1.0 / max(float(np.median(step)), 1e-9))))
    kappa = np.convolve(kappa, np.ones(n) / n, mode="same")
    v = (kappa + floor) ** (-beta)
    tau = np.concatenate([[0.0], np.cumsum(step / v)])
    return s, tau / tau[-1], path


def sample_natural(path: np.ndarray, n_samples: int, dt: float, vts: float | None = None) -> np.ndarray:
    """The path sampled every ``dt`` with human pen timing: the quintic schedule (rest at both
    ends) over the power-law pseudo-time, so the pen slows in curves and at corners; ``vts``
    time-scales it further by (2.74). (n_samples, 2)."""
    from dmptools.digits.render import time_scaling
    from dmptools.timing import quintic_schedule

    s, tau, path = power_law_arc(path)
    _, q, _, _ = quintic_schedule((n_samples - 1) * dt, dt)
    if vts is not None:
        q = time_scaling(q, vts)
    target = np.interp(q, tau, s)
    return np.stack([np.interp(target, s, path[:, k]) for k in range(2)], -1)
