"""Colour elements ``cd:*``: HSV classification of a candidate's pixels (OpenCV).

Each pixel is converted to HSV and assigned to the first colour whose hue/saturation/value box contains it
(or to none: shadows, black print, the table showing through). ``color_scores`` are the fractions of the
candidate's pixels per colour; ``color`` is the colour with the largest weighted fraction (`COLOR_WEIGHTS`). All candidates' pixels are
converted in one ``cv2.cvtColor`` call, so running six colour elements costs one conversion.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from lpmtool.symbols.vocabulary import COLORS

#: colour -> list of (h_lo, h_hi, s_lo, s_hi, v_lo, v_hi) boxes in OpenCV's HSV (H 0–179, S and V 0–255).
#: The one place where colours are defined; a pixel takes the first matching colour, in this order.
COLOR_RANGES: dict[str, list[tuple[int, int, int, int, int, int]]] = {
    "white": [(0, 179, 0, 45, 150, 255)],
    "red": [(0, 6, 90, 255, 50, 255), (165, 179, 90, 255, 50, 255)],
    "orange": [(7, 19, 90, 255, 80, 255)],
    "yellow": [(20, 36, 90, 255, 80, 255)],
    "green": [(37, 88, 60, 255, 40, 255)],
    "blue": [(89, 135, 60, 255, 40, 255)],
}
assert set(COLOR_RANGES) == set(COLORS)
#: Weight of each colour's fraction when choosing ``color``: achromatic pixels are weaker evidence (metal lids,
#: specular highlights and pale print are white-ish on objects of every colour), so white must clearly dominate.
COLOR_WEIGHTS: dict[str, float] = {"white": 0.7}


def _lut() -> np.ndarray:
    """A (180, 256, 256) uint8 table HSV -> colour index (len(COLORS) = none), built once from COLOR_RANGES."""
    lut = np.full((180, 256, 256), len(COLORS), dtype=np.uint8)
    assigned = np.zeros(lut.shape, dtype=bool)
    for name, boxes in COLOR_RANGES.items():
        k = COLORS.index(name)
        for h0, h1, s0, s1, v0, v1 in boxes:
            sl = (slice(h0, h1 + 1), slice(s0, s1 + 1), slice(v0, v1 + 1))
            free = ~assigned[sl]
            lut[sl][free] = k
            assigned[sl] |= free
    return lut


class ColorDetector:
    """Labels candidates with ``color`` and ``color_scores`` from HSV fractions over their pixels."""

    def __init__(self) -> None:
        self._table = _lut()

    def classify_pixels(self, rgb_pixels: np.ndarray) -> np.ndarray:
        """Colour index per RGB pixel (N, 3) uint8; ``len(COLORS)`` means no colour."""
        hsv = cv2.cvtColor(np.ascontiguousarray(rgb_pixels, dtype=np.uint8).reshape(-1, 1, 3),
                           cv2.COLOR_RGB2HSV).reshape(-1, 3)
        return self._table[hsv[:, 0], hsv[:, 1], hsv[:, 2]]

    def __call__(self, rgb: np.ndarray, pixel_sets: Sequence[np.ndarray]) -> list[dict]:
        """One ``{"color": str, "color_scores": {colour: fraction}}`` per pixel set (flat indices into `rgb`)."""
        if not pixel_sets:
            return []
        flat = rgb.reshape(-1, rgb.shape[-1])[:, :3]
        sizes = np.array([len(p) for p in pixel_sets])
        codes = self.classify_pixels(flat[np.concatenate(pixel_sets)])
        owner = np.repeat(np.arange(len(pixel_sets)), sizes)
        width = len(COLORS) + 1
        counts = np.bincount(owner * width + codes, minlength=len(pixel_sets) * width).reshape(-1, width)
        fractions = counts[:, : len(COLORS)] / np.maximum(sizes, 1)[:, None]
        weights = np.array([COLOR_WEIGHTS.get(c, 1.0) for c in COLORS])
        out = []
        for row in fractions:
            out.append({"color": COLORS[int(np.argmax(row * weights))],
                        "color_scores": {c: round(float(f), 4) for c, f in zip(COLORS, row, strict=True)}})
        return out
