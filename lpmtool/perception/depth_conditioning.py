"""Depth conditioning: what a sensor pipeline does to a depth frame before segmentation (flying pixels, hole
filling, edge-preserving smoothing on noisy frames); a no-op bar a few pixels on exact renders."""

from __future__ import annotations

import time

import numpy as np

from lpmtool.observation import Observation
from lpmtool.perception.segmentation_params import SEGMENTATION_PARAMS


def condition_depth(observation: Observation, noise: float, params: dict[str, float] | None = None, *,
                    in_place: bool = False) -> tuple[np.ndarray, dict[str, float]]:
    """The depth perception segments, and what each filter cost (seconds): what a sensor pipeline does.


    - *flying pixels* (always): a pixel lying between its two neighbours on a row or a column, more than
      ``flying_jump`` (relative to depth) from both, is a mixed return at a depth edge (the veil behind
      silhouettes) and becomes a hole. Exact renders have none, bar a few grazing-angle pixels.
    - *hole filling* (always; nothing to do on an exact render but the flying pixels): a hole pixel with a
      valid 8-neighbour takes the farthest such neighbour's depth, ``fill_passes`` times, so holes up to
      2 × ``fill_passes`` pixels across close (dark print on a box, a dropped edge pixel) and wider ones (an
      occlusion shadow) stay open. Farthest, not nearest or an average, so that filling never grows a
      foreground object over its background (librealsense's hole-filling filter, mode "farthest from around").
    - *smoothing* (only when the table's height noise exceeds ``smooth_above``, i.e. on a sensor's frame, never on
      an exact render), after the filling: a 3×3 median (holes count as far, so an edge never grows into a
      hole), then an edge-preserving bilateral filter (OpenCV, 5×5, range 3 mm: it averages within a surface,
      little across a crease, not across a depth edge; holes are ignored and kept). On the corpus scenes this
      set (against 5×5 median, range 1 cm, no median, 7×7) gave the best geometry under the Kinect model:
      stronger smoothing rounds the edges of small cubes into cylinders.

    `in_place`: filter ``observation.depth`` itself (a C-ordered, writeable float32 array the caller owns, as
    `segment`'s snapped depth) instead of a copy; any other depth is copied all the same.

    `segment` then raises the object height threshold to ``noise_heights`` times the table noise left after
    smoothing, and, on a noisy frame, drops the rim pixels of each candidate that are coloured like the table
    (`_drop_table_coloured_rim`, ``rim_passes`` times): depth edges jitter, the colour edges do not.
    """
    import cv2

    p = {**SEGMENTATION_PARAMS, **(params or {})}
    timings: dict[str, float] = {}
    started = time.perf_counter()
    depth = np.asarray(observation.depth, dtype=np.float32)
    if not (in_place and depth is observation.depth and depth.flags.c_contiguous and depth.flags.writeable):
        depth = np.array(depth, order="C")  # a copy, C-ordered (flat views): the filters write into it
    for at in _flying_indices(depth, p["flying_jump"]):
        depth.ravel()[at] = np.nan
    timings["flying_filter_s"] = time.perf_counter() - started
    started = time.perf_counter()
    todo = np.flatnonzero(~(depth > 0))  # holes: NaN (no return, flying) or not positive
    if todo.size and p["fill_passes"] > 0:
        # pass by pass, not one wide max filter: a hole takes its nearest ring's farthest depth, so a hole just
        # inside an object is filled from the object, not from the background a few pixels beyond its edge
        _fill_at(depth, todo, int(p["fill_passes"]))
    timings["hole_filling_s"] = time.perf_counter() - started
    if noise > p["smooth_above"]:
        started = time.perf_counter()
        holes = ~(depth > 0)
        if p["smooth_median"]:  # holes count as far: an edge next to a hole never grows into it
            depth = cv2.medianBlur(np.where(holes, np.float32(1e3), depth), int(p["smooth_median"]))
        if p["smooth_diameter"]:
            depth = cv2.bilateralFilter(np.where(holes, np.float32(0), depth), int(p["smooth_diameter"]),
                                        p["smooth_range"], p["smooth_space"])
        depth[holes] = np.nan
        timings["smoothing_s"] = time.perf_counter() - started
    return depth, timings


def _flying_pixels(depth: np.ndarray, jump: float) -> np.ndarray:
    """Pixels between their two row (or column) neighbours and more than ``jump · max(z, 0.5)`` from both, on a
    float32 depth image (`_flying_indices` as a mask)."""
    out = np.zeros(np.shape(depth), dtype=bool)
    for at in _flying_indices(np.ascontiguousarray(depth, dtype=np.float32), jump):
        out.ravel()[at] = True
    return out


#: `_flying_indices` takes the neighbour differences this many rows at a time.
_FLY_ROWS = 128


def _flying_indices(depth: np.ndarray, jump: float) -> list[np.ndarray]:
    """Flat indices of the flying pixels of the float32 `depth` (H×W, C-contiguous), on rows and on columns (a
    pixel can be in both).

    Per direction, the absolute neighbour differences are one array (``cv2.absdiff``, the float32 ``|a − b|`` in
    one pass; the step to the next pixel is the following pixel's step from the previous one), made
    `_FLY_ROWS` rows at a time into one scratch block (it stays in the cache), and the limit is at least
    ``jump · 0.5``: only pixels whose two steps both exceed that (depth edges, a few percent of the image) can
    be flying, and the exact test, the same float32 operations as on the whole image, runs on those alone.
    (NaN steps compare False, and the exact test is False on any NaN, so a pixel next to a hole is kept.)
    """
    import cv2

    floor = np.float32(jump) * np.float32(0.5)
    h, w = depth.shape
    flat = depth.ravel()
    found = []
    with np.errstate(invalid="ignore"):
        for gap in (1, w):
            if (w if gap == 1 else h) < 3:
                continue
            cands = []
            if gap == 1:
                step = np.empty((min(_FLY_ROWS, h), w - 1), np.float32)
                big = np.empty(step.shape, bool)
                for r in range(0, h, _FLY_ROWS):
                    e = min(r + _FLY_ROWS, h)
                    s, b = step[: e - r], big[: e - r]
                    s = cv2.absdiff(depth[r:e, 1:], depth[r:e, :-1], dst=s)
                    np.greater(s, floor, out=b)
                    f = np.flatnonzero(b[:, :-1] & b[:, 1:])
                    cands.append(f + 2 * (f // (w - 2)) + 1 + r * w)
            else:
                # steps between rows i and i + 1 for i in [r - 1, e) give the middle rows [r, e)
                step = np.empty((min(_FLY_ROWS, h) + 1, w), np.float32)
                big = np.empty(step.shape, bool)
                for r in range(1, h - 1, _FLY_ROWS):
                    e = min(r + _FLY_ROWS, h - 1)
                    s, b = step[: e - r + 1], big[: e - r + 1]
                    s = cv2.absdiff(depth[r:e + 1], depth[r - 1:e], dst=s)
                    np.greater(s, floor, out=b)
                    cands.append(np.flatnonzero(b[:-1] & b[1:]) + r * w)
            mid_at = np.concatenate(cands)
            prev, mid, nxt = flat[mid_at - gap], flat[mid_at], flat[mid_at + gap]
            lim = np.float32(jump) * np.maximum(mid, np.float32(0.5))
            da, db = mid - prev, nxt - mid
            found.append(mid_at[(np.abs(da) > lim) & (np.abs(db) > lim) & (da * db > 0)])
    return found


def _fill_holes(depth: np.ndarray, holes: np.ndarray, passes: int) -> None:
    """In place: each pass, every hole pixel with a valid 8-neighbour takes the farthest such neighbour's depth
    (what a 3×3 dilation of the depth with holes as 0 gives at the holes; pixels off the image are no
    neighbours), all pixels of a pass reading the depth before it. Sparse: the work is per hole pixel, and an
    exact render has a few dozen. `holes` loses the filled pixels."""
    holes.ravel()[_fill_at(depth, np.flatnonzero(holes), passes, ~holes.ravel())] = False


def _fill_at(depth: np.ndarray, todo: np.ndarray, passes: int, valid: np.ndarray | None = None) -> np.ndarray:
    """`_fill_holes` for the hole pixels `todo` (sorted flat indices); the flat indices filled. `valid` (flat,
    updated) tells the pixels that have a depth; None when they are exactly those with depth > 0 (the holes
    are all the others), which a filled pixel then is too, so no mask is kept."""
    h, w = depth.shape
    flat = depth.ravel()
    r0, c0 = np.divmod(todo, w)
    filled = []
    for _ in range(passes):
        if not todo.size:
            break
        farthest = np.zeros(todo.size, dtype=np.float32)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                if dr == 0 and dc == 0:
                    continue
                r, c = r0 + dr, c0 + dc
                inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
                at = np.where(inside, r * w + c, 0)
                there = flat[at]
                with np.errstate(invalid="ignore"):
                    has = valid[at] if valid is not None else there > 0
                value = np.where(inside & has, there, np.float32(0))
                farthest = np.maximum(farthest, value)
        take = farthest > 0
        flat[todo[take]] = farthest[take]
        if valid is not None:
            valid[todo[take]] = True
        filled.append(todo[take])
        todo, r0, c0 = todo[~take], r0[~take], c0[~take]
    return np.concatenate(filled) if filled else np.zeros(0, dtype=np.intp)
