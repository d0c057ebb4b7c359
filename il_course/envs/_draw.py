"""A tiny numpy rasteriser for the envs' ``rgb_array`` frames (no pygame, no matplotlib).

Every primitive paints the pixels of one shape, found by a distance test on the shape's bounding
box only, so a frame costs well under a millisecond. Coordinates are pixels, ``(col, row)`` with
the row axis pointing down; callers convert from metres.
"""

from __future__ import annotations

import numpy as np

WHITE = (255, 255, 255)


def canvas(height: int, width: int, color=WHITE) -> np.ndarray:
    """A fresh frame: (height, width, 3) uint8 filled with ``color``."""
    img = np.empty((height, width, 3), dtype=np.uint8)
    img[...] = color
    return img


def _box(img: np.ndarray, c0: float, c1: float, r0: float, r1: float):
    """Integer pixel window [r0, r1) x [c0, c1) clipped to the image, with pixel-centre grids."""
    h, w = img.shape[:2]
    i0, i1 = max(int(np.floor(r0)), 0), min(int(np.ceil(r1)) + 1, h)
    j0, j1 = max(int(np.floor(c0)), 0), min(int(np.ceil(c1)) + 1, w)
    if i0 >= i1 or j0 >= j1:
        return None
    rows = np.arange(i0, i1, dtype=np.float64)[:, None] + 0.5
    cols = np.arange(j0, j1, dtype=np.float64)[None, :] + 0.5
    return (slice(i0, i1), slice(j0, j1)), rows, cols


def disc(img: np.ndarray, col: float, row: float, radius: float, color, ring: float = 0.0) -> None:
    """Paint a filled disc (or, with ``ring > 0``, an annulus of that width) in place."""
    win = _box(img, col - radius, col + radius, row - radius, row + radius)
    if win is None:
        return
    sl, rows, cols = win
    d2 = (rows - row) ** 2 + (cols - col) ** 2
    mask = d2 <= radius**2
    if ring > 0:
        mask &= d2 >= max(radius - ring, 0.0) ** 2
    img[sl][mask] = color


def segment(img: np.ndarray, c0: float, r0: float, c1: float, r1: float, width: float, color) -> None:
    """Paint a segment of the given width (pixels) with round caps, in place."""
    half = width / 2
    win = _box(img, min(c0, c1) - half, max(c0, c1) + half, min(r0, r1) - half, max(r0, r1) + half)
    if win is None:
        return
    sl, rows, cols = win
    dc, dr = c1 - c0, r1 - r0
    length2 = dc * dc + dr * dr
    t = 0.0 if length2 == 0 else np.clip(((cols - c0) * dc + (rows - r0) * dr) / length2, 0.0, 1.0)
    d2 = (cols - c0 - t * dc) ** 2 + (rows - r0 - t * dr) ** 2
    img[sl][d2 <= half * half] = color


def rect(img: np.ndarray, c0: float, r0: float, c1: float, r1: float, color) -> None:
    """Paint an axis-aligned rectangle with corners (c0, r0) and (c1, r1), in place."""
    win = _box(img, min(c0, c1), max(c0, c1), min(r0, r1), max(r0, r1))
    if win is None:
        return
    sl, rows, cols = win
    mask = (rows >= min(r0, r1)) & (rows <= max(r0, r1)) & (cols >= min(c0, c1)) & (cols <= max(c0, c1))
    img[sl][mask] = color
