"""Image files in, network inputs out: grey levels, polarity, scale, and finding a sheet of paper.

The networks were trained on white ink on dark paper with values in [0, 1]. An image file is
read as grey levels in [0, 1]; if its border (the paper) is brighter than its middle, it is
inverted, so dark ink on white paper becomes white on dark. A fixed-input network gets the image
padded to a square with the paper's grey level, resized to its input size (area averaging) and
stretched so that the paper is 0 and the ink 1 (a photo's paper is grey, its ink not black); a
variable-input network takes it as it is (it was trained on textured backgrounds, whose level is
part of what it learnt).

``photograph`` makes the kind of picture a phone takes of a digit on paper (for tests and
``scripts/photographed_digits.py``).

``find_sheet`` follows 2.5.8: Canny edges, the largest four-sided contour, a perspective warp of
that quadrilateral to a square, then Otsu thresholding and a dilation so that the ink reads as
clean white strokes on black.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from dmptools.limits import MAX_SIDE, human_bytes

BLANK_RANGE = 0.05  # grey levels (0..1) an image must span to hold any writing, once smoothed
BLANK_BLUR = 1.5  # px: the Gaussian that smooths it (sensor noise of sd 6 / 255 falls to a span of about 0.02)

class ImageError(ValueError):
    """An image file that cannot be read or used."""


def image_size_of(path: Path) -> tuple[int, int] | None:
    """(width, height) from the file's header, without decoding it; None where Pillow (which
    matplotlib brings) does not know the format (OpenCV then decides)."""
    import warnings

    from PIL import Image, UnidentifiedImageError

    bound, Image.MAX_IMAGE_PIXELS = Image.MAX_IMAGE_PIXELS, None  # only the header is read: no bomb
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with Image.open(path) as im:
                return im.size
    except (UnidentifiedImageError, OSError, ValueError):
        return None
    finally:
        Image.MAX_IMAGE_PIXELS = bound


def read_grey(path: str | os.PathLike) -> np.ndarray:
    """A PNG / JPEG file as a float32 grey image in [0, 1]. Its size is checked from the header
    before it is decoded (at most MAX_SIDE px a side); transparent pixels are paper (white); a
    page without ink is refused."""
    path = Path(path)
    if not path.is_file():
        raise ImageError(f"no image file at {path}")
    size = image_size_of(path)
    if size is None:  # also formats OpenCV would decode before their size could be checked (HDR, EXR)
        raise ImageError(f"{path} is not a readable image (PNG, JPEG, BMP, TIFF, WebP, ...)")
    if max(size) > MAX_SIDE:
        raise ImageError(f"{path} is {size[0]} x {size[1]} px: dmptools reads images of at most {MAX_SIDE} px a side "
                         f"(decoded it would take about {human_bytes(4.0 * size[0] * size[1])}); scale it down first")
    data = np.fromfile(path, dtype=np.uint8)
    if data.size == 0:
        raise ImageError(f"{path} is empty")
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    if img is None or img.size == 0:
        raise ImageError(f"{path} is not a readable image (PNG, JPEG, ...)")
    if max(img.shape[:2]) > MAX_SIDE:
        raise ImageError(f"{path} is {img.shape[1]} x {img.shape[0]} px: dmptools reads images of at most "
                         f"{MAX_SIDE} px a side; scale it down first")
    if min(img.shape[:2]) < 8:
        raise ImageError(f"{path} is {img.shape[1]} x {img.shape[0]} px: too small to hold a digit")
    full = 65535.0 if img.dtype == np.uint16 else 255.0
    img = img.astype(np.float32) / full
    if img.ndim == 3:
        alpha = img[..., -1] if img.shape[2] in (2, 4) else None
        colour = img[..., :-1] if alpha is not None else img
        grey = colour[..., 0] if colour.shape[2] == 1 else cv2.cvtColor(colour[..., :3], cv2.COLOR_BGR2GRAY)
        img = grey if alpha is None else alpha * grey + (1.0 - alpha)  # transparent: white paper
    smooth = cv2.GaussianBlur(img, (0, 0), BLANK_BLUR)  # sensor noise averages out, a pen stroke stays
    if float(smooth.max() - smooth.min()) < BLANK_RANGE:
        raise ImageError(f"{path} is blank: smoothed over {BLANK_BLUR:g} px its grey levels span only "
                         f"{smooth.min():.3f} to {smooth.max():.3f}, so there is no writing to follow")
    return np.ascontiguousarray(img, dtype=np.float32)


def _border(img: np.ndarray) -> np.ndarray:
    """The pixels of the outer tenth of the image on every side: where the paper is."""
    h, w = img.shape
    b = max(1, min(h, w) // 10)
    return np.concatenate([img[:b].ravel(), img[-b:].ravel(), img[:, :b].ravel(), img[:, -b:].ravel()])


def ink_on_dark(img: np.ndarray) -> np.ndarray:
    """Inverted when the border (paper) is brighter than the centre: white ink on dark paper."""
    h, w = img.shape
    border = _border(img)
    centre = img[h // 4 : h - h // 4, w // 4 : w - w // 4]
    return (1.0 - img) if np.median(border) > np.mean(centre) else img


def find_sheet(img: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """The largest four-sided contour of the grey image ``img`` warped to ``size`` x ``size`` px,
    thresholded (Otsu) and dilated: white ink on black. Returns the sheet image and the 3 x 3
    perspective transform from image to sheet pixels. Raises ImageError when no sheet is found."""
    u8 = np.clip(img * 255, 0, 255).astype(np.uint8)
    edges = cv2.Canny(cv2.GaussianBlur(u8, (5, 5), 0), 50, 150)
    edges = cv2.dilate(edges, np.ones((3, 3), np.uint8))
    contours, _ = cv2.findContours(edges, cv2.RETR_LIST, cv2.CHAIN_APPROX_SIMPLE)
    best, best_area = None, 0.02 * img.size
    for c in contours:
        quad = cv2.approxPolyDP(c, 0.02 * cv2.arcLength(c, True), True)
        area = cv2.contourArea(quad)
        if len(quad) == 4 and cv2.isContourConvex(quad) and area > best_area:
            best, best_area = quad.reshape(4, 2).astype(np.float32), area
    if best is None:
        raise ImageError("no sheet of paper found (no four-sided contour covering 2 % of the image)")
    corners = _order_corners(best)
    side = 4 * size  # warp large, threshold, then reduce: thin strokes survive
    target = np.float32([[0, 0], [side - 1, 0], [side - 1, side - 1], [0, side - 1]])
    M = cv2.getPerspectiveTransform(corners, target)
    sheet = cv2.warpPerspective(u8, M, (side, side), flags=cv2.INTER_LINEAR)
    m = side // 20  # the sheet's own edge is no ink
    sheet = sheet[m:-m, m:-m]
    _, ink = cv2.threshold(sheet, 0, 255, cv2.THRESH_BINARY_INV + cv2.THRESH_OTSU)
    ink = cv2.dilate(ink, np.ones((5, 5), np.uint8))
    out = cv2.resize(ink, (size, size), interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0
    # image -> sheet pixels of the output: the warp, the crop, the reduction
    S = np.array([[size / (side - 2 * m), 0, 0], [0, size / (side - 2 * m), 0], [0, 0, 1]])
    T = np.array([[1, 0, -m], [0, 1, -m], [0, 0, 1.0]])
    return out, S @ T @ M


def _order_corners(q: np.ndarray) -> np.ndarray:
    """Top-left, top-right, bottom-right, bottom-left."""
    s, d = q.sum(1), np.diff(q, axis=1).ravel()
    return np.float32([q[np.argmin(s)], q[np.argmin(d)], q[np.argmax(s)], q[np.argmax(d)]])


def stretch(img: np.ndarray) -> np.ndarray:
    """Paper (the border's median) to 0 and ink (the 99.5th percentile) to 1, clipped; an image
    without ink above its paper is left as it is."""
    paper = float(np.median(_border(img)))
    ink = float(np.percentile(img, 99.5))
    if ink - paper < 0.05:
        return img.astype(np.float32)
    return np.clip((img - paper) / (ink - paper), 0.0, 1.0).astype(np.float32)


def network_input(img: np.ndarray, image_size: int, variable_size: bool, levels: bool = True) -> np.ndarray:
    """White ink on dark at the network's scale: resized to ``image_size`` for a fixed-input
    network (with ``levels``, stretched to paper 0 and ink 1), as it is for a variable-input one."""
    img = ink_on_dark(img)
    if variable_size:
        return img.astype(np.float32)
    h, w = img.shape
    if h != w:  # pad to a square with the paper's level, keeping the aspect ratio
        side = max(h, w)
        paper = float(np.median(np.concatenate([img[0], img[-1], img[:, 0], img[:, -1]])))
        square = np.full((side, side), paper, np.float32)
        square[(side - h) // 2 : (side - h) // 2 + h, (side - w) // 2 : (side - w) // 2 + w] = img
        img = square
    interp = cv2.INTER_AREA if max(img.shape) > image_size else cv2.INTER_LINEAR
    small = cv2.resize(img, (image_size, image_size), interpolation=interp).astype(np.float32)
    return stretch(small) if levels else small


def photograph(digit: np.ndarray, size: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """A white-on-black digit image (values in [0, 1]) as a phone photo of dark ink on light paper:
    scaled to ``size`` = (height, width) (the digit's frame centred, the rest paper), grey paper
    (0.75-0.95) lit unevenly (+-5 % across the page), ink 0.05-0.3, a blur of about a hundredth of
    the size and sensor noise (std 0.02); uint8."""
    h, w = size
    side = min(h, w)
    up = cv2.resize(digit.astype(np.float32), (side, side), interpolation=cv2.INTER_CUBIC)
    page = np.zeros((h, w), np.float32)
    page[(h - side) // 2 : (h - side) // 2 + side, (w - side) // 2 : (w - side) // 2 + side] = np.clip(up, 0, 1)
    paper, ink = rng.uniform(0.75, 0.95), rng.uniform(0.05, 0.3)
    grey = paper - (paper - ink) * page
    yy, xx = np.mgrid[0:h, 0:w] / max(h, w)
    angle = rng.uniform(0, 2 * np.pi)
    grey = grey * (1 + 0.05 * ((xx - 0.5) * np.cos(angle) + (yy - 0.5) * np.sin(angle)) * 2)
    grey = cv2.GaussianBlur(grey.astype(np.float32), (0, 0), max(0.5, side / 100))
    grey = grey + rng.normal(0, 0.02, grey.shape)
    return np.clip(np.round(grey * 255), 0, 255).astype(np.uint8)
