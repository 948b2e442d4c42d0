"""The sparse depth filters of segmentation equal their whole-image definitions (flying pixels, hole filling)."""

from __future__ import annotations

import cv2
import numpy as np

from lpmtool.perception.depth_conditioning import _fill_holes, _flying_pixels


def _flying_dense(depth: np.ndarray, jump: float) -> np.ndarray:
    out = np.zeros(depth.shape, dtype=bool)
    with np.errstate(invalid="ignore"):
        limit = np.float32(jump) * np.maximum(depth, np.float32(0.5))
        da, db = depth[:, 1:-1] - depth[:, :-2], depth[:, 2:] - depth[:, 1:-1]
        lim = limit[:, 1:-1]
        out[:, 1:-1] = (np.abs(da) > lim) & (np.abs(db) > lim) & (da * db > 0)
        da, db = depth[1:-1] - depth[:-2], depth[2:] - depth[1:-1]
        lim = limit[1:-1]
        out[1:-1] |= (np.abs(da) > lim) & (np.abs(db) > lim) & (da * db > 0)
    return out


def _fill_dense(depth: np.ndarray, holes: np.ndarray, passes: int) -> None:
    kernel = np.ones((3, 3), np.uint8)
    for _ in range(passes):
        farthest = cv2.dilate(np.where(holes, np.float32(0), depth), kernel)
        take = holes & (farthest > 0)
        depth[take] = farthest[take]
        holes &= ~take


def _depth(rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
    """Planes and boxes at a few depths, speckle, NaN holes of every size, holes on the border."""
    d = np.full(shape, 1.2, dtype=np.float32) + rng.normal(0, 0.002, shape).astype(np.float32)
    for _ in range(6):
        r, c = rng.integers(0, shape[0]), rng.integers(0, shape[1])
        d[r:r + rng.integers(2, 15), c:c + rng.integers(2, 15)] = np.float32(rng.uniform(0.3, 1.1))
    d[rng.random(shape) < 0.03] = np.float32(rng.uniform(0.2, 2.0))  # lone spikes: flying candidates
    for _ in range(8):
        r, c = rng.integers(0, shape[0]), rng.integers(0, shape[1])
        d[r:r + rng.integers(1, 9), c:c + rng.integers(1, 9)] = np.nan
    d[0, :3] = np.nan
    d[-1, -2:] = 0.0
    return d


def test_sparse_filters_equal_the_whole_image_ones():
    rng = np.random.default_rng(3)
    for trial in range(20):
        depth = _depth(rng, (31 + trial, 47))
        assert np.array_equal(_flying_pixels(depth, 0.02), _flying_dense(depth, 0.02))
        for passes in (1, 3):
            a, b = depth.copy(), depth.copy()
            ha, hb = ~(a > 0), ~(b > 0)
            _fill_dense(a, ha, passes)
            _fill_holes(b, hb, passes)
            assert np.array_equal(a, b, equal_nan=True)
